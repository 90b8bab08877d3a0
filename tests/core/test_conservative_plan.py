"""Conservative value iteration (core/conservative) on toy models whose answers are worked out by hand.

The trap world: state 0 has a safe action 0, tried 4 times, that stays in 0 and pays 2 per step,
and a tempting action 1, tried once, that paid 10 and led to state 1, of which nothing is known.
Plain value iteration under the optimistic untried rule believes state 1 pays the best reward
seen (10) forever and goes there; conservative planning treats state 1 as a halt (value 0) and
stays on the safe loop.
"""

import numpy as np
import pytest

from modelac_cli.core import TransitionModel, greedy_policy, value_iteration
from modelac_cli.core.conservative import conservative_theta, conservative_value_iteration, last_visits, support_mask
from modelac_cli.core.actor import softmax_rows

GAMMA = 0.9


def trap_world(untried="optimistic"):
    counts = np.zeros((2, 2, 2), dtype=np.int64)
    rsum = np.zeros((2, 2, 2))
    dsum = np.zeros((2, 2, 2))
    counts[0, 0, 0], rsum[0, 0, 0], dsum[0, 0, 0] = 4, 8.0, 4.0  # safe: 2 per step
    counts[0, 1, 1], rsum[0, 1, 1], dsum[0, 1, 1] = 1, 10.0, 1.0  # tried once: 10, then the unknown state 1
    return TransitionModel.from_dense(counts, rsum, dsum, untried=untried)


def test_plain_value_iteration_takes_the_unsupported_trap():
    V, Q = value_iteration(trap_world(), GAMMA)
    # state 1: both actions untried, optimistic self-loops paying the best mean reward, 10: V = 10 / 0.1
    assert V[1] == pytest.approx(100.0)
    assert Q[0, 1] == pytest.approx(10 + GAMMA * 100)  # 100
    assert Q[0, 0] == pytest.approx(2 + GAMMA * 100)  # 92: even the safe action counts on the trap
    assert greedy_policy(Q)[0] == 1


def test_conservative_plan_without_penalty_halts_at_the_unknown_state_and_stays_safe():
    plan = conservative_value_iteration(trap_world(), GAMMA)
    assert plan.supported.tolist() == [[True, True], [False, False]]
    assert plan.V[1] == 0.0  # a halt
    assert plan.Q[0, 0] == pytest.approx(2 / (1 - GAMMA), abs=1e-6)  # 20
    assert plan.Q[0, 1] == pytest.approx(10.0, abs=1e-6)  # 10 + 0.9 * 0
    assert plan.greedy.tolist() == [0, -1]
    assert plan.V[0] == pytest.approx(20.0, abs=1e-6)


def test_penalty_is_k_over_root_visits():
    plan = conservative_value_iteration(trap_world(), GAMMA, penalty=1.0)
    assert plan.penalty_applied[0].tolist() == pytest.approx([0.5, 1.0])  # 1/sqrt(4), 1/sqrt(1)
    assert plan.Q[0, 0] == pytest.approx((2 - 0.5) / (1 - GAMMA), abs=1e-6)  # 15
    assert plan.Q[0, 1] == pytest.approx(10 - 1.0, abs=1e-6)  # 9
    assert plan.greedy[0] == 0


def test_a_large_enough_penalty_makes_the_data_poor_action_lose_even_against_a_short_horizon():
    """gamma 0: Q = r~ only. Safe 2 - K/2 against trap 10 - K: the trap wins below K = 16 and
    loses above."""
    below = conservative_value_iteration(trap_world(), 0.0, penalty=15.0)
    above = conservative_value_iteration(trap_world(), 0.0, penalty=17.0)
    assert below.Q[0].tolist() == pytest.approx([2 - 7.5, 10 - 15.0])
    assert below.greedy[0] == 1
    assert above.Q[0].tolist() == pytest.approx([2 - 8.5, 10 - 17.0])
    assert above.greedy[0] == 0


