"""Minari export and import through the real command line, checked against what Minari itself
loads (trust the wire): every array of a 2-episode log, the metadata, the round trip, bad inputs."""

import json

import minari
import numpy as np
import pytest

from modelac_cli.backends.spec import load_robot
from modelac_cli.pipeline.collect import CollectConfig, collect
from modelac_cli.pipeline.rollout import open_log
from modelac_cli.store.episode_log import read_log
from tests.conftest import assert_one_line_error, run_modelac

DATASET = "modelac/crawler/test-v0"


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return {"MINARI_DATASETS_PATH": str(root)}


@pytest.fixture(scope="module")
def two_episodes(tmp_path_factory):
    path = tmp_path_factory.mktemp("minari-log") / "two.h5"
    collect(CollectConfig(policy="random", steps=24, seed=5, episode_steps=10, out=str(path)))  # episodes of 10, 10, 4 steps
    return path


def test_export_holds_every_array_of_the_log_and_import_gives_the_same_steps(two_episodes, minari_root, tmp_path):
    result = run_modelac("export", "minari", two_episodes, "--dataset-id", DATASET, "--json", env=minari_root)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["episodes"] == 3
    log = read_log(two_episodes)
    st = log.steps
    dataset = minari.load_dataset(DATASET)
    assert dataset.total_episodes == 3 and dataset.total_steps == 24
    meta = dataset.storage.metadata
    assert meta["modelac_robot"] == "crawler" and meta["modelac_reward_unit"] == "mm"
    assert meta["modelac_poses"] == load_robot("crawler").poses.patterns()
    assert dataset.action_space.n == 8 and dataset.observation_space.shape == (12,)
    for ep, (start, stop) in zip(dataset.iterate_episodes(), ((0, 10), (10, 20), (20, 24))):
        np.testing.assert_array_equal(ep.observations[:-1], st["obs"][start:stop])
        np.testing.assert_array_equal(ep.observations[1:], st["next_obs"][start:stop])
        np.testing.assert_array_equal(ep.actions, st["action"][start:stop])
        np.testing.assert_array_equal(ep.rewards, st["reward"][start:stop])
        assert not ep.terminations.any()
        assert ep.truncations.tolist() == [False] * (stop - start - 1) + [True]
        for key in ("duration_s", "robot_time_s", "end_reason", "substeps", "body_pose", "wall_time", "episode"):
            np.testing.assert_array_equal(ep.infos[key][1:], st[key][start:stop], err_msg=key)
    back = tmp_path / "back.h5"
    result = run_modelac("import", "minari", DATASET, "--out", back, env=minari_root)
    assert result.returncode == 0, result.stderr
    imported = read_log(back)
    assert imported.attrs["robot"] == "crawler" and imported.attrs["poses"] == log.attrs["poses"]
    assert set(imported.steps) == set(st)
    for key in st:
        np.testing.assert_array_equal(imported.steps[key], st[key], err_msg=key)
    fitted = run_modelac("fit-model", back, "--out", tmp_path / "model.h5", "--json")  # data from elsewhere feeds the pipeline
    assert fitted.returncode == 0, fitted.stderr


def _relabelled_log(source, out, robot):
    """The source log's rows under another robot's name (same joints and poses: real4leg)."""
    spec = load_robot(robot)
    steps = read_log(source).steps
    with open_log(out, spec, {"seed": 0, "policy": "random", "command_line": "", "config": {}}) as writer:
        writer.add_batch(**steps)
    return out


def test_bad_inputs_exit_2_with_one_line(two_episodes, minari_root, tmp_path):
    other = _relabelled_log(two_episodes, tmp_path / "real4leg.h5", "real4leg")
    assert_one_line_error(run_modelac("export", "minari", two_episodes, other, "--dataset-id", DATASET, env=minari_root), "robot")
    assert not (tmp_path / "minari" / DATASET).exists()
    assert_one_line_error(run_modelac("import", "minari", "modelac/crawler/nothing-v0", "--out", tmp_path / "x.h5", env=minari_root), "no local Minari dataset")
    assert_one_line_error(run_modelac("export", "minari", two_episodes, "--dataset-id", "not an id", env=minari_root), "dataset id")
    assert run_modelac("export", "minari", two_episodes, "--dataset-id", DATASET, env=minari_root).returncode == 0
    assert_one_line_error(run_modelac("export", "minari", two_episodes, "--dataset-id", DATASET, env=minari_root), "already exists", "--force")
    forced = run_modelac("export", "minari", other, "--dataset-id", DATASET, "--force", "--json", env=minari_root)
    assert forced.returncode == 0, forced.stderr
    assert json.loads(forced.stdout)["robot"] == "real4leg"  # stdout is the JSON alone
    assert_one_line_error(run_modelac("import", "minari", DATASET, "--robot", "crawler", "--out", tmp_path / "y.h5", env=minari_root), "real4leg", "crawler")
    assert not (tmp_path / "x.h5").exists() and not (tmp_path / "y.h5").exists()


