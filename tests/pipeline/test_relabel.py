"""Relabelling on real crawler logs (pipeline/relabel.py): a forward log scored for forward gives
back its own rewards to the float, scored for backward it gives what a hand computation from its
logged poses gives, and fit-model / train --replay --task use those rewards."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

from modelac_cli.backends.spec import load_robot, load_robot_folder, robots_root
from modelac_cli.pipeline.relabel import relabelled_rewards
from modelac_cli.pipeline import snapshots
from modelac_cli.store.episode_log import read_log
from tests.conftest import run_modelac

STEPS, EPISODE = 200, 70


@pytest.fixture(scope="module")
def forward_log(tmp_path_factory):
    """A crawler collect log of random poses, forward task, with two resets (three episodes)."""
    path = tmp_path_factory.mktemp("relabel") / "forward.h5"
    result = run_modelac("--quiet", "collect", "--steps", STEPS, "--episode-steps", EPISODE, "--seed", 4, "--out", path)
    assert result.returncode == 0, result.stderr
    return path


def yaw(q) -> float:
    x, y, z, w = q
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_relabelling_a_forward_log_for_forward_gives_back_its_rewards_to_the_float(forward_log):
    log = read_log(forward_log)
    assert log.attrs["task"] == "forward" and len(set(log.steps["episode"].tolist())) == 3
    again = relabelled_rewards(log.steps, load_robot("crawler"), "forward")
    assert np.array_equal(again, log.steps["reward"])
    assert np.abs(log.steps["reward"]).max() > 1.0  # mm: the steps moved, so equality says something


def test_the_log_keeps_each_steps_start_pose_and_heading_state(forward_log):
    """Inside an episode a step starts where the last one ended; an episode starts at the reset
    pose (near the origin, heading +x), with the net turn at 0."""
    steps = read_log(forward_log).steps
    episode = steps["episode"]
    inside = np.flatnonzero(episode[1:] == episode[:-1]) + 1
    assert np.array_equal(steps["start_pose"][inside], steps["body_pose"][inside - 1])
    firsts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    assert len(firsts) == 3
    assert np.abs(steps["start_pose"][firsts, :2]).max() < 0.05
    assert np.array_equal(steps["heading"][firsts, 1], np.zeros(3))
    assert np.abs(steps["heading"][:, 0]).max() < 0.05  # rad: every episode reset facing +x


def test_relabelling_for_backward_is_the_hand_computation_from_the_logged_poses(forward_log):
    """backward r = -1000 (dx cos yaw0 + dy sin yaw0) - 160 |turn| mm, yaw0 the step's start
    heading; checked on the first steps, an episode's first step and a late one."""
    log = read_log(forward_log)
    steps = log.steps
    backward = relabelled_rewards(steps, load_robot("crawler"), "backward")
    for i in (0, 1, 2, EPISODE, EPISODE + 1, STEPS - 1):
        start, end = steps["start_pose"][i], steps["body_pose"][i]
        dx, dy = end[0] - start[0], end[1] - start[1]
        y0, y1 = yaw(start[3:]), yaw(end[3:])
        turn = (y1 - y0 + math.pi) % (2 * math.pi) - math.pi
        hand = -1000.0 * (dx * math.cos(y0) + dy * math.sin(y0)) - 160.0 * abs(turn)
        assert steps["end_reason"][i] != 4  # no fall among them (a fall pays 0)
        assert backward[i] == pytest.approx(hand, abs=1e-9), i
    # forward and backward differ by twice the travel: forward + backward = -2 x the turn penalty
    turns = np.array([abs((yaw(e[3:]) - yaw(s[3:]) + math.pi) % (2 * math.pi) - math.pi) for s, e in zip(steps["start_pose"], steps["body_pose"])])
    standing = steps["end_reason"] != 4
    assert np.allclose((backward + steps["reward"])[standing], -2 * 160.0 * turns[standing], atol=1e-9)


def test_fit_model_task_relabels_and_records_the_task(forward_log, tmp_path):
    """fit-model --task backward: the model's reward sums are the relabelled rewards (the same
    states as the forward fit), the snapshot and a plan of it say backward."""
    fwd, bwd, plan = tmp_path / "fwd.h5", tmp_path / "bwd.h5", tmp_path / "plan.h5"
    for out, extra in ((fwd, ()), (bwd, ("--task", "backward"))):
        result = run_modelac("--quiet", "fit-model", forward_log, "--states", 13, "--out", out, "--json", *extra)
        assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["task"] == "backward" and summary["relabelled"] == [str(forward_log)]
    a, b = snapshots.read(fwd), snapshots.read(bwd)
    assert a.attrs["task"] == "forward" and b.attrs["task"] == "backward" and b.attrs["reward_unit"] == "mm"
    assert np.array_equal(a.groups["model"]["n"], b.groups["model"]["n"])
    steps = read_log(forward_log).steps
    backward = relabelled_rewards(steps, load_robot("crawler"), "backward")
    assert b.groups["model"]["reward_sum"].sum() == pytest.approx(backward.sum(), abs=1e-6)
    assert a.groups["model"]["reward_sum"].sum() == pytest.approx(steps["reward"].sum(), abs=1e-6)
    result = run_modelac("--quiet", "plan", bwd, "--out", plan, "--json")
    assert result.returncode == 0, result.stderr
    planned = json.loads(result.stdout)
    assert planned["task"] == "backward" and "model_reward_mm_per_s" in planned and "model_speed_mm_s" not in planned
    assert snapshots.read(plan).attrs["task"] == "backward"
    split = tmp_path / "split.h5"  # split keeps the snapshot's task and relabels the logs for it
    result = run_modelac("--quiet", "split", bwd, forward_log, "--splits", 1, "--out", split)
    assert result.returncode == 0, result.stderr
    s = snapshots.read(split)
    assert s.attrs["task"] == "backward" and s.groups["model"]["reward_sum"].sum() == pytest.approx(backward.sum(), abs=1e-6)


