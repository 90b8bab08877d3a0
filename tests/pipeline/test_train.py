"""train on the real pybullet crawler: determinism, resume after SIGKILL, online growth, replay,
and --init-policy, each checked against an answer computed here (another run, a hand count, the
actor's update rule)."""

import os
import shutil
import signal
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from modelac_cli.backends.spec import load_robot
from modelac_cli.core import Quantizer, scale_observations, softmax_rows, solve_policy
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import FitConfig, fit_model
from modelac_cli.pipeline.plan import PlanConfig, plan
from modelac_cli.pipeline.representation import pose_points
from modelac_cli.pipeline.train.loop import TrainConfig, train
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import REPO, run_modelac
from tests.h5data import assert_same_datasets, datasets, differs

SPEC = load_robot("crawler")
A = SPEC.poses.n_actions


@pytest.fixture(scope="module")
def model13(random_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "m13.h5"
    fit_model(FitConfig(logs=(str(random_log),), out=str(out), states=13))
    return out


def assert_same_steps(log_a, log_b):
    a, b = read_log(log_a), read_log(log_b)
    assert a.n_steps == b.n_steps
    for name in a.steps:
        if name != "wall_time":
            np.testing.assert_array_equal(a.steps[name], b.steps[name], err_msg=name)


def assert_same_run(run_a, run_b):
    assert_same_datasets(run_a / "snapshot.h5", run_b / "snapshot.h5")
    assert_same_steps(run_a / "log.h5", run_b / "log.h5")
    assert (run_a / "curve.csv").read_text() == (run_b / "curve.csv").read_text()


def test_same_seed_gives_identical_run(model13, tmp_path):
    runs = {}
    for name, seed in (("a", 3), ("b", 3), ("c", 4)):
        runs[name] = tmp_path / name
        train(TrainConfig(model=str(model13), steps=150, seed=seed, out=str(runs[name]), checkpoint_every=50, curve_every=25))
    assert_same_run(runs["a"], runs["b"])
    assert_same_datasets(runs["a"] / "checkpoints" / "step-0000100.h5", runs["b"] / "checkpoints" / "step-0000100.h5")
    assert differs(runs["a"] / "snapshot.h5", runs["c"] / "snapshot.h5")
    assert not np.array_equal(read_log(runs["a"] / "log.h5").steps["action"], read_log(runs["c"] / "log.h5").steps["action"])


# --- resume ---------------------------------------------------------------------------------

RESUME_STEPS = 500


def train_args(out, extra):
    """train's command line, or lab train's where `extra` names a setting train leaves to it."""
    command = ["lab", "train"] if "--threshold" in extra else ["train"]
    return [*command, "--steps", RESUME_STEPS, "--seed", 2, "--checkpoint-every", 50, "--out", out, *extra]


def kill_after_first_checkpoint(out, extra, delay_s):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "modelac_cli", *map(str, train_args(out, extra))]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    while not list((out / "checkpoints").glob("step-*.h5")) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.002)
    time.sleep(delay_s)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL, "train finished before it could be killed"


RESUME_CASES = {
    "grow": lambda m: [],
    "frozen": lambda m: ["--model", m, "--freeze-states"],
    "episodes": lambda m: ["--threshold", "1.5", "--episode-steps", "40"],
}


RESUME_SLOW = ("grow", "frozen")
"""Cases run by make test-slow; "episodes" (resets and falls across the kill) runs in make test."""


@pytest.mark.parametrize("case", [pytest.param(c, marks=pytest.mark.slow) if c in RESUME_SLOW else c for c in RESUME_CASES])
def test_resume_after_sigkill_equals_an_uninterrupted_run(model13, tmp_path, case):
    extra = RESUME_CASES[case](str(model13))
    whole = tmp_path / "whole"
    result = run_modelac(*train_args(whole, extra))
    assert result.returncode == 0, result.stderr
    killed = tmp_path / "killed"
    kill_after_first_checkpoint(killed, extra, delay_s=0.15)
    assert not (killed / "snapshot.h5").exists()
    n_killed = read_log(killed / "log.h5").n_steps
    assert 50 <= n_killed < RESUME_STEPS
    resumed = run_modelac("train", "--resume", "--out", killed)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_run(whole, killed)
    if case == "frozen":
        assert read_snapshot(killed / "snapshot.h5").n_states == 13
    else:
        assert read_snapshot(killed / "snapshot.h5").n_states > A  # states were created online


