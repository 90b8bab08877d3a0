"""Adj and likelihood-based splitting (core.refine) on synthetic data with known answers."""

import numpy as np
import pytest

from modelac_cli.core import Quantizer, TransitionModel
from modelac_cli.core.refine import (adjust_points, greedy_split, heldout_folds, heldout_log_likelihood,
                                     ml_log_likelihood, nearest_labels, partition_score, split_state, two_means)

# Four states in the plane.  State 0's cell holds two blobs at x = -1.5 and x = +1.5; state 3's
# cell also holds two blobs (a tempting spatial split that hides no behaviour).
POINTS = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
BLOBS = {"left": (-1.5, 0.0), "right": (1.5, 0.0), "one": (10.0, 0.0), "two": (0.0, 10.0),
         "far_a": (8.5, 10.0), "far_b": (11.5, 10.0)}
NOISE = 0.3


def synthetic(n_steps, rng, two_behaviours=True):
    """A trajectory (Z (N+1, 2), i_obs, i_next, action) with 2 actions.

    From the left blob, action 0 leads to state 1 and action 1 to state 2; from the right blob
    the reverse (with two_behaviours), or a fair coin between 1 and 2 from both blobs (without).
    From states 1, 2, 3 the next blob is drawn uniformly from left, right, far_a, far_b."""
    names = []
    where = "left"
    actions = rng.integers(0, 2, size=n_steps)
    for a in actions:
        names.append(where)
        if where in ("left", "right"):
            if two_behaviours:
                to_one = (a == 0) == (where == "left")
            else:
                to_one = rng.random() < 0.5
            where = "one" if to_one else "two"
        else:
            where = ("left", "right", "far_a", "far_b")[rng.integers(4)]
    names.append(where)
    centres = np.array([BLOBS[n] for n in names])
    Z = centres + NOISE * rng.standard_normal(centres.shape)
    idx = np.arange(n_steps)
    return Z, idx, idx + 1, actions


@pytest.mark.parametrize("score", ["heldout", "bic"])
def test_split_finds_the_region_that_hides_two_behaviours(score):
    Z, i_obs, i_next, action = synthetic(2000, np.random.default_rng(0))
    result = greedy_split(POINTS, Z, i_obs, i_next, action, 2, splits=1, score=score, min_visits=30,
                          rng=np.random.default_rng(1), restarts=3)
    assert len(result.rounds) == 2
    first = result.rounds[1]
    assert first["round"] == 1 and first["state"] == 0 and first["new_state"] == 4
    assert first["score_gain"] > 100.0  # about log 2 per transition from state 0's ~500
    assert first["n_states"] == 5 and min(first["visits"]) >= 30
    # the two blobs are now separate states, the other points did not move
    np.testing.assert_array_equal(result.points[1:4], POINTS[1:4])
    sides = sorted([result.points[0, 0], result.points[4, 0]])
    assert sides[0] == pytest.approx(-1.5, abs=0.1) and sides[1] == pytest.approx(1.5, abs=0.1)
    # the split state now predicts its next state: the held-out likelihood of next states in the
    # input partition went up
    assert first["heldout_fixed_next_per_transition"] > result.rounds[0]["heldout_fixed_next_per_transition"]
    # nothing else hides behaviour: with a margin of a few nats against chance, no further split
    strict = greedy_split(POINTS, Z, i_obs, i_next, action, 2, splits=3, score=score, min_visits=30,
                          rng=np.random.default_rng(1), restarts=3, min_gain=3.0)
    assert len(strict.rounds) == 2 and strict.rounds[1]["state"] == 0


@pytest.mark.parametrize("score", ["heldout", "bic"])
def test_no_split_where_one_behaviour_lives(score):
    for seed in range(3):
        Z, i_obs, i_next, action = synthetic(2000, np.random.default_rng(seed), two_behaviours=False)
        result = greedy_split(POINTS, Z, i_obs, i_next, action, 2, splits=3, score=score, min_visits=30,
                              rng=np.random.default_rng(seed), restarts=3)
        assert len(result.rounds) == 1, result.rounds
        np.testing.assert_array_equal(result.points, POINTS)
        # state 0 and state 3 can be cut cleanly in space, but the cut loses score
        labels = nearest_labels(POINTS, Z)
        for state in (0, 3):
            cand = split_state(POINTS, Z, labels, state, i_obs, i_next, action, 2, score=score,
                               folds=heldout_folds(len(i_obs)), min_visits=30)
            assert cand is not None and cand.gain < 0.0


def test_min_visits_blocks_small_sides():
    Z, i_obs, i_next, action = synthetic(2000, np.random.default_rng(0))
    result = greedy_split(POINTS, Z, i_obs, i_next, action, 2, splits=3, min_visits=10_000)
    assert len(result.rounds) == 1 and result.points.shape == POINTS.shape