def test_train_replay_task_relabels_the_log(forward_log, tmp_path):
    """--replay of a collect log for turn-left: the learner's curve sums the turn-left rewards."""
    out = tmp_path / "replay"
    result = run_modelac("--quiet", "train", "--replay", forward_log, "--task", "turn-left", "--method", "ac", "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["relabelled"] is True and summary["task"] == "turn-left"
    steps = read_log(forward_log).steps
    left = relabelled_rewards(steps, load_robot("crawler"), "turn-left")
    curve_time = steps["duration_s"].sum()
    assert summary["train_reward_per_s"] == pytest.approx(left.sum() / curve_time, rel=1e-9)
    assert json.loads((out / "config.json").read_text())["config"]["task"] == "turn-left"


def test_a_training_log_with_warm_up_resets_relabels_exactly_under_frame_reset_and_net_turn(tmp_path):
    """train resets every 40 steps after 5 unlogged random poses: the log's heading state carries
    the warm-up's net turn and the reset heading, so on a robot paid along the reset heading with
    a net-turn penalty a forward relabel still gives back every reward to the float."""
    folder = tmp_path / "reset-crawler"
    shutil.copytree(robots_root() / "crawler", folder)
    toml = folder / "robot.toml"
    text = toml.read_text().replace('frame = "step"', 'frame = "reset"\nnet_turn_penalty_mm_per_rad = 300.0\nnet_turn_window_s = 0.8', 1)
    toml.write_text(text)
    out = tmp_path / "run"
    result = run_modelac("--quiet", "train", "--robot", folder, "--steps", 130, "--episode-steps", 40, "--seed", 2, "--out", out)
    assert result.returncode == 0, result.stderr
    steps = read_log(out / "log.h5").steps
    firsts = np.flatnonzero(np.r_[False, steps["episode"][1:] != steps["episode"][:-1]])
    assert len(firsts) == 3 and np.abs(steps["heading"][firsts, 1]).max() > 0  # the warm-up turned the body
    again = relabelled_rewards(steps, load_robot_folder(folder), "forward")
    assert np.array_equal(again, steps["reward"])


def test_a_backward_run_names_its_speeds_for_backward_and_its_files_say_so(tmp_path):
    """train --task backward: the log's rewards are the backward scores of its poses (the
    simulator paid through tasks.score), the summary's speeds are backward speeds measured from
    the poses (minus the forward speed), no figure is called forward; evaluate reports the
    snapshot's task, and another task under that task's name."""
    from modelac_cli.pipeline.inspect import forward_speed

    out = tmp_path / "back"
    result = run_modelac("--quiet", "train", "--task", "backward", "--steps", 150, "--episode-steps", 60, "--seed", 1, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    log = read_log(out / "log.h5")
    assert log.attrs["task"] == "backward" and snapshots.read(out / "snapshot.h5").attrs["task"] == "backward"
    assert np.array_equal(relabelled_rewards(log.steps, load_robot("crawler"), "backward"), log.steps["reward"])
    assert summary["task"] == "backward" and not [k for k in summary if "forward" in k]
    assert summary["train_backward_speed_mm_s"] == pytest.approx(-forward_speed(log.steps), rel=1e-12)
    result = run_modelac("--quiet", "evaluate", out / "snapshot.h5", "--steps", 30, "--trials", 1, "--json")
    assert result.returncode == 0, result.stderr
    ev = json.loads(result.stdout)
    assert ev["task"] == "backward" and "backward_speed_mm_s" in ev and "forward_speed_mm_s" not in ev
    result = run_modelac("--quiet", "evaluate", out / "snapshot.h5", "--steps", 30, "--trials", 1, "--task", "turn-left", "--json")
    ev = json.loads(result.stdout)
    assert "left_turn_rate_deg_s" in ev and ev["per_trial_deg_s"] == [ev["left_turn_rate_deg_s"]]
    assert "learned for the task backward" in ev["speeds_measured"]