def cut_run(src, dst, checkpoint_step, log_steps):
    """A copy of a finished run as if killed at `log_steps` with checkpoints up to `checkpoint_step`."""
    shutil.copytree(src, dst)
    for name in ("snapshot.h5", "curve.png"):
        (dst / name).unlink(missing_ok=True)
    for ckpt in (dst / "checkpoints").glob("step-*.h5"):
        if int(ckpt.stem.split("-")[1]) > checkpoint_step:
            ckpt.unlink()
    with h5py.File(dst / "log.h5", "r+") as f:
        f["meta/n_committed"][0] = log_steps


def test_resume_replays_the_steps_after_the_checkpoint(tmp_path):
    """Exactly 37 logged steps after the checkpoint, in the middle of an episode: they are
    replayed through the learner and re-executed on the simulator before training continues."""
    whole = tmp_path / "whole"
    train(TrainConfig(steps=240, seed=5, out=str(whole), checkpoint_every=50, episode_steps=60, threshold=1.5))
    cut = tmp_path / "cut"
    cut_run(whole, cut, checkpoint_step=150, log_steps=187)
    assert read_log(cut / "log.h5").n_steps == 187
    summary = train(TrainConfig(out=str(cut)), resume=True)
    assert summary["steps"] == 240
    assert_same_run(whole, cut)


def test_resume_refuses_a_log_the_learner_did_not_write(tmp_path):
    run = tmp_path / "run"
    train(TrainConfig(steps=60, seed=5, out=str(run), checkpoint_every=20))
    cut = tmp_path / "cut"
    cut_run(run, cut, checkpoint_step=20, log_steps=50)
    with h5py.File(cut / "log.h5", "r+") as f:
        actions = f["steps/action"]
        actions[30] = (int(actions[30]) + 1) % A  # no longer what the learner draws
    result = run_modelac("train", "--resume", "--out", cut)
    assert result.returncode == 2 and "step 30" in result.stderr, result.stderr
    assert not (cut / "snapshot.h5").exists()


# --- online growth --------------------------------------------------------------------------


def test_online_growth_only_appends_states(tmp_path):
    run = tmp_path / "run"
    threshold = 1.2
    train(TrainConfig(steps=200, seed=1, out=str(run), checkpoint_every=50, threshold=threshold, prev_pose_bias=False))
    early = read_snapshot(run / "checkpoints" / "step-0000050.h5")
    final = read_snapshot(run / "snapshot.h5")
    p_early, p_final = early.groups["representation"]["points"], final.groups["representation"]["points"]
    assert len(p_final) > len(p_early) > A
    np.testing.assert_array_equal(p_final[: len(p_early)], p_early)
    # counts only grow where the early checkpoint had them: no state was renumbered
    S0, S1 = len(p_early), len(p_final)
    n_early, n_final = np.zeros((S0, A, S0), np.int64), np.zeros((S1, A, S1), np.int64)
    for snap, n in ((early, n_early), (final, n_final)):
        m = snap.groups["model"]
        np.add.at(n, (m["s"], m["a"], m["s2"]), m["n"])
    assert np.all(n_final[:S0, :, :S0] >= n_early)
    assert n_early.sum() == 50 and n_final.sum() == 200
    # and the grown representation is exactly what assigning the log's observations in order gives
    log = read_log(run / "log.h5")
    center, scale = SPEC.obs_center_scale()
    q = Quantizer(scale_observations(pose_points(SPEC), center, scale), threshold)
    states = []
    for o, o2 in zip(log.steps["obs"], log.steps["next_obs"]):
        states.append((q.assign(scale_observations(o, center, scale))[0], q.assign(scale_observations(o2, center, scale))[0]))
    np.testing.assert_array_equal(q.points, p_final)
    hand = np.zeros((S1, A, S1), np.int64)
    st = np.array(states)
    np.add.at(hand, (st[:, 0], log.steps["action"], st[:, 1]), 1)
    np.testing.assert_array_equal(n_final, hand)


# --- replay ---------------------------------------------------------------------------------


