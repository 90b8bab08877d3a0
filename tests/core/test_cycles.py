"""core/cycles.py: pair statistics and cycle rates against hand computations; the cycle's actor table."""

from __future__ import annotations

import numpy as np
import pytest

from modelac_cli.core.bias_tables import split_tables
from modelac_cli.core.cycles import add, cycle_theta, pair_stats, ranked_cycles
from modelac_cli.pipeline.robot_check.gait_search import cycles


def test_pair_sums_count_steps_after_a_pose_within_an_episode():
    """Steps 1..N-1 of each episode under (action before, action); the first step of an episode has no pair."""
    actions = [0, 1, 0, 1, 2, 2, 0]
    rewards = [9.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    durations = [9.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    episodes = [0, 0, 0, 0, 0, 1, 1]  # the step of index 5 starts episode 1: (2, 2) is not a pair
    s = pair_stats(actions, rewards, durations, episodes, 3)
    assert s.count.tolist() == [[0, 2, 0], [1, 0, 1], [1, 0, 0]]
    assert s.reward[0, 1] == pytest.approx(1.0 + 3.0) and s.reward[1, 0] == 2.0 and s.reward[1, 2] == 4.0 and s.reward[2, 0] == 6.0
    assert s.duration[0, 1] == pytest.approx(0.4) and s.duration[2, 0] == pytest.approx(0.6)
    both = add(s, s)
    assert both.count[0, 1] == 4 and both.reward[0, 1] == pytest.approx(8.0)


def test_a_cycle_rate_is_its_pairs_mean_reward_over_their_mean_duration():
    """Pairs: 0->1 three times (rewards 4, 6, 5; 0.1 s each), 1->0 twice (2, 2; 0.3 s), 1->2 and
    2->0 once (1, 0.5 s). cycle:0,1 = (5 + 2) / (0.1 + 0.3) = 17.5 per s; cycle:0,1,2 =
    (5 + 1 + 1) / (0.1 + 0.5 + 0.5) = 6.36 per s."""
    actions = [0, 1, 0, 1, 0, 1, 2, 0]
    rewards = [0, 4, 2, 6, 2, 5, 1, 1]
    durations = [0, 0.1, 0.3, 0.1, 0.3, 0.1, 0.5, 0.5]
    s = pair_stats(actions, rewards, durations, [0] * 8, 3)
    ranked = ranked_cycles(s, cycles(3, 3), min_count=1)
    rates = {c: r for r, c, _ in ranked}
    assert rates[(0, 1)] == pytest.approx((5 + 2) / (0.1 + 0.3))
    assert rates[(0, 1, 2)] == pytest.approx((5 + 1 + 1) / (0.1 + 0.5 + 0.5))
    assert ranked[0][1] == (0, 1) and ranked[0][2] == 2  # 1->0 seen twice, 0->1 three times
    assert (0, 2) not in rates and (0, 2, 1) not in rates  # 0->2 never seen
    # a pair seen fewer than min_count times rules its cycles out
    assert [c for _, c, _ in ranked_cycles(s, cycles(3, 3), min_count=2)] == [(0, 1)]


def test_the_cycle_table_follows_the_cycle_with_the_asked_probability():
    A, points, g = 5, 3, 0.7
    theta = cycle_theta(points, A, (3, 1, 4), 1.0, g)
    assert theta.shape == (points * (A + 1), A)
    pi = np.exp(theta) / np.exp(theta).sum(axis=1, keepdims=True)
    for s in range(points):
        for p in range(A + 1):
            want = {3: 1, 1: 4, 4: 3}.get(p, 3)  # after a pose off the cycle, and at an episode's start (p = A): its first pose
            row = pi[s * (A + 1) + p]
            assert row[want] == pytest.approx(g) and np.allclose(np.delete(row, want), (1 - g) / (A - 1))
    # it depends on the pose before alone: the bias actor's split holds it exactly, every point's row the same
    point, prev = split_tables(theta, A + 1)
    assert np.allclose(point, point[0]) and np.allclose(point[:, None, :] + prev[None], theta.reshape(points, A + 1, A))
    with pytest.raises(ValueError):
        cycle_theta(points, A, (0, 1), 1.0, 1.0)
