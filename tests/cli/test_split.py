"""fit-model --adjust and split through the real command line on a crawler log."""

import json
import shutil

import h5py
import numpy as np
import pytest

from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import quantise_steps
from modelac_cli.store.episode_log import read_log
from tests.conftest import assert_one_line_error, run_modelac


def one_line_error(result, needle, out):
    assert_one_line_error(result, needle)
    assert not out.exists()
    assert not list(out.parent.glob(f".{out.name}*"))  # no temporary file left either


def dense_counts(snap):
    m = snap.groups["model"]
    S, A = int(m["n_states"]), int(m["n_actions"])
    counts = np.zeros((S, A, S), dtype=np.int64)
    counts[m["s"], m["a"], m["s2"]] = m["n"]
    return counts


def fresh_counts(snap, log):
    """Re-quantise the log against the snapshot's points (no growth) and count from scratch."""
    rep = snapshots.load_representation(snap)
    s, s2 = quantise_steps(rep, log.steps["obs"], log.steps["next_obs"], grow=False)
    S = rep.quantizer.n_states
    counts = np.zeros((S, int(log.attrs["n_actions"]), S), dtype=np.int64)
    np.add.at(counts, (s, log.steps["action"], s2), 1)
    return counts


@pytest.fixture(scope="module")
def fitted(random_log, tmp_path_factory):
    folder = tmp_path_factory.mktemp("split")
    plain, adjusted = folder / "m13.h5", folder / "adj.h5"
    for out, extra in ((plain, ()), (adjusted, ("--adjust", 5))):
        result = run_modelac("fit-model", random_log, "--states", 13, *extra, "--out", out, "--json")
        assert result.returncode == 0, result.stderr
    return folder, plain, adjusted


def test_adjust_moves_points_and_recounts_without_growth(fitted, random_log):
    _, plain, adjusted = fitted
    a, b = snapshots.read(plain), snapshots.read(adjusted)
    assert a.n_states == b.n_states == 13
    pa, pb = a.groups["representation"]["points"], b.groups["representation"]["points"]
    assert not np.allclose(pa, pb)
    log = read_log(random_log)
    np.testing.assert_array_equal(dense_counts(b), fresh_counts(b, log))
    assert int(b.groups["model"]["n"].sum()) == log.n_steps


def test_split_through_the_cli(fitted, random_log):
    folder, _, adjusted = fitted
    out = folder / "sp.h5"
    result = run_modelac("split", adjusted, random_log, "--splits", 2, "--min-visits", 20, "--seed", 3, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    done = summary["splits_done"]
    assert 1 <= done <= 2 and summary["n_states"] == 13 + done and summary["n_states_before"] == 13
    info = json.loads(run_modelac("inspect", out, "--json").stdout)
    assert info["stage"] == "split" and info["n_states"] == 13 + done
    history = info["history"]
    assert [r["round"] for r in history] == list(range(done + 1))
    for k, r in enumerate(history[1:], start=1):
        assert r["new_state"] == 12 + k and r["score_gain"] > 0 and min(r["visits"]) >= 20
        assert {"log_likelihood_per_transition", "heldout_log_likelihood_per_transition", "n_states"} <= r.keys()
    kinds = {i["kind"]: i["sha256"] for i in info["inputs"]}
    assert set(kinds) == {"snapshot", "experience-log"} and all(len(h) == 64 for h in kinds.values())
    # the states kept their indices: only the split states' points moved, the rest are untouched
    before = snapshots.read(adjusted).groups["representation"]["points"]
    snap = snapshots.read(out)
    after = snap.groups["representation"]["points"]
    untouched = [s for s in range(13) if s not in {r["state"] for r in history[1:]}]
    np.testing.assert_array_equal(after[untouched], before[untouched])
    np.testing.assert_array_equal(dense_counts(snap), fresh_counts(snap, read_log(random_log)))
    # same inputs and seed: the same file contents
    again = folder / "sp-again.h5"
    assert run_modelac("split", adjusted, random_log, "--splits", 2, "--min-visits", 20, "--seed", 3, "--out", again).returncode == 0
    other = snapshots.read(again)
    np.testing.assert_array_equal(other.groups["representation"]["points"], after)
    assert other.groups["history"]["rounds"] == snap.groups["history"]["rounds"]
    # a plan of the split model works as of any other
    plan = run_modelac("plan", out, "--out", folder / "plan.h5", "--json")
    assert plan.returncode == 0, plan.stderr
    assert json.loads(plan.stdout)["n_states"] == 13 + done


def test_split_refuses_bad_input(fitted, random_log, tmp_path):
    _, plain, _ = fitted
    out = tmp_path / "out.h5"
    other_robot = tmp_path / "other-robot.h5"
    shutil.copy(random_log, other_robot)
    with h5py.File(other_robot, "a") as f:
        f.attrs["robot"] = "real4leg"
    other_poses = tmp_path / "other-poses.h5"
    shutil.copy(random_log, other_poses)
    with h5py.File(other_poses, "a") as f:
        f.attrs["poses"] = ",".join(["10101010"] * 8)
    cases = [
        (("split", plain, tmp_path / "missing.h5", "--out", out), "missing.h5"),
        (("split", random_log, random_log, "--out", out), "not a snapshot"),
        (("split", plain, plain, "--out", out), "not an experience log"),
        (("split", plain, other_robot, "--out", out), "robot"),
        (("split", plain, other_poses, "--out", out), "poses"),
        (("split", plain, random_log, "--score", "aic", "--out", out), "--score"),
        (("split", plain, random_log, "--splits", -1, "--out", out), "--splits"),
        (("split", plain, random_log, "--min-visits", 0, "--out", out), "--min-visits"),
        (("split", plain, random_log, "--out", tmp_path / "no-such-dir" / "x.h5"), "does not exist"),
        (("fit-model", random_log, "--adjust", -1, "--out", out), "--adjust"),
    ]
    for args, needle in cases:
        one_line_error(run_modelac(*args), needle, out)