def test_replay_with_the_runs_method_and_seed_reproduces_its_snapshot(model13, tmp_path):
    run = tmp_path / "run"
    train(TrainConfig(model=str(model13), method="modelac", steps=200, seed=4, out=str(run), checkpoint_every=100))
    again = tmp_path / "again"
    result = run_modelac("train", "--replay", run / "log.h5", "--out", again, "--json")
    assert result.returncode == 0, result.stderr
    assert '"same_run": true' in result.stdout
    assert_same_datasets(run / "snapshot.h5", again / "snapshot.h5")
    ac = tmp_path / "ac"
    result = run_modelac("train", "--replay", run / "log.h5", "--method", "ac", "--out", ac, "--json")
    assert result.returncode == 0, result.stderr
    assert '"same_run": false' in result.stdout
    mine, other = datasets(run / "snapshot.h5"), datasets(ac / "snapshot.h5")
    for key in ("representation/points", "model/s", "model/a", "model/s2", "model/n"):
        np.testing.assert_array_equal(mine[key], other[key], err_msg=key)  # same data, same model
    assert not np.array_equal(mine["policy/theta"], other["policy/theta"])  # another critic
    assert read_snapshot(ac / "snapshot.h5").groups["learner"]["method"] == "ac"


# --- init policy ----------------------------------------------------------------------------


def test_init_policy_starts_the_actor_from_the_plan(model13, tmp_path):
    plan_path = tmp_path / "plan.h5"
    plan(PlanConfig(model=str(model13), out=str(plan_path)))
    theta_plan = read_snapshot(plan_path).groups["policy"]["theta"]
    run = tmp_path / "run"
    alpha, gamma = 0.02, 0.9
    train(TrainConfig(model=str(model13), init_policy=str(plan_path), freeze_states=True, steps=1, seed=0, out=str(run), alpha=alpha, gamma=gamma, gamma_per_s=0.0,
                      method="modelac", speed_reward=0.0, prev_pose_bias=False))
    theta = read_snapshot(run / "snapshot.h5").groups["policy"]["theta"]
    # the one step: s0 -a0-> s1 with reward r0, on the frozen 13-state representation
    snap = read_snapshot(model13)
    rep = snapshots.load_representation(snap)
    log = read_log(run / "log.h5")
    s0, _ = rep.state(log.steps["obs"][0], grow=False)
    s1, _ = rep.state(log.steps["next_obs"][0], grow=False)
    a0, r0 = int(log.steps["action"][0]), float(log.steps["reward"][0])
    others = np.arange(13) != s0
    np.testing.assert_array_equal(theta[others], theta_plan[others])
    # theta[s0] += alpha delta (onehot(a0) - pi(s0)), delta from V of the plan's policy in the model
    pi = softmax_rows(theta_plan, 1.0)
    V = solve_policy(snapshots.load_model(snap), pi, gamma)
    delta = r0 + gamma * V[s1] - V[s0]
    expected = theta_plan[s0] + alpha * delta * (np.eye(A)[a0] - pi[s0])
    np.testing.assert_allclose(theta[s0], expected, rtol=1e-9, atol=1e-12)
    assert np.abs(theta_plan).max() > 0  # the plan was informative, so the test could fail


def test_presets_give_the_paper_settings_one_option_away_and_explicit_options_win():
    from modelac_cli.pipeline.train.loop import PAPER_SETTINGS, TrainConfig, config_from_dict, train_config

    paper = train_config("paper", alpha=0.05)
    assert paper.preset == "paper" and paper.alpha == 0.05
    assert all(getattr(paper, k) == v for k, v in PAPER_SETTINGS.items() if k != "alpha")
    assert train_config() == TrainConfig()
    # a config stored before presets existed ran the paper's actor, whatever today's defaults are
    legacy = config_from_dict({"method": "ac", "seed": 3, "alpha": 0.01})
    assert legacy.preset == "paper" and legacy.alpha == 0.01 and legacy.td_scale == PAPER_SETTINGS["td_scale"]
    # a setting added after a run was stored reads as what that run ran with, whatever today's default
    from modelac_cli.pipeline.train.config import LATER_FIELDS, MODELAC_SETTINGS

    assert config_from_dict({"preset": "default", "seed": 3}) == TrainConfig(seed=3, **LATER_FIELDS)
    # the defaults before late cooling and the speed reward are one option away too
    # (docs/lab/notebook.md#24-cooling-late-the-new-defaults)
    before = train_config("modelac")
    assert (before.method, before.alpha, before.gamma, before.gamma_per_s, before.episode_steps, before.reset_warmup) == ("modelac", 0.002, 0.9, 0.0, 0, 0)
    assert (before.speed_reward, before.temperature_end, before.temperature_from) == (0.0, 0.0, 0.0)
    assert all(getattr(before, k) == v for k, v in MODELAC_SETTINGS.items())
    default = TrainConfig()
    assert (default.method, default.speed_reward, default.episode_steps, default.reset_warmup) == ("ac", 0.05, 1000, 5)
    assert (default.temperature_end, default.temperature_from, default.alpha, default.prev_pose_bias) == (0.3, 0.75, 0.004, True)

    old_run = config_from_dict({"preset": "default", "seed": 3})
    assert {k: getattr(old_run, k) for k in LATER_FIELDS} == {"task": "forward", "prev_pose": False, "prev_pose_bias": False, "gamma_per_s": 0.0, "temperature_end": 0.0, "reset_warmup": 0, "rate_baseline": 0.0, "flip_trials": 0, "flip_trials_after": 5.0, "flip_trials_mode": "learn", "speed_reward": 0.0,
                                                                "cull_after": 0.0, "temperature_from": 0.0}
    assert config_from_dict({"preset": "default", "reset_warmup": 5}).reset_warmup == 5
    with pytest.raises(InputError, match="--preset"):
        train_config("fast")


