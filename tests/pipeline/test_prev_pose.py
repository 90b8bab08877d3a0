"""lab train --prev-pose: the learner's state holds the representation's state and the pose commanded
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
from modelac_cli.pipeline.train.loop import TrainConfig, train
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
    (("lab", "train", "--no-prev-pose-bias", "--model", "{snap}", "--steps", "5", "--out", "{tmp}/t"), "train on it with --prev-pose or --prev-pose-bias"),
    (("train", "--init-policy", "{snap}", "--steps", "5", "--out", "{tmp}/t"), "its representation differs from the training representation"),
    (("lab", "train", "--no-prev-pose-bias", "--init-policy", "{snap}", "--steps", "5", "--out", "{tmp}/t"), "train on it with --prev-pose"),
    (("lab", "train", "--method", "ppo", "--prev-pose", "--steps", "5", "--out", "{tmp}/t"), "--prev-pose is an option of modelac's learners"),
])
def test_what_works_on_plain_states_refuses_a_previous_pose_snapshot(prev_run, tmp_path, args, says):
    argv = [a.format(snap=prev_run / "snapshot.h5", tmp=tmp_path) for a in args]
    result = run_modelac(*argv)
    assert result.returncode == 2, result.stderr
    assert says in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_plan_plans_on_the_states_with_the_previous_pose_and_evaluate_follows_it(prev_run, tmp_path):
    """plan on a --prev-pose snapshot: value iteration on its learner states (A + 1 per point),
    each state's greedy pose the argmax of its Q; evaluate runs the plan, remembering the pose."""
    out = tmp_path / "plan.h5"
    result = run_modelac("plan", prev_run / "snapshot.h5", "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    plan = read_snapshot(out)
    points = plan.groups["representation"]["points"].shape[0]
    assert int(plan.groups["representation"]["prev_pose"]) == 1
    Q = plan.groups["values"]["Q"]
    assert Q.shape == (points * (A + 1), A) and plan.groups["policy"]["theta"].shape == Q.shape
    np.testing.assert_array_equal(plan.groups["values"]["greedy"], Q.argmax(axis=1))
    assert json.loads(result.stdout)["n_states"] == points * (A + 1)
    result = run_modelac("evaluate", out, "--steps", "20", "--trials", "1", "--json")
    assert result.returncode == 0, result.stderr


def test_the_state_graph_draws_a_previous_pose_snapshot_per_point(prev_run):
    """show on a --prev-pose snapshot: one node per point; its visits are those of its A + 1
    learner states, its policy their policies weighted by those visits, and its edges (observed)
    the counts of its learner states' steps into each point, worked out here by hand."""
    from modelac_cli.core import softmax_rows
    from modelac_cli.pipeline.pictures.state_graph import build

    snap = read_snapshot(prev_run / "snapshot.h5")
    points = snap.groups["representation"]["points"].shape[0]
    m, pol = snap.groups["model"], snap.groups["policy"]
    counts = np.zeros((points, A + 1, points))
    np.add.at(counts, (m["s"] // (A + 1), m["s"] % (A + 1), m["s2"] // (A + 1)), m["n"])
    visits = counts.sum(axis=2)  # (point, previous pose)
    graph = build(snap, SPEC, rule="policy", min_prob=0.05)
    assert graph.n_states == points and "previous pose" in graph.title
    np.testing.assert_array_equal(graph.visits, visits.sum(axis=1))
    pi = softmax_rows(pol["theta"], float(pol["temperature"])).reshape(points, A + 1, A)
    visited = visits.sum(axis=1) > 0
    mixed = np.einsum("sp,spa->sa", visits[visited], pi[visited]) / visits[visited].sum(axis=1, keepdims=True)
    np.testing.assert_array_equal(graph.best_action[visited], mixed.argmax(axis=1))
    np.testing.assert_allclose(graph.best_prob[visited], mixed.max(axis=1))
    observed = build(snap, SPEC, rule="observed", min_prob=0.05)
    by_hand = counts.sum(axis=1)[visited] / visits.sum(axis=1)[visited, None]
    edges = {(s, t): p for s, t, p in observed.edges}
    for i, s in enumerate(np.flatnonzero(visited)):
        for t in range(points):
            if t != s and by_hand[i, t] >= 0.05:
                assert edges[(s, t)] == pytest.approx(by_hand[i, t])
    assert len(edges) == sum(1 for i, s in enumerate(np.flatnonzero(visited)) for t in range(points) if t != s and by_hand[i, t] >= 0.05)
    result = run_modelac("show", prev_run / "snapshot.h5", "--out", prev_run.parent / "graph.dot")
    assert result.returncode == 0, result.stderr


def test_split_refines_the_points_of_a_previous_pose_snapshot_into_plain_states(prev_run, tmp_path):
    """split on a --prev-pose snapshot: its points are split on the log's data, and the result's
    states are the new points (no previous pose): its model counts every step of the log once."""
    out = tmp_path / "split.h5"
    result = run_modelac("split", prev_run / "snapshot.h5", prev_run / "log.h5", "--splits", "1", "--min-visits", "5", "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    snap = read_snapshot(out)
    before = read_snapshot(prev_run / "snapshot.h5").groups["representation"]["points"]
    points = snap.groups["representation"]["points"]
    assert int(snap.groups["representation"]["prev_pose"]) == 0
    assert int(snap.groups["model"]["n_states"]) == points.shape[0] >= before.shape[0]
    assert int(np.sum(snap.groups["model"]["n"])) == read_log(prev_run / "log.h5").n_steps


def test_a_plan_on_plain_states_starts_the_point_table_or_every_previous_pose(model13, tmp_path):
    """--init-policy from a plan of a plain model: with the previous-pose bias (the default) the
    points' table is the plan's theta and the previous-pose table zero, so each learner state
    (point, pose before) starts at its point's planned row; with --prev-pose every one of them does."""
    from modelac_cli.pipeline.train.learner_setup import new_learner
    from modelac_cli.pipeline.train.config import train_config

    plan = tmp_path / "plan.h5"
    assert run_modelac("plan", model13, "--out", plan).returncode == 0
    planned = read_snapshot(plan).groups["policy"]["theta"]
    learner, rep = new_learner(train_config(model=str(model13), init_policy=str(plan)), SPEC)
    assert learner.prev_pose_bias and rep.prev_pose
    np.testing.assert_array_equal(learner.actor.point, planned)
    assert not learner.actor.prev.any()
    np.testing.assert_array_equal(learner.actor.theta, np.repeat(planned, A + 1, axis=0))
    learner, _ = new_learner(train_config(model=str(model13), init_policy=str(plan), prev_pose=True), SPEC)
    assert not learner.prev_pose_bias
    np.testing.assert_array_equal(learner.actor.theta, np.repeat(planned, A + 1, axis=0))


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


@pytest.mark.parametrize("extra", [("--method", "rnd-dp"), ("--entropy", "1"), ("--flip-trials", "20"), ("--prev-pose",),
                                   ("--policies", "2", "--method", "modelac")])
def test_the_previous_pose_bias_refuses_what_it_cannot_do(tmp_path, extra):
    result = run_modelac("lab", "train", "--prev-pose-bias", *extra, "--steps", "5", "--out", tmp_path / "t")
    assert result.returncode == 2 and "--prev-pose-bias is for one actor-critic learning on points: not with" in result.stderr
    assert extra[0] in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_a_replay_that_asks_for_the_bias_where_it_does_not_apply_is_refused(prev_run, tmp_path):
    result = run_modelac("lab", "train", "--replay", prev_run / "log.h5", "--method", "rnd-dp", "--prev-pose-bias", "--out", tmp_path / "r")
    assert result.returncode == 2 and "not with --method rnd-dp" in result.stderr and len(result.stderr.strip().splitlines()) == 1
    assert not any(tmp_path.iterdir())


def test_the_previous_pose_bias_is_the_default_where_it_applies():
    """On for ac; for modelac only when asked; off, not refused, where it does not apply when it is
    not asked for; off in the paper's and modelac's presets, with --no-prev-pose-bias, and in runs
    stored before it existed (they ran on plain states)."""
    from modelac_cli.pipeline.train.config import config_from_dict, train_config

    assert train_config().prev_pose_bias and train_config(method="modelac", prev_pose_bias=True).prev_pose_bias
    for given in ({"method": "modelac"}, {"method": "rnd-dp"}, {"method": "ppo"}, {"entropy": 0.1}, {"prev_pose": True}, {"flip_trials": 20},
                  {"method": "modelac", "policies": 2}, {"method": "modelac", "model_actor": 0.1}):
        assert not train_config(**given).prev_pose_bias, given
    assert not train_config("paper").prev_pose_bias and not train_config("modelac").prev_pose_bias
    from modelac_cli.pipeline.train.config import config_from_table  # an experiment's trials

    assert config_from_table({"preset": "default"}, method="ac").prev_pose_bias
    assert not config_from_table({"preset": "default"}, method="modelac").prev_pose_bias
    assert config_from_table({"preset": "default", "prev_pose_bias": True}, method="modelac").prev_pose_bias
    assert not train_config(prev_pose_bias=False).prev_pose_bias
    assert not config_from_dict({"preset": "default", "method": "ac"}).prev_pose_bias
    assert config_from_dict({"preset": "default", "method": "ac", "prev_pose_bias": True}).prev_pose_bias


def test_the_bias_follows_a_method_given_to_a_replay_or_a_config_file(prev_run, tmp_path):
    """A method given on the command line sets the bias's default for it: a replay of an `ac` log
    (on by default) with --method modelac runs modelac on plain states, and with --prev-pose-bias
    on the previous pose; a TOML file naming modelac runs on plain states unless it names the bias."""
    from modelac_cli.pipeline.train.replay import replay_config
    from modelac_cli.pipeline.train.run_config import load_train_config

    log = tmp_path / "ac" / "log.h5"
    train(TrainConfig(steps=30, seed=2, out=str(log.parent)))
    assert TrainConfig().prev_pose_bias
    assert not replay_config(str(log), {"method": "modelac"}).train.prev_pose_bias
    assert replay_config(str(log), {"method": "modelac", "prev_pose_bias": True}).train.prev_pose_bias
    assert replay_config(str(log), {}).train.prev_pose_bias  # the run as it ran
    toml = tmp_path / "m.toml"
    toml.write_text('method = "modelac"\n')
    assert not load_train_config(toml).prev_pose_bias
    toml.write_text('method = "modelac"\nprev_pose_bias = true\n')
    assert load_train_config(toml).prev_pose_bias
    toml.write_text('alpha = 0.004\n')
    assert load_train_config(toml).prev_pose_bias and not load_train_config(toml, method="modelac").prev_pose_bias


def test_a_population_runs_on_plain_states_at_the_defaults(tmp_path):
    """--policies 2 (modelac) leaves the bias off: the run trains on plain states."""
    result = run_modelac("lab", "train", "--method", "modelac", "--policies", "2", "--segment-steps", "20", "--steps", "60", "--out", tmp_path / "t")
    assert result.returncode == 0, result.stderr
    assert int(read_snapshot(tmp_path / "t" / "snapshot.h5").groups["representation"]["prev_pose"]) == 0
