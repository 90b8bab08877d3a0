"""collect and inspect through the real command line: keys, determinism, and every refusal."""

import json

import h5py
import numpy as np
import pytest

from modelac_cli.store.episode_log import read_log
from tests.conftest import assert_one_line_error, run_modelac

LOG_KEYS = {"kind", "schema_version", "robot", "n_steps", "n_episodes", "reward_unit", "seed", "end_reasons", "forward_speed_mm_s"}


def test_inspect_reports_every_key(random_log):
    result = run_modelac("inspect", random_log, "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert LOG_KEYS <= info.keys()
    assert info["n_steps"] == 2000 and info["kind"] == "experience-log" and info["seed"] == 0
    assert sum(info["end_reasons"].values()) == 2000
    table = run_modelac("inspect", random_log)
    assert table.returncode == 0 and "forward_speed_mm_s" in table.stdout


def test_same_command_twice_gives_identical_steps(random_log, tmp_path):
    again = tmp_path / "again.h5"
    result = run_modelac("collect", "--robot", "crawler", "--policy", "random", "--steps", 2000, "--seed", 0, "--out", again)
    assert result.returncode == 0, result.stderr
    a, b = read_log(random_log), read_log(again)
    for name in a.steps:
        if name != "wall_time":
            np.testing.assert_array_equal(a.steps[name], b.steps[name], err_msg=name)
    other = tmp_path / "other.h5"
    assert run_modelac("collect", "--steps", 50, "--seed", 1, "--out", other).returncode == 0
    assert not np.array_equal(read_log(other).steps["action"], a.steps["action"][:50])


def test_collect_json_summary_and_append(tmp_path):
    out = tmp_path / "cyc.h5"
    first = run_modelac("collect", "--policy", "cycle:0,1", "--steps", 20, "--out", out, "--json")
    assert first.returncode == 0, first.stderr
    summary = json.loads(first.stdout)
    assert summary["n_steps"] == 20 and summary["n_steps_in_log"] == 20
    second = run_modelac("collect", "--policy", "random", "--steps", 10, "--seed", 3, "--out", out, "--append", "--json")
    assert second.returncode == 0, second.stderr
    assert json.loads(second.stdout)["n_steps_in_log"] == 30
    info = json.loads(run_modelac("inspect", out, "--json").stdout)
    assert info["n_steps"] == 30 and info["n_episodes"] == 2 and info["n_runs"] == 2


@pytest.fixture
def bad_files(tmp_path):
    text = tmp_path / "notes.txt"
    text.write_text("not hdf5\n")
    empty = tmp_path / "empty.h5"
    empty.write_bytes(b"")
    foreign = tmp_path / "foreign.h5"
    with h5py.File(foreign, "w") as f:
        f["data"] = np.arange(10)
    return {"text": text, "empty": empty, "foreign": foreign}


def test_inspect_refuses_bad_files(bad_files, random_log, tmp_path):
    assert_one_line_error(run_modelac("inspect", bad_files["text"]), "not an HDF5 file")
    assert_one_line_error(run_modelac("inspect", bad_files["empty"]), "empty")
    assert_one_line_error(run_modelac("inspect", bad_files["foreign"]), "not a modelac file")
    truncated = tmp_path / "truncated.h5"
    data = random_log.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    assert_one_line_error(run_modelac("inspect", truncated), "truncated")
    assert_one_line_error(run_modelac("inspect", tmp_path / "missing.h5"), "no such file")


def files_in(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--robot", "nosuchbot"], "unknown robot 'nosuchbot' (known: a1, crawler, laikago, mini_cheetah, real4leg"),
        (["--steps", "0"], "--steps must be positive"),
        (["--steps", "-5"], "--steps must be positive"),
        (["--policy", "cycle:1,99"], "out of range"),
        (["--policy", "dance"], "unknown policy"),
        (["--steps", "ten"], "--steps"),
    ],
)
def test_collect_refuses_bad_options(tmp_path, args, needle):
    before = files_in(tmp_path)
    result = run_modelac("collect", "--out", tmp_path / "x.h5", *args)
    assert_one_line_error(result, needle)
    assert files_in(tmp_path) == before


def test_collect_refuses_bad_outputs(tmp_path, random_log):
    before = files_in(tmp_path)
    assert_one_line_error(run_modelac("collect", "--steps", 5, "--out", tmp_path / "nofolder" / "x.h5"), "does not exist")
    assert files_in(tmp_path) == before
    existing = tmp_path / "exists.h5"
    existing.write_bytes(b"keep me")
    assert_one_line_error(run_modelac("collect", "--steps", 5, "--out", existing), "already exists")
    assert existing.read_bytes() == b"keep me"


def test_append_refuses_a_log_of_another_robot(tmp_path, random_log):
    other = tmp_path / "other-robot.h5"
    other.write_bytes(random_log.read_bytes())
    with h5py.File(other, "r+") as f:
        f.attrs["robot"] = "real4leg"
    before = other.read_bytes()
    assert_one_line_error(run_modelac("collect", "--steps", 5, "--out", other, "--append"), "cannot append")
    assert other.read_bytes() == before
    assert files_in(tmp_path) == ["other-robot.h5"]
