"""train --prev-pose: the learner's state holds the representation's state and the pose commanded
last (A + 1 states per point), on the crawler and by hand."""

from __future__ import annotations

import json
import shutil

import h5py
import numpy as np
import pytest

from modelac_cli.backends.spec import load_robot
from modelac_cli.pipeline.controllers import PolicyController, PrevPose
from modelac_cli.pipeline.representation import new_representation
from modelac_cli.pipeline.train import TrainConfig, train
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import run_modelac
from tests.pipeline.test_train import assert_resumes_and_replays, model13  # noqa: F401  (model13: a fixture)

SPEC = load_robot("crawler")
A = SPEC.poses.n_actions


def test_the_state_counts_the_pose_commanded_last_or_none():
    memory = PrevPose(A)
    assert memory.state(3) == 3 * (A + 1) + A  # an episode's first step: no pose yet
    memory.last = 5
    assert memory.state(3) == 3 * (A + 1) + 5 and memory.state(3, 0) == 3 * (A + 1)
    memory.forget()
    assert memory.last == A
    assert PrevPose.n_states(13, A) == 13 * (A + 1)


def test_a_policy_of_the_previous_pose_alone_walks_a_cycle_whatever_it_observes():
    """theta puts 50 on pose 7 after pose 6, on 6 after 7, and on 6 before any pose, in every
    point alike: sampled, the controller commands 6, 7, 6, 7 ... from observations drawn at random."""
    rep = new_representation(SPEC, "poses", 2.0)
    rep.prev_pose = True
    S = rep.quantizer.n_states
    theta = np.zeros((PrevPose.n_states(S, A), A))
    for s in range(S):
        theta[s * (A + 1) + 6, 7] = theta[s * (A + 1) + 7, 6] = theta[s * (A + 1) + A, 6] = 50.0
    controller = PolicyController(theta, 1.0, rep, np.random.default_rng(0), greedy=False)
    rng = np.random.default_rng(1)
    actions = []
    for step in range(12):
        obs = np.concatenate([SPEC.u_to_angle(rng.random(SPEC.n_joints)), rng.integers(0, 2, 4).astype(float)])
        actions.append(controller.act(obs, step))
        controller.observe(obs, actions[-1], None)
    assert actions == [6, 7] * 6


@pytest.fixture(scope="module")
def prev_run(tmp_path_factory):
    """240 steps on the crawler with --prev-pose, states growing, episodes of 60 steps."""
    whole = tmp_path_factory.mktemp("prev") / "whole"
    train(TrainConfig(steps=240, seed=5, out=str(whole), checkpoint_every=50, episode_steps=60, threshold=1.5, prev_pose=True))
    return whole


def test_a_run_keeps_a_state_per_point_and_previous_pose(prev_run):
    """The snapshot holds A + 1 learner states per point; the steps counted from a 'no pose yet'
    state are the episodes' first steps, and every other step's state names the action before it."""
    snap = read_snapshot(prev_run / "snapshot.h5")
    points = snap.groups["representation"]["points"].shape[0]
    assert int(snap.groups["representation"]["prev_pose"]) == 1 and points > A  # the states grew
    assert snap.groups["policy"]["theta"].shape == (points * (A + 1), A)
    model = snap.groups["model"]
    assert int(model["n_states"]) == points * (A + 1)
    log = read_log(prev_run / "log.h5")
    episodes = log.steps["episode"]
    firsts = int(np.sum(np.r_[True, episodes[1:] != episodes[:-1]]))
    counts = np.zeros(A + 1, dtype=int)
    np.add.at(counts, model["s"] % (A + 1), model["n"])
    assert counts[A] == firsts
    later = np.r_[False, episodes[1:] == episodes[:-1]]
    expected = np.bincount(log.steps["action"][:-1][later[1:]], minlength=A + 1)
    np.testing.assert_array_equal(counts[:A], expected[:A])


def test_a_run_with_the_previous_pose_resumes_and_replays_exactly(prev_run, tmp_path):
    """Killed in the middle of episode 3 with its checkpoint in episode 2: the resumed run equals
    the whole one (the checkpoint keeps the pose commanded last), and an offline replay too."""
    assert_resumes_and_replays(prev_run, tmp_path, checkpoint_step=150, log_steps=187)


