"""plan --conservative --follow LOG: a train run's own snapshot, the behaviour of each state's last
quarter of visits in its log kept (core/conservative.last_visits, follow_behaviour), on the real crawler."""

from __future__ import annotations

import json

import numpy as np
import pytest

from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import prev_pose_states, quantise_steps
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import assert_one_line_error, run_modelac


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """400 steps of train at the defaults (the previous-pose bias: points x the pose before)."""
    out = tmp_path_factory.mktemp("follow") / "train"
    result = run_modelac("train", "--robot", "crawler", "--steps", 400, "--seed", 3, "--out", out)
    assert result.returncode == 0, result.stderr
    return out


def window_counts(run, share):
    """Per (state, action) of the run's snapshot: each state's last `share` of its visits in the
    log (at least one), by hand."""
    snap = snapshots.read(run / "snapshot.h5")
    steps = read_log(run / "log.h5").steps
    s, s2 = quantise_steps(snapshots.load_representation(snap), steps["obs"], steps["next_obs"], grow=False)
    A = snap.n_actions
    x, _ = prev_pose_states(s, s2, steps["action"], steps["episode"], A)
    counts = np.zeros((int(snap.groups["model"]["n_states"]), A), dtype=np.int64)
    for state in set(x.tolist()):
        visits = [i for i in range(len(x)) if x[i] == state]
        for i in visits[len(visits) - max(1, round(len(visits) * share)):]:
            counts[state, steps["action"][i]] += 1
    return counts


@pytest.mark.parametrize("share", [0.25, 0.5])
def test_the_plan_takes_the_logs_last_actions_where_they_went(trained, tmp_path, share):
    out = tmp_path / "follow.h5"
    result = run_modelac("plan", trained / "snapshot.h5", "--conservative", "--follow", trained / "log.h5", "--follow-last", share, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    plain = tmp_path / "plain.h5"
    assert run_modelac("plan", trained / "snapshot.h5", "--conservative", "--out", plain).returncode == 0
    counts = window_counts(trained, share)
    seen = counts.sum(axis=1) > 0
    assert summary["follow_steps"] == counts.sum() < 400 and summary["states_followed"] == int(seen.sum()) > 0
    planned = read_snapshot(out).groups["values"]["greedy"]
    assert np.array_equal(planned[seen], counts[seen].argmax(axis=1))
    assert np.array_equal(planned[~seen], read_snapshot(plain).groups["values"]["greedy"][~seen])  # the conservative plan elsewhere
    assert np.array_equal(read_snapshot(out).groups["support"]["followed"], counts)
    assert [row["followed_steps"] for row in summary["states"]] == counts.sum(axis=1).tolist()
    assert str(trained / "log.h5") in json.dumps(read_snapshot(out).attrs["inputs"], default=str)  # the followed log among the plan's inputs


def test_follow_refuses_what_it_cannot_follow(trained, tmp_path):
    """Without --conservative, a --follow-last outside (0, 1], a missing log, a log of another
    robot: one line each, exit 2, no plan written."""
    snap, log, out = trained / "snapshot.h5", trained / "log.h5", tmp_path / "p.h5"
    assert_one_line_error(run_modelac("plan", snap, "--follow", log, "--out", out), "--follow is a setting of --conservative planning")
    assert_one_line_error(run_modelac("plan", snap, "--conservative", "--follow", log, "--follow-last", 1.5, "--out", out), "--follow-last must be")
    assert_one_line_error(run_modelac("plan", snap, "--conservative", "--follow", tmp_path / "none.h5", "--out", out), "none.h5")
    a1 = tmp_path / "a1.h5"
    assert run_modelac("collect", "--robot", "a1", "--policy", "random", "--steps", 5, "--seed", 0, "--out", a1).returncode == 0
    assert_one_line_error(run_modelac("plan", snap, "--conservative", "--follow", a1, "--out", out), "a1.h5", "the robot has 12")
    assert not out.exists()
