"""modelac reuse on the real crawler: a short forward collect's log turned into a backward run
(relabel, fit with the previous pose and plain, conservative plan, train from the plan), each
intermediate file checked against the stage run on its own, and the logs it reused recorded."""

from __future__ import annotations

import json

import numpy as np
import pytest

from modelac_cli.pipeline.fit_model import FitConfig, fit_model
from modelac_cli.pipeline.plan import PlanConfig, plan
from modelac_cli.store.h5io import file_sha256
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import assert_one_line_error, run_modelac
from tests.h5data import assert_same_datasets


@pytest.fixture(scope="module")
def reused(random_log, tmp_path_factory):
    """reuse of the session's 2000-step random (forward) crawler log for backward, 30 steps of fine-tuning."""
    out = tmp_path_factory.mktemp("reuse") / "back"
    result = run_modelac("reuse", random_log, "--task", "backward", "--steps", 30, "--seed", 2, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


def test_the_stages_are_the_commands_run_one_by_one(reused, random_log, tmp_path):
    """model.h5 is fit-model --task backward --prev-pose of the log, model-plain.h5 the same
    without --prev-pose (the same points), plan.h5 plan --conservative of model.h5."""
    out, summary = reused
    fit_model(FitConfig(logs=(str(random_log),), out=str(tmp_path / "m.h5"), states=13, prev_pose=True, task="backward"))
    fit_model(FitConfig(logs=(str(random_log),), out=str(tmp_path / "mp.h5"), states=13, task="backward"))
    plan(PlanConfig(model=str(out / "model.h5"), out=str(tmp_path / "p.h5"), conservative=True, task="backward"))
    assert_same_datasets(out / "model.h5", tmp_path / "m.h5")
    assert_same_datasets(out / "model-plain.h5", tmp_path / "mp.h5")
    assert_same_datasets(out / "plan.h5", tmp_path / "p.h5")
    for name in ("model.h5", "model-plain.h5", "plan.h5", "snapshot.h5"):
        assert read_snapshot(out / name).attrs["task"] == "backward"
    # relabelled: the backward model's rewards are not the forward log's
    forward = read_snapshot(out / "model-plain.h5").groups["model"]["reward_sum"]
    fit_model(FitConfig(logs=(str(random_log),), out=str(tmp_path / "fwd.h5"), states=13))
    assert not np.allclose(forward, read_snapshot(tmp_path / "fwd.h5").groups["model"]["reward_sum"])
    assert summary["fit"]["relabelled"] == [str(random_log)]
    assert summary["fit"]["n_states"] == 13 * 9 and summary["fit_plain"]["n_states"] == 13


def test_the_run_trains_backward_from_the_plan(reused):
    out, summary = reused
    config = json.loads((out / "config.json").read_text())
    assert config["config"]["task"] == "backward" and config["config"]["method"] == "ac" and config["config"]["prev_pose_bias"]
    assert config["config"]["init_policy"] == str(out / "plan.h5") and config["config"]["model"] == str(out / "model-plain.h5")
    assert config["config"]["steps"] == 30 and config["config"]["seed"] == 2
    assert summary["train"]["steps"] == 30 and summary["train"]["task"] == "backward"
    assert (out / "log.h5").is_file() and (out / "curve.csv").is_file()


def test_the_folder_records_the_logs_it_reused(reused, random_log):
    """reuse.json, train's config.json and the snapshot each name the log with its sha256."""
    out, summary = reused
    record = {"path": str(random_log), "sha256": file_sha256(random_log), "kind": "experience-log"}
    assert summary["logs"] == [record]
    stored = json.loads((out / "reuse.json").read_text())
    assert stored["logs"] == [record] and stored["config"]["task"] == "backward" and stored["command_line"].startswith("modelac reuse")
    assert set(stored["stages"]) == {"fit", "fit_plain", "plan", "train"}
    assert json.loads((out / "config.json").read_text())["reuse"]["logs"] == [record]
    inputs = json.loads(read_snapshot(out / "snapshot.h5").attrs["inputs"])
    assert inputs[0] == record and [i["path"] for i in inputs[1:]] == [str(out / "model-plain.h5"), str(out / "plan.h5")]
    assert json.loads(read_snapshot(out / "model.h5").attrs["inputs"]) == [record]


def test_minutes_zero_stops_after_the_plan_and_the_plan_evaluates(random_log, tmp_path):
    out = tmp_path / "plan-only"
    result = run_modelac("reuse", random_log, "--task", "turn-left", "--minutes", 0, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["train"] is None
    for line in ("reuse 1/4 relabel + fit with the pose before", "reuse 2/4 fit the points alone", "reuse 3/4 conservative plan"):
        assert line in result.stderr, result.stderr  # the stages on stderr, JSON alone on stdout
    assert "reuse 4/4" not in result.stderr
    assert sorted(p.name for p in out.iterdir()) == ["model-plain.h5", "model.h5", "plan.h5", "reuse.json"]
    result = run_modelac("evaluate", out / "plan.h5", "--task", "turn-left", "--steps", 20, "--trials", 1, "--json")
    assert result.returncode == 0, result.stderr
    assert "left_turn_rate_deg_s" in json.loads(result.stdout)


def test_force_replaces_an_earlier_reuse_run_only(random_log, tmp_path):
    out = tmp_path / "again"
    args = ("reuse", random_log, "--task", "backward", "--minutes", 0, "--out", out)
    assert run_modelac(*args).returncode == 0
    before = (out / "plan.h5").read_bytes()
    assert_one_line_error(run_modelac(*args), "already exists")
    (out / "extra.txt").write_text("an earlier file\n")
    result = run_modelac(*args, "--states", 8, "--force")
    assert result.returncode == 0, result.stderr
    assert not (out / "extra.txt").exists() and (out / "plan.h5").read_bytes() != before
    assert read_snapshot(out / "model-plain.h5").n_states == 8


def test_same_seed_same_run(reused, random_log, tmp_path):
    out, _ = reused
    again = tmp_path / "back"
    assert run_modelac("reuse", random_log, "--task", "backward", "--steps", 30, "--seed", 2, "--out", again).returncode == 0
    assert_same_datasets(out / "snapshot.h5", again / "snapshot.h5")


def test_states_no_threshold_gives_exactly_take_the_nearest_count(random_log, tmp_path):
    """On the session's random log no threshold gives exactly 19 points (the count jumps from 18
    past 19), so reuse --states 19 fits 18, the nearest count below before the one above, both
    models on those points, and says so; 4 points are below the 8 pose points and more than 3
    away from any count a threshold gives: one line, exit 2, no folder."""
    from modelac_cli.errors import InputError

    with pytest.raises(InputError, match="no threshold gives exactly 19"):
        fit_model(FitConfig(logs=(str(random_log),), out=str(tmp_path / "m19.h5"), states=19, task="backward"))
    result = run_modelac("reuse", random_log, "--task", "backward", "--states", 19, "--minutes", 0, "--out", tmp_path / "r19", "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["fit"]["states_asked"] == 19 and summary["fit"]["n_points"] == 18
    assert read_snapshot(tmp_path / "r19" / "model-plain.h5").groups["representation"]["points"].shape[0] == 18
    refused = run_modelac("reuse", random_log, "--task", "backward", "--states", 4, "--minutes", 0, "--out", tmp_path / "r4")
    assert_one_line_error(refused, "no threshold gives between 1 and 7 points")
    assert not (tmp_path / "r4").exists()


def test_the_cycle_start_follows_the_logs_best_cycle(random_log, tmp_path):
    """start = "cycle" (a research setting): plan.h5 follows the cycle that core/cycles.py ranks
    first on the log relabelled for turn-left, recomputed here from the log and the relabelling;
    train starts from it (its first steps command the cycle at the plan's probability or more)."""
    from modelac_cli.core.cycles import pair_stats, ranked_cycles
    from modelac_cli.pipeline.fit_model import STEP_KEYS, read_logs
    from modelac_cli.pipeline.relabel import RELABEL_KEYS, rewards_for
    from modelac_cli.pipeline.robot_check.gait_search import cycles
    from modelac_cli.pipeline.train.reuse import CYCLE_MIN_VISITS, ReuseConfig, reuse

    spec, (log,) = read_logs([str(random_log)], fields=STEP_KEYS + RELABEL_KEYS)
    turn = rewards_for(log.path, log.attrs, log.steps, spec.with_task("turn-left"), "turn-left")
    A = spec.poses.n_actions
    stats = pair_stats(log.steps["action"], turn, log.steps["duration_s"], log.steps["episode"], A)
    rate, best, _ = ranked_cycles(stats, cycles(A, 4), CYCLE_MIN_VISITS)[0]
    out = tmp_path / "cycle"
    summary = reuse(ReuseConfig(logs=(str(random_log),), task="turn-left", out=str(out), start="cycle", steps=60, seed=1))
    assert summary["plan"]["cycle"] == "cycle:" + ",".join(map(str, best)) and summary["plan"]["rate_mrad_per_s"] == pytest.approx(rate)
    assert summary["plan"]["top"][0]["cycle"] == summary["plan"]["cycle"] and len(summary["plan"]["top"]) == 10
    plan_snap = read_snapshot(out / "plan.h5")
    assert plan_snap.attrs["task"] == "turn-left" and plan_snap.groups["policy"]["source"] == "cycle"
    theta = plan_snap.groups["policy"]["theta"]
    after = {c: best[(j + 1) % len(best)] for j, c in enumerate(best)}
    assert theta.shape == (13 * (A + 1), A)  # 13 points x the pose before (or none), as model.h5's states
    assert [int(np.argmax(row)) for row in theta] == [after.get(p, best[0]) for p in range(A + 1)] * (theta.shape[0] // (A + 1))
    commanded = read_log_actions(out / "log.h5")
    follows = np.mean([commanded[i + 1] == after.get(commanded[i], best[0]) for i in range(len(commanded) - 1)])
    assert follows >= 0.6  # 0.7 planned, less where an episode starts anew
    assert json.loads((out / "reuse.json").read_text())["config"]["start"] == "cycle"


def read_log_actions(path):
    from modelac_cli.store.episode_log import read_log

    return read_log(path, fields=("action",)).steps["action"].tolist()


def test_an_unknown_start_is_refused_before_any_file(random_log, tmp_path):
    from modelac_cli.errors import InputError
    from modelac_cli.pipeline.train.reuse import ReuseConfig, reuse

    with pytest.raises(InputError, match="start must be one of plan, cycle"):
        reuse(ReuseConfig(logs=(str(random_log),), task="turn-left", out=str(tmp_path / "x"), start="best", minutes=0))
    assert not (tmp_path / "x").exists()