# --- temperature schedule and warm-up resets --------------------------------------------------


def test_the_temperature_anneals_geometrically_over_the_budget():
    from modelac_cli.pipeline.train.config import temperature_at

    timed = TrainConfig(minutes=10, temperature=2.0, temperature_end=0.5, temperature_from=0.0)
    assert temperature_at(timed, 0, 0.0) == 2.0
    assert temperature_at(timed, 7, 300.0) == pytest.approx(1.0)  # half the robot time: sqrt(2 * 0.5)
    assert temperature_at(timed, 9, 600.0) == pytest.approx(0.5)
    assert temperature_at(timed, 9, 900.0) == pytest.approx(0.5)  # past the budget it stays at the end
    counted = TrainConfig(steps=200, temperature=1.0, temperature_end=0.25, temperature_from=0.0)
    assert temperature_at(counted, 100, 55.0) == pytest.approx(0.5)  # no time budget: steps count
    assert temperature_at(TrainConfig(temperature=0.7, temperature_end=0.0), 100, 55.0) == 0.7  # no schedule: constant
    late = TrainConfig(minutes=10, temperature=2.0, temperature_end=0.5, temperature_from=0.6)
    assert temperature_at(late, 5, 0.0) == temperature_at(late, 7, 360.0) == 2.0  # the first 60%: no cooling
    assert temperature_at(late, 9, 480.0) == pytest.approx(1.0)  # half the cooling stretch
    assert temperature_at(late, 9, 600.0) == temperature_at(late, 9, 700.0) == pytest.approx(0.5)


def assert_resumes_and_replays(whole, tmp_path, *, checkpoint_step: int, log_steps: int) -> None:
    """The run in `whole`, killed after `log_steps` logged steps with its checkpoint at
    `checkpoint_step`, resumes to the same run; an offline replay of its log gives the same snapshot."""
    cut = tmp_path / "cut"
    cut_run(whole, cut, checkpoint_step=checkpoint_step, log_steps=log_steps)
    train(TrainConfig(out=str(cut)), resume=True)
    assert_same_run(whole, cut)
    again = tmp_path / "again"
    result = run_modelac("train", "--replay", whole / "log.h5", "--out", again, "--json")
    assert result.returncode == 0, result.stderr
    assert_same_datasets(whole / "snapshot.h5", again / "snapshot.h5")


def test_an_annealed_run_with_warm_up_resets_resumes_and_replays_exactly(tmp_path):
    """--temperature-end and --reset-warmup across a kill in the middle of a warmed-up episode:
    the resumed run equals the whole one, and so does an offline replay of its log."""
    settings = dict(steps=240, seed=5, checkpoint_every=50, episode_steps=60, threshold=1.5, temperature_end=0.25, reset_warmup=3)
    whole = tmp_path / "whole"
    train(TrainConfig(out=str(whole), **settings))
    policy = read_snapshot(whole / "snapshot.h5").groups["policy"]
    assert float(policy["temperature"]) == pytest.approx(0.25)  # the stored policy is the one the run ended with
    assert_resumes_and_replays(whole, tmp_path, checkpoint_step=150, log_steps=187)  # step 187: episode 3, which began with a warm-up
    # without the schedule the learner's own draws leave the log's actions: the replay says so
    result = run_modelac("train", "--replay", whole / "log.h5", "--temperature-end", "0", "--out", tmp_path / "flat")
    assert result.returncode == 2 and "not made by this run's config" in result.stderr