def test_support_constraint_by_visits_and_by_behaviour_share():
    visits = np.array([[4, 1, 0], [0, 0, 0], [3, 3, 6]])
    assert support_mask(visits, min_visits=2).tolist() == [[True, False, False], [False, False, False], [True, True, True]]
    # behaviour shares: state 0: 0.8, 0.2, 0; state 2: 0.25, 0.25, 0.5
    assert support_mask(visits, min_share=0.3).tolist() == [[True, False, False], [False, False, False], [False, False, True]]
    plan = conservative_value_iteration(trap_world(), GAMMA, min_visits=2)
    assert plan.supported[0].tolist() == [True, False]
    assert plan.greedy[0] == 0 and plan.Q[0, 1] < plan.Q[0, 0]  # the unsupported pair holds a value below every supported one


def test_values_solve_the_bellman_equation_of_the_supported_chain():
    """A 3-state ring 0 -> 1 -> 2 -> 0 under action 0 (rewards 1, 2, 3, each pair seen twice) and a
    branch: from 1, action 1 seen twice, once to 2 and once to 0, reward 0 each. Penalty K = 2:
    each supported pair loses 2 / sqrt(2). The best policy follows the ring; its values solve
    (I - gamma P) V = r~ for the ring."""
    counts = np.zeros((3, 2, 3), dtype=np.int64)
    rsum = np.zeros((3, 2, 3))
    for s, r in zip(range(3), (1.0, 2.0, 3.0)):
        counts[s, 0, (s + 1) % 3], rsum[s, 0, (s + 1) % 3] = 2, 2 * r
    counts[1, 1, 2] = counts[1, 1, 0] = 1
    model = TransitionModel.from_dense(counts, rsum, np.ones((3, 2, 3)) * counts)
    plan = conservative_value_iteration(model, GAMMA, penalty=2.0, tol=1e-12)
    pen = 2.0 / np.sqrt(2.0)
    P = np.roll(np.eye(3), 1, axis=1)
    V = np.linalg.solve(np.eye(3) - GAMMA * P, np.array([1.0, 2.0, 3.0]) - pen)
    assert plan.V == pytest.approx(V, abs=1e-9)
    assert plan.greedy.tolist() == [0, 0, 0]
    assert plan.Q[1, 1] == pytest.approx(0 - pen + GAMMA * 0.5 * (V[2] + V[0]), abs=1e-9)


def test_theta_follows_the_plan_among_supported_actions_and_never_the_unsupported():
    counts = np.zeros((2, 4, 2), dtype=np.int64)
    rsum = np.zeros((2, 4, 2))
    counts[0, 0, 0], rsum[0, 0, 0] = 3, 3.0
    counts[0, 1, 0], rsum[0, 1, 0] = 3, 6.0
    counts[0, 2, 0], rsum[0, 2, 0] = 3, 0.0
    model = TransitionModel.from_dense(counts, rsum, counts.astype(float))
    plan = conservative_value_iteration(model, GAMMA)
    assert plan.greedy.tolist() == [1, -1]
    theta = conservative_theta(plan, tau=1.0, greedy_prob=0.7)
    pi = softmax_rows(theta, 1.0)
    assert pi[0, 1] == pytest.approx(0.7, abs=1e-5)  # the planned action
    assert pi[0, 0] == pytest.approx(0.15, abs=1e-5) and pi[0, 2] == pytest.approx(0.15, abs=1e-5)  # the other supported ones share the rest
    assert pi[0, 3] < 1e-8  # never tried
    assert pi[1].tolist() == pytest.approx([0.25] * 4)  # a halt never visited: no opinion
    # without the planned action (the pose held), greedy takes the next best by Q: action 0 (Q 10) before 2 (Q 9 - ...)
    assert np.where([True, False, True, True], theta[0], -np.inf).argmax() == 0