def test_split_keeps_a_voronoi_partition_and_counts_match_a_fresh_count():
    Z, i_obs, i_next, action = synthetic(1500, np.random.default_rng(2))
    result = greedy_split(POINTS, Z, i_obs, i_next, action, 2, splits=2, rng=np.random.default_rng(0), restarts=2)
    fresh = Quantizer(result.points, 2.0).assign_many(Z, grow=False)
    np.testing.assert_array_equal(result.labels, fresh)
    S = result.points.shape[0]
    model = TransitionModel(S, 2)
    model.add_batch(result.labels[i_obs], action, result.labels[i_next], np.zeros(len(action)), np.ones(len(action)))
    counts = np.zeros((S, 2, S), dtype=np.int64)
    np.add.at(counts, (fresh[i_obs], action, fresh[i_next]), 1)
    np.testing.assert_array_equal(model.to_dense()[0], counts)
    # the record's likelihood is the model's own
    last = result.rounds[-1]
    assert last["log_likelihood_per_transition"] == pytest.approx(
        model.log_likelihood(fresh[i_obs], action, fresh[i_next]) / len(action), rel=1e-12)


def test_same_inputs_and_seed_give_the_same_splits():
    Z, i_obs, i_next, action = synthetic(1500, np.random.default_rng(3))
    runs = [greedy_split(POINTS, Z, i_obs, i_next, action, 2, splits=3, score="bic", rng=np.random.default_rng(7), restarts=4)
            for _ in range(2)]
    np.testing.assert_array_equal(runs[0].points, runs[1].points)
    np.testing.assert_array_equal(runs[0].labels, runs[1].labels)
    assert runs[0].rounds == runs[1].rounds


def test_adj_moves_hand_placed_points_to_the_centroids():
    rng = np.random.default_rng(0)
    a = np.array([1.0, 1.0]) + 0.1 * rng.standard_normal((50, 2))
    b = np.array([5.0, -2.0]) + 0.1 * rng.standard_normal((70, 2))
    Z = np.concatenate([a, b])[rng.permutation(120)]
    points = np.array([[0.0, 0.0], [6.0, -1.0], [20.0, 20.0]])  # the third one sees no data
    moved, shift = adjust_points(points, Z, rounds=5)
    np.testing.assert_allclose(moved[0], a.mean(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_allclose(moved[1], b.mean(axis=0), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(moved[2], points[2])
    assert shift[0] > 0 and shift[-1] == 0.0 and len(shift) == 2  # converged after one move
    assert adjust_points(points, Z, rounds=0)[0].tolist() == points.tolist()


def test_adj_re_quantises_every_round():
    # Lloyd by hand on a line: each round re-assigns every row to the moved points
    Z = np.array([[0.0], [1.0], [2.0], [3.0], [10.0]])
    points = np.array([[0.0], [2.9]])
    np.testing.assert_allclose(adjust_points(points, Z, rounds=1)[0], [[0.5], [5.0]])  # 0,1 | 2,3,10
    np.testing.assert_allclose(adjust_points(points, Z, rounds=2)[0], [[1.0], [6.5]])  # 0,1,2 | 3,10
    final, shift = adjust_points(points, Z, rounds=10)
    np.testing.assert_allclose(final, [[1.5], [10.0]])  # 0,1,2,3 | 10, then nothing moves
    assert len(shift) == 4 and shift[-1] == 0.0
    np.testing.assert_array_equal(nearest_labels(final, Z), [0, 0, 0, 0, 1])


def test_likelihood_scores_by_hand():
    src, a, out = np.zeros(4, int), np.zeros(4, int), np.array([0, 0, 1, 1])
    ll, k = ml_log_likelihood(src, a, out, 1, 2)
    assert ll == pytest.approx(4 * np.log(0.5)) and k == 1
    assert partition_score(src, a, out, 1, 2, score="bic") == pytest.approx(4 * np.log(0.5) - 0.5 * np.log(4))
    # two folds, one transition each: each is predicted from the other with alpha = 1
    h = heldout_log_likelihood([0, 0], [0, 0], [0, 1], [0, 1], 1, 2, smoothing=1.0)
    assert h == pytest.approx(2 * np.log(1 / 3))
    # a row never seen in training predicts uniformly
    h = heldout_log_likelihood([0, 1], [0, 0], [0, 1], [0, 1], 1, 3, smoothing=0.5)
    assert h == pytest.approx(2 * np.log(1 / 3))
    model = TransitionModel(2, 1)
    model.add_batch(src, a, out, np.zeros(4), np.ones(4))
    assert ll == pytest.approx(model.log_likelihood(src, a, out))


def test_folds_are_deterministic_and_follow_episodes():
    np.testing.assert_array_equal(heldout_folds(7, 3), [0, 1, 2, 0, 1, 2, 0])
    np.testing.assert_array_equal(heldout_folds(6, 2, episode=[4, 4, 9, 9, 12, 12]), [0, 0, 1, 1, 0, 0])
    np.testing.assert_array_equal(heldout_folds(4, 2, episode=[0, 0, 0, 0]), [0, 1, 0, 1])  # one episode


def test_two_means_farthest_start_is_deterministic():
    X = np.array([[0.0, 0.0], [0.2, 0.0], [5.0, 0.0], [5.2, 0.0]])
    (c, lab), = two_means(X)
    assert sorted(c[:, 0].tolist()) == pytest.approx([0.1, 5.1])
    assert lab[0] == lab[1] != lab[2] == lab[3]
    assert two_means(X[:1]) == []
    with pytest.raises(ValueError):
        two_means(X, restarts=2)  # restarts draw from an rng