def test_a_run_with_flip_trials_resumes_and_replays_exactly(tmp_path):
    """--flip-trials 20 on the crawler, killed in the middle of a trial: the resumed run equals
    the whole one, and so does an offline replay of its log; trials were judged on the way."""
    settings = dict(steps=200, seed=3, checkpoint_every=50, threshold=1.5, flip_trials=20, flip_trials_after=0.0)
    whole = tmp_path / "whole"
    train(TrainConfig(out=str(whole), **settings))
    learner = read_snapshot(whole / "snapshot.h5").groups["learner"]
    assert int(learner["trial_trials"]) == 6 and int(learner["trial_t"]) == 200  # segments N T T N T T N T T N
    assert_resumes_and_replays(whole, tmp_path, checkpoint_step=100, log_steps=111)  # step 111: inside the trial of steps 100-119


def test_a_run_paid_for_time_resumes_and_replays_exactly(tmp_path):
    """--speed-reward on the crawler with states growing: the learner's speed sums grow with the
    model, survive the checkpoint, and an offline replay of the log rebuilds them."""
    settings = dict(steps=160, seed=4, checkpoint_every=50, threshold=1.5, speed_reward=0.05)
    whole = tmp_path / "whole"
    train(TrainConfig(out=str(whole), **settings))
    learner = read_snapshot(whole / "snapshot.h5").groups["learner"]
    assert learner["speed_sum"].shape == (int(learner["n_states"]) * A,) and int(learner["n_states"]) > A
    assert_resumes_and_replays(whole, tmp_path, checkpoint_step=100, log_steps=130)


def test_a_run_with_draws_resumes_and_replays_exactly(tmp_path):
    """--draws 2 --draw-minutes 0.05 --draw-resets on the crawler (3 s of robot time each, in a
    12 s budget, episodes of 40 steps), killed in the second draw with its checkpoint in the first: the
    resumed run equals the whole one, and so does an offline replay; each draw ended with an
    episode, so the second began from a reset; the snapshot's policy is the chosen draw's."""
    settings = dict(steps=10_000, minutes=0.2, seed=6, checkpoint_every=50, threshold=1.5, draws=2, draw_minutes=0.05, episode_steps=40, draw_resets=True)
    whole = tmp_path / "whole"
    train(TrainConfig(out=str(whole), **settings))
    snap = read_snapshot(whole / "snapshot.h5")
    learner = snap.groups["learner"]
    chosen = int(learner["chosen"])
    assert float(learner["draw_s"]) == pytest.approx(3.0) and chosen in (0, 1) and chosen == int(np.argmax(learner["scores"]))
    np.testing.assert_array_equal(snap.groups["policy"]["theta"], learner[f"d{chosen}_theta"])
    assert not np.array_equal(learner["d0_theta"], learner["d1_theta"])
    log = read_log(whole / "log.h5")
    assert log.n_steps > 150 and bool(learner["at_episode_end"])  # the draws (60-80 steps each) and the chosen one's continuation
    episodes = log.steps["episode"]
    robot_time = np.cumsum(log.steps["duration_s"])
    first_draw_end = int(np.argmax(robot_time >= 3.0))  # the step that used the first draw's 3 s
    assert episodes[first_draw_end] == episodes[first_draw_end - 1]  # the draw ran on to its episode's end
    assert_resumes_and_replays(whole, tmp_path, checkpoint_step=50, log_steps=90)