@pytest.mark.slow  # kills at many moments: make test-slow
def test_a_killed_export_leaves_no_dataset_or_a_complete_one(random_log, minari_root, tmp_path):
    """SIGKILL `export minari` (20 copies of a 2000-step log) at moments spread over an
    uninterrupted export's wall time: Minari then lists either no dataset or one that loads with
    every step, never a half-written one."""
    import os
    import signal
    import subprocess
    import sys
    import time

    from tests.conftest import REPO

    env = {**os.environ, "PYTHONPATH": str(REPO), **minari_root}

    def start(dataset_id):
        return subprocess.Popen([sys.executable, "-m", "modelac_cli", "export", "minari", *[str(random_log)] * 20, "--dataset-id", dataset_id],
                                env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    t0 = time.monotonic()
    assert start("modelac/crawler/whole-v0").wait() == 0
    whole_s = time.monotonic() - t0
    outcomes = []
    for k, fraction in enumerate((0.5, 0.65, 0.75, 0.85, 0.92, 0.97)):
        dataset_id = f"modelac/crawler/kill{k}-v0"
        proc = start(dataset_id)
        time.sleep(fraction * whole_s)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        if dataset_id in minari.list_local_datasets():
            assert minari.load_dataset(dataset_id).total_steps == 40000
            outcomes.append("complete")
        else:
            assert not (tmp_path / "minari" / dataset_id).exists()
            outcomes.append("none")
    assert "none" in outcomes, outcomes  # at least one kill landed before the end
    assert set(minari.list_local_datasets()) <= {"modelac/crawler/whole-v0", *(f"modelac/crawler/kill{k}-v0" for k in range(6))}


def test_an_episode_that_ended_in_a_fall_is_terminated_not_truncated(minari_root, tmp_path, monkeypatch):
    import dataclasses

    from modelac_cli.pipeline import collect as collect_module
    from modelac_cli.pipeline.interop.minari_io import ExportConfig, export_minari

    spec = load_robot("crawler")
    touchy = dataclasses.replace(spec, step=dataclasses.replace(spec.step, fallen_tilt_deg=1e-6))
    monkeypatch.setattr(collect_module, "load_robot", lambda name, *a, **k: touchy)
    falls = tmp_path / "falls.h5"
    collect(CollectConfig(policy="cycle:6,7", steps=3, seed=0, out=str(falls)))  # three one-step episodes, each a fall
    export_minari(ExportConfig(logs=(str(falls),), dataset_id="modelac/crawler/falls-v0"))
    episodes = list(minari.load_dataset("modelac/crawler/falls-v0").iterate_episodes())
    assert [(e.terminations.tolist(), e.truncations.tolist()) for e in episodes] == [([True], [False])] * 3


def test_a_killed_export_leaves_a_staging_folder_that_the_next_export_removes(two_episodes, minari_root, tmp_path):
    """SIGKILL an export at the moment its dataset is complete in the hidden staging folder and not
    yet moved into place (issue 29: nothing removed these): the next export removes it, and keeps
    the staging folder of an export still running."""
    import os
    import subprocess
    import sys

    from tests.conftest import REPO

    root = tmp_path / "minari"
    code = (
        "import os, signal, sys\n"
        "from modelac_cli.pipeline.interop import minari_io\n"
        "minari_io._publish = lambda *a, **k: os.kill(os.getpid(), signal.SIGKILL)\n"
        "from modelac_cli.cli.main import main\n"
        f"main(['export', 'minari', {str(two_episodes)!r}, '--dataset-id', 'modelac/crawler/killed-v0'])\n"
    )
    killed = subprocess.run([sys.executable, "-c", code], cwd=REPO, env={**os.environ, **minari_root}, capture_output=True, timeout=300)
    assert killed.returncode == -9, killed.stderr
    (stale,) = [p for p in root.iterdir() if p.name.startswith(".modelac-export-")]
    assert (stale / "modelac/crawler/killed-v0/data/main_data.hdf5").is_file()  # a whole dataset left behind
    running = root / f".modelac-export-{os.getpid()}-1"  # this process is alive: its folder stays
    running.mkdir()
    result = run_modelac("export", "minari", two_episodes, "--dataset-id", DATASET, env=minari_root)
    assert result.returncode == 0, result.stderr
    assert sorted(p.name for p in root.iterdir() if p.name.startswith(".")) == [running.name]
    assert set(minari.list_local_datasets()) == {DATASET}


def test_the_dataset_records_its_env_and_recover_environment_replays_the_log(two_episodes, minari_root):
    """Minari's recover_environment() (issue 29: env_spec was None, so it failed) gives the robot's
    registered env; reset with the log's seed and the logged actions, it walks the first episode's
    observations and rewards exactly."""
    assert run_modelac("export", "minari", two_episodes, "--dataset-id", DATASET, env=minari_root).returncode == 0
    dataset = minari.load_dataset(DATASET)
    assert dataset.env_spec.id == "modelac/Crawler-v0" and dataset.env_spec.kwargs == {"robot": "crawler"}
    episode = next(dataset.iterate_episodes())
    for eval_env in (False, True):
        env = dataset.recover_environment(eval_env=eval_env)
        try:
            assert env.observation_space == dataset.observation_space and env.action_space == dataset.action_space
            obs, _ = env.reset(seed=5)
            np.testing.assert_array_equal(obs, episode.observations[0])
            for t, action in enumerate(episode.actions[:4]):
                obs, reward, *_ = env.step(int(action))
                np.testing.assert_array_equal(obs, episode.observations[t + 1])
                assert reward == episode.rewards[t]
        finally:
            env.close()


def _good_dataset(log, root) -> str:
    """A dataset exported into `root`; returns its folder name."""
    assert run_modelac("export", "minari", log, "--dataset-id", "good-v0", env={"MINARI_DATASETS_PATH": str(root)}).returncode == 0
    return "good-v0"


def _damaged_copy(tmp, log, edit):
    """A root holding one dataset, `bad-v0`, exported and then edited by `edit(data_folder)`."""
    import shutil

    root = tmp / "damaged-root"
    shutil.copytree(tmp / "good-root" / "good-v0", root / "bad-v0")
    edit(root / "bad-v0" / "data")
    return root


def _truncate(folder):
    main = folder / "main_data.hdf5"
    main.write_bytes(main.read_bytes()[: main.stat().st_size // 2])


def _file(tmp):
    (tmp / "a-file").write_text("not a folder")
    return tmp / "a-file"


BAD_MINARI = [
    # (id, how the command is made: (tmp, log) -> (argv, MINARI_DATASETS_PATH), words of the line). Issue 29
    # marks the rows that were tracebacks or messages in Minari's words before.
    ("export-root-is-a-file", lambda tmp, log: (["export", "minari", log, "--dataset-id", "x-v0"], _file(tmp)), ["MINARI_DATASETS_PATH", "not a folder"]),
    ("export-root-below-a-file", lambda tmp, log: (["export", "minari", log, "--dataset-id", "x-v0"], _file(tmp) / "sub"), ["MINARI_DATASETS_PATH", "cannot write"]),
    ("export-root-under-proc", lambda tmp, log: (["export", "minari", log, "--dataset-id", "x-v0"], "/proc/modelac-datasets"), ["MINARI_DATASETS_PATH=/proc/modelac-datasets", "cannot write"]),
    ("export-root-read-only", lambda tmp, log: (["export", "minari", log, "--dataset-id", "x-v0"], "/sys/kernel"), ["MINARI_DATASETS_PATH=/sys/kernel", "cannot write"]),
    ("export-root-empty", lambda tmp, log: (["export", "minari", log, "--dataset-id", "x-v0"], ""), ["MINARI_DATASETS_PATH is set but empty"]),
    ("export-id-without-version", lambda tmp, log: (["export", "minari", log, "--dataset-id", "random"], tmp / "root"), ["'random'", "no version -vN"]),
    ("export-id-namespaced-without-version", lambda tmp, log: (["export", "minari", log, "--dataset-id", "modelac/crawler/random"], tmp / "root"), ["no version -vN"]),
    ("export-id-with-space", lambda tmp, log: (["export", "minari", log, "--dataset-id", "a b-v0"], tmp / "root"), ["not of the form"]),
    ("export-id-climbing-out", lambda tmp, log: (["export", "minari", log, "--dataset-id", "../up-v0"], tmp / "root"), ["not of the form"]),
    ("export-id-absolute", lambda tmp, log: (["export", "minari", log, "--dataset-id", "/abs/x-v0"], tmp / "root"), ["not of the form"]),
    ("export-missing-log", lambda tmp, log: (["export", "minari", tmp / "missing.h5", "--dataset-id", "x-v0"], tmp / "root"), ["missing.h5"]),
    ("export-log-not-hdf5", lambda tmp, log: (["export", "minari", _file(tmp), "--dataset-id", "x-v0"], tmp / "root"), ["a-file"]),
    ("import-root-is-a-file", lambda tmp, log: (["import", "minari", "x-v0", "--out", tmp / "o.h5"], _file(tmp)), ["MINARI_DATASETS_PATH", "not a folder"]),
    ("import-root-under-proc", lambda tmp, log: (["import", "minari", "x-v0", "--out", tmp / "o.h5"], "/proc/modelac-datasets"), ["MINARI_DATASETS_PATH=/proc/modelac-datasets", "cannot make"]),
    ("import-root-empty", lambda tmp, log: (["import", "minari", "x-v0", "--out", tmp / "o.h5"], ""), ["set but empty"]),
    ("import-id-without-version", lambda tmp, log: (["import", "minari", "good", "--out", tmp / "o.h5"], tmp / "good-root"), ["no version -vN"]),
    ("import-no-such-dataset", lambda tmp, log: (["import", "minari", "nothing-v0", "--out", tmp / "o.h5"], tmp / "good-root"), ["no local Minari dataset"]),
    ("import-main-data-truncated", lambda tmp, log: (["import", "minari", "bad-v0", "--out", tmp / "o.h5"], _damaged_copy(tmp, log, _truncate)), ["main_data.hdf5: damaged Minari dataset file", "truncated"]),
    ("import-main-data-not-hdf5", lambda tmp, log: (["import", "minari", "bad-v0", "--out", tmp / "o.h5"], _damaged_copy(tmp, log, lambda d: (d / "main_data.hdf5").write_text("hello"))), ["main_data.hdf5: damaged Minari dataset file"]),
    ("import-main-data-empty", lambda tmp, log: (["import", "minari", "bad-v0", "--out", tmp / "o.h5"], _damaged_copy(tmp, log, lambda d: (d / "main_data.hdf5").write_bytes(b""))), ["main_data.hdf5: damaged Minari dataset file"]),
    ("import-metadata-not-json", lambda tmp, log: (["import", "minari", "bad-v0", "--out", tmp / "o.h5"], _damaged_copy(tmp, log, lambda d: (d / "metadata.json").write_text("{"))), ["'bad-v0'", "cannot be read"]),
    ("import-main-data-missing", lambda tmp, log: (["import", "minari", "bad-v0", "--out", tmp / "o.h5"], _damaged_copy(tmp, log, lambda d: (d / "main_data.hdf5").unlink())), ["'bad-v0'", "cannot be read"]),
    ("import-unknown-robot", lambda tmp, log: (["import", "minari", "good-v0", "--robot", "no_such_robot", "--out", tmp / "o.h5"], tmp / "good-root"), ["no_such_robot"]),
    ("import-other-robot", lambda tmp, log: (["import", "minari", "good-v0", "--robot", "real4leg", "--out", tmp / "o.h5"], tmp / "good-root"), ["crawler", "real4leg"]),
]


@pytest.mark.parametrize("make,needles", [row[1:] for row in BAD_MINARI], ids=[row[0] for row in BAD_MINARI])
def test_bad_minari_inputs_are_one_line_and_leave_nothing(two_episodes, tmp_path, make, needles):
    _good_dataset(two_episodes, tmp_path / "good-root")
    argv, root = make(tmp_path, two_episodes)
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    result = run_modelac(*argv, env={"MINARI_DATASETS_PATH": str(root)})
    assert_one_line_error(result, *needles)
    assert sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*")) == before  # no dataset, log or staging folder
