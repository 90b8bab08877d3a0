"""The experience log: round trip, append, SWMR reading of an unclosed file, and every refusal."""

import h5py
import numpy as np
import pytest

from modelac_cli.backends.spec import END_REASONS, load_robot
from modelac_cli.errors import InputError
from modelac_cli.store import schema
from modelac_cli.pipeline.rollout import open_log
from modelac_cli.store.episode_log import read_log

SPEC = load_robot("crawler")


def fake_row(i, rng):
    obs = rng.normal(size=SPEC.obs_dim)
    return dict(
        obs=obs,
        next_obs=obs + 1,
        action=i % SPEC.poses.n_actions,
        target_u=SPEC.poses.targets_u[i % SPEC.poses.n_actions],
        reward=float(i),
        duration_s=0.1,
        end_reason=i % len(END_REASONS),
        touch=np.array([1, 0, 1, 0]),
        body_pose=np.arange(7.0),
        wall_time=1e9 + i,
        robot_time_s=0.1 * (i + 1),
        episode=0,
        substeps=24,
    )


def writer(path, **kw):
    return open_log(path, SPEC, {"seed": 7, "policy": "test", "command_line": "pytest", "config": {"a": 1}}, **kw)


def test_round_trip_keeps_every_field(tmp_path):
    rng = np.random.default_rng(0)
    rows = [fake_row(i, rng) for i in range(2500)]
    with writer(tmp_path / "a.h5") as w:
        for row in rows:
            w.add(**row)
    log = read_log(tmp_path / "a.h5", obs_dim=SPEC.obs_dim, n_actions=SPEC.poses.n_actions)
    assert log.n_steps == 2500
    np.testing.assert_array_equal(log.steps["obs"], np.array([r["obs"] for r in rows]))
    np.testing.assert_array_equal(log.steps["reward"], np.arange(2500.0))
    assert log.attrs["seed"] == 7 and log.attrs["robot"] == "crawler" and log.attrs["reward_unit"] == "mm"
    assert log.attrs["kind"] == schema.LOG_KIND


def test_unclosed_log_reads_up_to_last_flush(tmp_path):
    rng = np.random.default_rng(1)
    w = writer(tmp_path / "b.h5", flush_interval_s=1e9)
    for i in range(10):
        w.add(**fake_row(i, rng))
    w.flush()
    for i in range(10, 15):
        w.add(**fake_row(i, rng))  # buffered, never flushed
    # the writer is still open in SWMR mode: a reader sees the 10 flushed rows only
    assert read_log(tmp_path / "b.h5").n_steps == 10
    w._file.close()  # noqa: SLF001 - simulate a writer that never finished
    assert read_log(tmp_path / "b.h5").n_steps == 10


def test_append_continues_episodes_and_records_runs(tmp_path):
    rng = np.random.default_rng(2)
    path = tmp_path / "c.h5"
    with writer(path) as w:
        for i in range(5):
            w.add(**fake_row(i, rng))
    with writer(path, append=True) as w:
        assert w.first_episode == 1
        for i in range(3):
            w.add(**{**fake_row(i, rng), "episode": w.first_episode})
    log = read_log(path)
    assert log.n_steps == 8
    assert [r["start_step"] for r in log.runs] == [0, 5]
    assert log.steps["episode"].tolist() == [0] * 5 + [1] * 3


def test_reader_rejects_nan_and_wrong_dimensions(tmp_path):
    rng = np.random.default_rng(3)
    path = tmp_path / "d.h5"
    with writer(path) as w:
        for i in range(4):
            w.add(**fake_row(i, rng))
    with pytest.raises(InputError, match="dimensions"):
        read_log(path, obs_dim=SPEC.obs_dim + 1)
    with pytest.raises(InputError, match="actions"):
        read_log(path, n_actions=3)
    with h5py.File(path, "r+") as f:
        f["steps/reward"][2] = np.nan
    with pytest.raises(InputError, match="NaN"):
        read_log(path)


def test_reader_rejects_other_kinds_and_versions(tmp_path):
    path = tmp_path / "e.h5"
    with h5py.File(path, "w") as f:
        f["x"] = 1
    with pytest.raises(InputError, match="not a modelac file"):
        read_log(path)
    with h5py.File(path, "w") as f:
        f.attrs["kind"] = schema.LOG_KIND
        f.attrs["schema_version"] = 99
    with pytest.raises(InputError, match="version 99"):
        read_log(path)
