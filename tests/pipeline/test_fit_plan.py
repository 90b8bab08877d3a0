"""fit-model and plan on a real crawler log, against answers computed here with the core alone.

The log is the session's 2000-step random crawler log. Every number a snapshot holds is
recomputed independently: the states by assigning observations one at a time with a fresh
`Quantizer`, the counts with `np.add.at`, the values by value iteration on a model built from
those counts and by the Bellman optimality equation.
"""

import json

import numpy as np
import pytest

from modelac_cli.backends.spec import load_robot
from modelac_cli.core import Quantizer, TransitionModel, count_points, scale_observations, softmax_rows, value_iteration
from modelac_cli.pipeline.fit_model import FitConfig, fit_model, observation_sequence
from modelac_cli.pipeline.plan import PlanConfig, plan
from modelac_cli.pipeline.representation import pose_points
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import run_modelac
from tests.h5data import assert_same_datasets, datasets

SPEC = load_robot("crawler")
A = SPEC.poses.n_actions


@pytest.fixture(scope="module")
def log(random_log):
    return read_log(random_log)


@pytest.fixture(scope="module")
def model13(random_log, tmp_path_factory):
    out = tmp_path_factory.mktemp("fit") / "m13.h5"
    fit_model(FitConfig(logs=(str(random_log),), out=str(out), states=13))
    return out


def scaled(obs):
    center, scale = SPEC.obs_center_scale()
    return scale_observations(obs, center, scale)


def interleaved(log):
    """obs_0, next_obs_0, obs_1, next_obs_1, ... (scaled): the order a learner meets them."""
    obs, nxt = log.steps["obs"], log.steps["next_obs"]
    both = np.empty((2 * len(obs), obs.shape[1]))
    both[0::2], both[1::2] = obs, nxt
    return scaled(both)


def pose_init():
    """The action poses as scaled observations: the default initial points."""
    return scaled(pose_points(SPEC))


def count_by_hand(log, threshold):
    """States and dense model of the log, one assign() per observation, in recorded order."""
    q = Quantizer(pose_init(), threshold)
    Z = interleaved(log)
    idx = np.array([q.assign(z)[0] for z in Z])
    s, s2 = idx[0::2], idx[1::2]
    S = q.n_states
    counts = np.zeros((S, A, S), dtype=np.int64)
    rsum, dsum = np.zeros((S, A, S)), np.zeros((S, A, S))
    a = log.steps["action"]
    np.add.at(counts, (s, a, s2), 1)
    np.add.at(rsum, (s, a, s2), log.steps["reward"])
    np.add.at(dsum, (s, a, s2), log.steps["duration_s"])
    return q, s, s2, counts, rsum, dsum


def dense_model(snap):
    """(counts, reward_sum, duration_sum) (S, A, S) from a snapshot's COO model group."""
    m = snap.groups["model"]
    S = int(m["n_states"])
    counts = np.zeros((S, A, S), dtype=np.int64)
    rsum, dsum = np.zeros((S, A, S)), np.zeros((S, A, S))
    np.add.at(counts, (m["s"], m["a"], m["s2"]), m["n"])
    np.add.at(rsum, (m["s"], m["a"], m["s2"]), m["reward_sum"])
    np.add.at(dsum, (m["s"], m["a"], m["s2"]), m["duration_sum"])
    return counts, rsum, dsum


def test_states_13_gives_13_states_and_the_threshold_reproduces_them(model13, log):
    info = json.loads(run_modelac("inspect", model13, "--json").stdout)
    assert info["n_states"] == 13
    threshold = info["threshold"]
    assert threshold != 2.0  # it was searched, not the default
    assert count_points(interleaved(log), threshold, init_points=pose_init()) == 13


@pytest.mark.parametrize("threshold", [1.5, 2.0])
def test_threshold_gives_the_count_count_points_predicts(random_log, log, tmp_path, threshold):
    out = tmp_path / "m.h5"
    summary = fit_model(FitConfig(logs=(str(random_log),), out=str(out), threshold=threshold))
    expected = count_points(interleaved(log), threshold, init_points=pose_init())
    assert expected > A  # the data created states beyond the 8 poses: the count is informative
    assert summary["n_states"] == expected
    assert read_snapshot(out).n_states == expected