def test_automatic_draws_leave_the_chosen_one_a_third_of_the_budget():
    from modelac_cli.lab.draws import draw_count
    from modelac_cli.pipeline.train.config import check_config

    assert draw_count(TrainConfig(minutes=15)) == 1  # the default: one learner
    assert [draw_count(TrainConfig(minutes=m, draws=0)) for m in (5, 10, 15, 22.4, 22.5, 30)] == [1, 1, 2, 2, 3, 4]
    assert draw_count(TrainConfig(minutes=15, draws=0, draw_minutes=2.5)) == 4
    assert draw_count(TrainConfig(steps=5000, draws=0)) == 1  # no time budget: one learner
    assert draw_count(TrainConfig(minutes=15, draws=0, method="rnd-dp")) == draw_count(TrainConfig(minutes=15, draws=0, flip_trials=20)) == 1
    assert draw_count(TrainConfig(minutes=15, draws=0, method="modelac", policies=2)) == 1
    assert draw_count(TrainConfig(minutes=5, draws=3, draw_minutes=1)) == 3
    check_config(TrainConfig(minutes=15, draws=2))
    with pytest.raises(InputError, match="needs a --minutes budget beyond them"):
        check_config(TrainConfig(minutes=10, draws=2))
    with pytest.raises(InputError, match="needs a --minutes budget"):
        check_config(TrainConfig(draws=2))
    with pytest.raises(InputError, match="rnd-dp has no actor"):
        check_config(TrainConfig(method="rnd-dp", minutes=15, draws=2))
    with pytest.raises(InputError, match="--policies"):
        check_config(TrainConfig(method="modelac", minutes=15, draws=2, policies=2))
    with pytest.raises(InputError, match="--draw-resets"):
        check_config(TrainConfig(minutes=15, draws=2, draw_resets=True, episode_steps=0))
    from modelac_cli.pipeline.train.learner_setup import learner_kwargs

    from modelac_cli.lab.learners.draws import Draws

    made = learner_kwargs(TrainConfig(minutes=15, draws=2, draw_floor=0.0))["composite"]  # the lab's composite learner
    assert made.func == Draws.build
    assert {k: made.keywords[k] for k in ("draws", "draw_s", "floor", "at_episode_end")} == {"draws": 2, "draw_s": 300.0, "floor": 0.0, "at_episode_end": False}
    assert "composite" not in learner_kwargs(TrainConfig(minutes=15))  # the default: one learner, not wrapped


def test_draws_end_mid_episode_by_default(tmp_path):
    """Without --draw-resets the first draw ends at the step that uses its 3 s, inside an
    episode (of 1000 steps), and the second member acts from the next step on."""
    settings = dict(steps=10_000, minutes=0.15, seed=2, threshold=1.5, draws=2, draw_minutes=0.05)
    train(TrainConfig(out=str(tmp_path / "run"), **settings))
    learner = read_snapshot(tmp_path / "run" / "snapshot.h5").groups["learner"]
    log = read_log(tmp_path / "run" / "log.h5")
    assert not bool(learner["at_episode_end"]) and set(log.steps["episode"]) == {0}
    first = int(np.argmax(np.cumsum(log.steps["duration_s"]) >= 3.0)) + 1  # steps of the first draw
    second = int(np.argmax(np.cumsum(log.steps["duration_s"][first:]) >= 3.0)) + 1
    assert int(learner["d0_steps"]) + int(learner["d1_steps"]) == log.n_steps
    left = 1 - int(learner["chosen"])  # the member not chosen learned over its draw alone
    assert int(learner[f"d{left}_steps"]) == (first, second)[left]


def test_warm_up_resets_start_each_later_episode_from_a_random_posture(tmp_path):
    from modelac_cli.backends.registry import open_robot

    runs = {}
    for warmup in (0, 4):
        runs[warmup] = tmp_path / f"w{warmup}"
        train(TrainConfig(steps=90, seed=7, episode_steps=30, reset_warmup=warmup, out=str(runs[warmup])))
    plain, warmed = (read_log(runs[w] / "log.h5").steps for w in (0, 4))
    np.testing.assert_array_equal(plain["obs"][:30], warmed["obs"][:30])  # the first episode starts as always
    robot = open_robot(SPEC, seed=8)
    try:
        reset_obs = robot.reset(8)  # episode 1 resets with seed 7 + 1
        rng = np.random.default_rng(8)
        for _ in range(4):  # the warm-up: 4 uniform poses from a generator of the episode's seed
            obs = robot.execute(SPEC.poses.targets_u[int(rng.integers(A))]).obs
    finally:
        robot.close()
    np.testing.assert_array_equal(plain["obs"][30], reset_obs)
    np.testing.assert_array_equal(warmed["obs"][30], obs)
    assert not np.array_equal(obs, reset_obs)
    assert list(warmed["episode"][[29, 30, 60]]) == [0, 1, 2] and read_log(runs[4] / "log.h5").n_steps == 90  # not logged