def test_a_plain_model_gives_its_points_and_not_its_counts(model13, tmp_path):
    out = tmp_path / "run"
    train(TrainConfig(model=str(model13), freeze_states=True, steps=50, seed=1, out=str(out), prev_pose=True))
    snap = read_snapshot(out / "snapshot.h5")
    assert snap.groups["representation"]["points"].shape[0] == 13
    assert int(np.sum(snap.groups["model"]["n"])) == 50  # only the run's own steps
    result = run_modelac("evaluate", out / "snapshot.h5", "--steps", "20", "--trials", "1", "--json")
    assert result.returncode == 0, result.stderr
    result = run_modelac("inspect", out / "snapshot.h5", "--json")
    info = json.loads(result.stdout)
    assert info["prev_pose"] is True and info["n_states"] == 13 and info["learner_states"] == 13 * (A + 1)


@pytest.mark.parametrize("args, says", [
    (("plan", "{snap}", "--out", "{tmp}/p.h5"), "plan works on plain states only"),
    (("show", "{snap}", "--out", "{tmp}/g.dot"), "the state graph works on plain states only"),
    (("train", "--model", "{snap}", "--steps", "5", "--out", "{tmp}/t"), "train on it with --prev-pose"),
    (("train", "--prev-pose", "--init-policy", "{snap}", "--steps", "5", "--out", "{tmp}/t"), "--init-policy gives a policy on plain states"),
    (("train", "--method", "ppo", "--prev-pose", "--steps", "5", "--out", "{tmp}/t"), "--prev-pose is an option of modelac's learners"),
])
def test_what_works_on_plain_states_refuses_a_previous_pose_snapshot(prev_run, tmp_path, args, says):
    argv = [a.format(snap=prev_run / "snapshot.h5", tmp=tmp_path) for a in args]
    result = run_modelac(*argv)
    assert result.returncode == 2, result.stderr
    assert says in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_a_snapshot_whose_flag_disagrees_with_its_model_is_refused(prev_run, tmp_path):
    """The flag says how many learner states the points make: cleared on a --prev-pose snapshot,
    the model's A + 1 states per point no longer fit, and reading it says so in one line."""
    bad = tmp_path / "bad.h5"
    shutil.copy(prev_run / "snapshot.h5", bad)
    with h5py.File(bad, "r+") as f:
        f["representation"].attrs["prev_pose"] = 0
    result = run_modelac("evaluate", bad, "--steps", "5", "--trials", "1")
    assert result.returncode == 2 and "model has" in result.stderr and len(result.stderr.strip().splitlines()) == 1


def test_a_run_with_the_previous_pose_bias_resumes_and_replays_exactly(tmp_path):
    """--prev-pose-bias on the crawler, states growing: the snapshot's policy is the sum of the
    learner's two tables, and a run killed mid-episode resumes and replays to the same snapshot."""
    whole = tmp_path / "whole"
    train(TrainConfig(steps=240, seed=6, out=str(whole), checkpoint_every=50, episode_steps=60, threshold=1.5, prev_pose_bias=True))
    snap = read_snapshot(whole / "snapshot.h5")
    learner, theta = snap.groups["learner"], snap.groups["policy"]["theta"]
    points = snap.groups["representation"]["points"].shape[0]
    assert int(snap.groups["representation"]["prev_pose"]) == 1 and learner["bias_point"].shape == (points, A)
    np.testing.assert_allclose(theta, (learner["bias_point"][:, None, :] + learner["bias_prev"][None, :, :]).reshape(-1, A))
    assert_resumes_and_replays(whole, tmp_path, checkpoint_step=150, log_steps=187)


@pytest.mark.parametrize("extra", [("--method", "rnd-dp"), ("--entropy", "1"), ("--flip-trials", "20")])
def test_the_previous_pose_bias_refuses_what_it_cannot_do(tmp_path, extra):
    result = run_modelac("train", "--prev-pose-bias", *extra, "--steps", "5", "--out", tmp_path / "t")
    assert result.returncode == 2 and "--prev-pose-bias is an actor's" in result.stderr
    assert not any(tmp_path.iterdir())
