import numpy as np
import pytest

from modelac_cli.core.quantizer import Quantizer, count_points, find_threshold, scale_observations


def test_nearest_and_growth_on_hand_placed_points():
    q = Quantizer([[0.0, 0.0], [2.0, 0.0]], threshold=1.0)
    assert q.nearest([0.4, 0.0]) == (0, pytest.approx(0.4))
    assert q.assign([2.9, 0.0]) == (1, False)  # 0.9 <= 1: joins point 1
    assert q.assign([3.0, 0.0]) == (1, False)  # exactly at the threshold: no new point
    assert q.assign([5.0, 0.0]) == (2, True)  # 3 > 1: new point at the observation
    np.testing.assert_array_equal(q.points, [[0, 0], [2, 0], [5, 0]])
    assert q.assign([5.5, 0.0]) == (2, False)
    assert q.n_states == 3


def test_ties_go_to_the_lowest_index():
    q = Quantizer([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]], threshold=5.0)
    assert q.nearest([0.0, 0.0])[0] == 0
    assert q.assign_many(np.zeros((3, 2))).tolist() == [0, 0, 0]


def test_first_observation_creates_point_zero_and_grow_false_never_creates():
    q = Quantizer(np.zeros((0, 3)), threshold=0.5)
    assert q.nearest([1.0, 2.0, 3.0]) == (-1, np.inf)
    assert q.assign([1.0, 2.0, 3.0], grow=False) == (-1, False)
    assert q.n_states == 0
    assert q.assign([1.0, 2.0, 3.0]) == (0, True)
    idx = q.assign_many(np.array([[9.0, 9.0, 9.0], [1.1, 2.0, 3.0]]), grow=False)
    assert idx.tolist() == [0, 0] and q.n_states == 1


def test_points_are_append_only():
    rng = np.random.default_rng(3)
    q = Quantizer(rng.normal(size=(4, 5)), threshold=1.0)
    before = q.points
    q.assign_many(rng.normal(scale=3.0, size=(500, 5)))
    assert q.n_states > 4
    np.testing.assert_array_equal(q.points[:4], before)


def _crawler_like(rng, n):
    """Joints in [-1, 1] (coarsely gridded, so exact ties happen) and 0/1 touch bits."""
    joints = np.round(rng.uniform(-1, 1, size=(n, 8)) * 4) / 4
    touch = rng.integers(0, 2, size=(n, 4)).astype(float)
    return np.concatenate([joints, touch], axis=1)


@pytest.mark.parametrize("threshold", [0.0, 0.75, 1.5, 2.0, 3.0])
def test_assign_many_equals_sequential_assign(threshold):
    rng = np.random.default_rng(int(threshold * 10))
    Z = _crawler_like(rng, 1500)
    Z[700:720] = Z[100]  # exact repeats
    init = Z[:3] + 0.1
    bulk = Quantizer(init, threshold)
    idx = bulk.assign_many(Z)
    seq = Quantizer(init, threshold)
    expected = [seq.assign(z)[0] for z in Z]
    assert idx.tolist() == expected
    np.testing.assert_array_equal(bulk.points, seq.points)
    assert count_points(Z, threshold, init) == bulk.n_states


def test_find_threshold_on_hand_made_gaps():
    # values 0, 1, 3, 6, 10 in order; for 3 <= t < 4: 0 is a point, 1 and 3 are within t of it,
    # 6 is not (new point), 10 is 4 from 6 (new point) -> 3 points; t < 3 gives 4, t >= 4 gives 2
    Z = np.array([[0.0], [1.0], [3.0], [6.0], [10.0]])
    assert [count_points(Z, t) for t in (2.9, 3.0, 3.9, 4.0)] == [4, 3, 3, 2]
    t = find_threshold(Z, 3)
    assert 3.0 <= t < 4.0
    assert count_points(Z, t) == 3
    q = Quantizer(np.zeros((0, 1)), t)
    q.assign_many(Z)
    assert q.n_states == 3


@pytest.mark.parametrize("n_states", [13, 24, 46])
def test_find_threshold_hits_the_exact_count(n_states):
    rng = np.random.default_rng(n_states)
    Z = _crawler_like(rng, 4000) + rng.normal(scale=0.05, size=(4000, 12))
    init = np.concatenate([rng.integers(0, 2, (8, 8)) * 2.0 - 1.0, np.ones((8, 4))], axis=1)
    t = find_threshold(Z, n_states, init)
    q = Quantizer(init, t)
    q.assign_many(Z)
    assert q.n_states == n_states


def test_find_threshold_unreachable_count_returns_closest():
    Z = np.random.default_rng(0).normal(size=(50, 2))
    init = np.zeros((5, 2)) + np.arange(5)[:, None]
    t = find_threshold(Z, 2, init)  # fewer than the 5 initial points: impossible
    assert count_points(Z, t, init) == 5


def test_scale_observations():
    obs = np.array([[0.0, 1.0], [2.0, 3.0]])
    out = scale_observations(obs, center=[1.0, 0.0], scale=[2.0, 0.5])
    np.testing.assert_array_equal(out, [[-2.0, 0.5], [2.0, 1.5]])


def test_shape_errors():
    q = Quantizer(np.zeros((1, 3)), 1.0)
    with pytest.raises(ValueError):
        q.assign_many(np.zeros((4, 2)))
    with pytest.raises(ValueError):
        Quantizer(np.zeros((1, 3)), -1.0)