def test_no_support_anywhere_gives_only_halts():
    model = TransitionModel(3, 2)
    plan = conservative_value_iteration(model, GAMMA)
    assert not plan.supported.any() and plan.greedy.tolist() == [-1, -1, -1] and plan.V.tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize("kwargs", [{"penalty": -1.0}, {"min_visits": 0}, {"min_share": 1.5}])
def test_bad_settings_are_refused(kwargs):
    with pytest.raises(ValueError):
        conservative_value_iteration(trap_world(), GAMMA, **kwargs)


def test_at_a_halt_the_actor_follows_the_logged_behaviour_laplace_smoothed():
    """min_visits 5: state 0's pairs (4 and 1 visits) are all unsupported, a halt; its actor is the
    behaviour (N + 1) / (N(s) + A) = (5, 2) / 7; state 1 (never visited) stays uniform."""
    plan = conservative_value_iteration(trap_world(), GAMMA, min_visits=5)
    assert plan.greedy.tolist() == [-1, -1]
    pi = softmax_rows(conservative_theta(plan, tau=0.5), 0.5)
    assert pi[0].tolist() == pytest.approx([5 / 7, 2 / 7])
    assert pi[1].tolist() == pytest.approx([0.5, 0.5])


def test_following_a_log_keeps_its_most_taken_action_where_it_went_and_the_plan_elsewhere():
    """Trap world, plan [0, halt]. A followed log that took action 1 in state 0 three times and
    action 0 once, and action 0 twice in the unknown state 1: state 0 follows it to 1 (now a
    supported pair though the plan's values stay), state 1 follows it to 0 (no longer a halt).
    Counts that never visit a state leave the plan's action there; a tie takes the lower action."""
    from modelac_cli.core.conservative import follow_behaviour

    plan = conservative_value_iteration(trap_world(), GAMMA)
    followed = follow_behaviour(plan, np.array([[1, 3], [2, 0]]))
    assert followed.greedy.tolist() == [1, 0]
    assert followed.supported.tolist() == [[True, True], [True, False]]
    assert np.array_equal(followed.Q, plan.Q) and np.array_equal(followed.V, plan.V)
    only_one = follow_behaviour(plan, np.array([[0, 0], [0, 5]]))
    assert only_one.greedy.tolist() == [0, 1]  # state 0 unvisited: the plan's safe action
    assert follow_behaviour(plan, np.array([[2, 2], [0, 0]])).greedy.tolist() == [0, -1]  # a tie: the lower; state 1 stays a halt
    theta = conservative_theta(followed, 1.0, greedy_prob=0.7)
    assert softmax_rows(theta, 1.0)[1, 0] > 0.99  # the followed action where the plan had halted: the only supported one
    with pytest.raises(ValueError):
        follow_behaviour(plan, np.zeros((3, 2)))


def test_each_state_keeps_its_own_last_share_of_visits():
    """State 0 is visited at steps 0, 2, 3, 5 (actions 1, 2, 2, 3) and state 1 at steps 1, 4
    (actions 0, 1). Half of each state's visits: state 0 its last two (2 and 3), state 1 its last
    one (1). A quarter: state 0 its last (3); state 1 still one (at least one visit is kept).
    The log's global last half (steps 3-5) would have kept state 0's actions 2 and 3 and state 1's 1.
    State 2 is never visited: no counts."""
    states, actions = [0, 1, 0, 0, 1, 0], [1, 0, 2, 2, 1, 3]
    assert last_visits(states, actions, 3, 4, 0.5).tolist() == [[0, 0, 1, 1], [0, 1, 0, 0], [0, 0, 0, 0]]
    assert last_visits(states, actions, 3, 4, 0.25).tolist() == [[0, 0, 0, 1], [0, 1, 0, 0], [0, 0, 0, 0]]
    assert last_visits(states, actions, 3, 4, 1.0).tolist() == [[0, 1, 2, 1], [1, 1, 0, 0], [0, 0, 0, 0]]