def test_counts_equal_a_count_of_the_log_quantised_by_hand(model13, log):
    snap = read_snapshot(model13)
    threshold = float(snap.groups["representation"]["threshold"])
    q, s, s2, counts, rsum, dsum = count_by_hand(log, threshold)
    np.testing.assert_array_equal(snap.groups["representation"]["points"], q.points)
    got_counts, got_r, got_d = dense_model(snap)
    np.testing.assert_array_equal(got_counts, counts)
    assert got_counts.sum() == log.n_steps
    np.testing.assert_allclose(got_r, rsum, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(got_d, dsum, rtol=1e-12, atol=1e-12)
    info = json.loads(run_modelac("inspect", model13, "--json").stdout)
    assert info["visits"] == np.bincount(s, minlength=q.n_states).tolist()


def test_observation_sequence_dedup_matches_quantising_every_observation(log):
    obs, nxt = log.steps["obs"], log.steps["next_obs"]
    Z, i_obs, i_next = observation_sequence(obs, nxt)
    np.testing.assert_array_equal(Z[i_obs], obs)
    np.testing.assert_array_equal(Z[i_next], nxt)
    assert len(Z) < 2 * len(obs)  # consecutive steps share a moment: something was deduplicated
    for threshold in (0.8, 2.0):
        q_dedup, q_all = Quantizer(pose_init(), threshold), Quantizer(pose_init(), threshold)
        idx = q_dedup.assign_many(scaled(Z))
        every = q_all.assign_many(interleaved(log))
        np.testing.assert_array_equal(idx[i_obs], every[0::2])
        np.testing.assert_array_equal(idx[i_next], every[1::2])
        np.testing.assert_array_equal(q_dedup.points, q_all.points)


def test_observation_sequence_keeps_a_jump_between_steps():
    """A reset between steps (obs_t != next_obs_t-1) keeps both observations, in order."""
    obs = np.array([[0.0], [1.0], [5.0], [6.0]])
    nxt = np.array([[1.0], [2.0], [6.0], [7.0]])  # obs_2 = 5 does not continue next_obs_1 = 2
    Z, i_obs, i_next = observation_sequence(obs, nxt)
    np.testing.assert_array_equal(Z[:, 0], [0, 1, 2, 5, 6, 7])
    np.testing.assert_array_equal(i_obs, [0, 1, 3, 4])
    np.testing.assert_array_equal(i_next, [1, 2, 4, 5])


def test_same_inputs_give_identical_snapshots(random_log, tmp_path):
    a, b = tmp_path / "a.h5", tmp_path / "b.h5"
    for out in (a, b):
        fit_model(FitConfig(logs=(str(random_log),), out=str(out), states=24))
    assert_same_datasets(a, b)
    c = tmp_path / "c.h5"
    fit_model(FitConfig(logs=(str(random_log),), out=str(c), states=13))
    assert datasets(c)["representation/points"].shape[0] == 13 != datasets(a)["representation/points"].shape[0]


def test_inspect_of_a_fit_model_snapshot(model13, log):
    result = run_modelac("inspect", model13, "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["kind"] == "snapshot" and info["stage"] == "fit-model"
    assert info["n_states"] == 13 and info["n_actions"] == A
    assert info["threshold"] == float(read_snapshot(model13).groups["representation"]["threshold"])
    assert len(info["visits"]) == 13 and sum(info["visits"]) == log.n_steps
    assert info["has_policy"] is False
    table = run_modelac("inspect", model13)
    assert table.returncode == 0 and "n_states" in table.stdout and "has_policy" in table.stdout


@pytest.fixture(scope="module")
def plan13(model13, tmp_path_factory):
    out = tmp_path_factory.mktemp("plan") / "plan.h5"
    summary = plan(PlanConfig(model=str(model13), out=str(out), gamma=0.9))
    return out, summary


def test_plan_values_equal_value_iteration_run_directly(plan13, model13, log):
    out, summary = plan13
    snap = read_snapshot(out)
    fitted = read_snapshot(model13)
    _, _, _, counts, rsum, dsum = count_by_hand(log, float(fitted.groups["representation"]["threshold"]))
    model = TransitionModel.from_dense(counts, rsum, dsum, untried=str(fitted.groups["model"]["untried"]))
    V, Q = value_iteration(model, 0.9, tol=1e-10)
    np.testing.assert_allclose(snap.groups["values"]["V"], V, atol=1e-6)
    np.testing.assert_allclose(snap.groups["values"]["Q"], Q, atol=1e-6)
    # and the Bellman optimality equation holds in the model, independently of value iteration
    Qs = snap.groups["values"]["Q"]
    residual = model.expected_reward() + 0.9 * model.P @ Qs.max(axis=1) - Qs
    assert np.abs(residual).max() < 1e-6
    assert np.abs(Qs).max() > 1.0  # not a trivial all-zero plan


def test_plan_greedy_actions_are_argmax_q(plan13):
    out, summary = plan13
    snap = read_snapshot(out)
    Q = snap.groups["values"]["Q"]
    greedy = np.argmax(Q, axis=1)
    np.testing.assert_array_equal(snap.groups["values"]["greedy"], greedy)
    assert summary["greedy_actions"] == greedy.tolist()
    assert len(set(greedy.tolist())) > 1
    pi = softmax_rows(snap.groups["policy"]["theta"], float(snap.groups["policy"]["temperature"]))
    np.testing.assert_allclose(pi[np.arange(len(greedy)), greedy], 0.7)  # --greedy-prob default
    info = json.loads(run_modelac("inspect", out, "--json").stdout)
    assert info["has_policy"] is True and info["greedy_actions"] == greedy.tolist()


def conservative_values_by_hand(counts, rsum, gamma, penalty, min_visits):
    """Conservative value iteration written out on dense arrays: supported pairs N >= min_visits,
    rewards rsum / N - penalty / sqrt(N), states with no supported pair of value 0."""
    N = counts.sum(axis=2)
    ok = N >= min_visits
    P = np.divide(counts, N[:, :, None], out=np.zeros(counts.shape), where=N[:, :, None] > 0)
    r = np.divide(rsum.sum(axis=2), N, out=np.zeros(N.shape), where=N > 0) - penalty / np.sqrt(np.maximum(N, 1))
    V = np.zeros(N.shape[0])
    for _ in range(2000):
        Q = np.where(ok, r + gamma * P @ V, -np.inf)
        V = np.where(ok.any(axis=1), Q.max(axis=1), 0.0)
    return V, np.where(ok.any(axis=1), Q.argmax(axis=1), -1), ok


@pytest.mark.parametrize("penalty, min_visits", [(0.0, 1), (3.0, 1), (2.0, 5)])
def test_conservative_plan_equals_a_hand_computation_on_the_counts_and_states_its_data(model13, tmp_path, penalty, min_visits):
    out = tmp_path / "cons.h5"
    result = run_modelac("plan", model13, "--conservative", "--penalty", str(penalty), "--min-visits", str(min_visits), "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    m = read_snapshot(model13).groups["model"]
    counts, rsum = np.zeros((13, A, 13)), np.zeros((13, A, 13))
    np.add.at(counts, (m["s"], m["a"], m["s2"]), m["n"])
    np.add.at(rsum, (m["s"], m["a"], m["s2"]), m["reward_sum"])
    V, greedy, ok = conservative_values_by_hand(counts, rsum, 0.9, penalty, min_visits)
    snap = read_snapshot(out)
    np.testing.assert_allclose(snap.groups["values"]["V"], V, atol=1e-6)
    np.testing.assert_array_equal(snap.groups["values"]["greedy"], greedy)
    np.testing.assert_array_equal(snap.groups["support"]["visits"], counts.sum(axis=2))
    np.testing.assert_array_equal(snap.groups["support"]["supported"].astype(bool), ok)
    assert snap.groups["policy"]["source"] == "plan-conservative"
    for row in summary["states"]:  # what each state stands on, as printed
        s = row["state"]
        assert row["visits"] == counts[s].sum()
        assert row["supported"] == np.flatnonzero(ok[s]).tolist()
        assert row["supported_visits"] == counts[s].sum(axis=1)[ok[s]].astype(int).tolist()
        assert row["action"] == (None if greedy[s] < 0 else greedy[s])
        if row["action"] is not None:
            assert row["penalty"] == pytest.approx(penalty / np.sqrt(counts[s, greedy[s]].sum()))
    assert summary["states_planned"] == int((greedy >= 0).sum())
    # the greedy evaluation follows the plan: theta's argmax is the planned action where one is
    theta = snap.groups["policy"]["theta"]
    planned = greedy >= 0
    np.testing.assert_array_equal(theta[planned].argmax(axis=1), greedy[planned])


def test_conservative_plan_prints_the_data_per_state(model13, tmp_path):
    result = run_modelac("plan", model13, "--conservative", "--min-visits", "40", "--out", tmp_path / "c.h5")
    assert result.returncode == 0, result.stderr
    assert "data per state" in result.stdout and "halt" in result.stdout and "states_planned" in result.stdout


def test_prev_pose_states_by_hand():
    from modelac_cli.pipeline.fit_model import prev_pose_states

    # two episodes: actions 3 5 2 | 1 4; A = 8, so P = 9 and "no pose yet" is 8
    x, x2 = prev_pose_states([0, 1, 2, 0, 1], [1, 2, 0, 1, 2], [3, 5, 2, 1, 4], [0, 0, 0, 1, 1], 8)
    assert x.tolist() == [0 * 9 + 8, 1 * 9 + 3, 2 * 9 + 5, 0 * 9 + 8, 1 * 9 + 1]
    assert x2.tolist() == [1 * 9 + 3, 2 * 9 + 5, 0 * 9 + 2, 1 * 9 + 1, 2 * 9 + 4]


def test_fit_model_prev_pose_counts_sum_over_the_previous_pose_to_the_plain_counts(random_log, model13, tmp_path):
    out = tmp_path / "m13p.h5"
    summary = fit_model(FitConfig(logs=(str(random_log),), out=str(out), states=13, prev_pose=True))
    assert summary["n_states"] == 13 * (A + 1) and summary["n_points"] == 13
    snap = read_snapshot(out)
    assert int(snap.groups["representation"]["prev_pose"]) == 1
    np.testing.assert_array_equal(snap.groups["representation"]["points"], read_snapshot(model13).groups["representation"]["points"])

    def dense(path, n):
        m = read_snapshot(path).groups["model"]
        c = np.zeros((n, A, n), dtype=np.int64)
        np.add.at(c, (m["s"], m["a"], m["s2"]), m["n"])
        return c

    plain, prev = dense(model13, 13), dense(out, 13 * (A + 1))
    np.testing.assert_array_equal(prev.reshape(13, A + 1, A, 13, A + 1).sum(axis=(1, 4)), plain)
    # a next state carries the action just taken as its previous pose
    s, a, s2 = np.nonzero(prev)
    assert np.all(s2 % (A + 1) == a)
