"""bench/offline_follow.py's two variants of plan --follow, on hand-made steps and counts."""

import numpy as np

from tests.conftest import load_bench


def test_each_state_keeps_its_own_last_share_of_visits():
    """State 0 is visited at steps 0, 2, 3, 5 (actions 1, 2, 2, 3) and state 1 at steps 1, 4
    (actions 0, 1). Half of each state's visits: state 0 its last two (2 and 3), state 1 its last
    one (1). A quarter: state 0 its last (3); state 1 still one (at least one visit is kept).
    The log's global last half (steps 3-5) would have kept state 0's actions 2 and 3 and state 1's 1."""
    window = load_bench("offline_follow").per_state_window
    states, actions = [0, 1, 0, 0, 1, 0], [1, 0, 2, 2, 1, 3]
    assert window(states, actions, 3, 4, 0.5).tolist() == [[0, 0, 1, 1], [0, 1, 0, 0], [0, 0, 0, 0]]
    assert window(states, actions, 3, 4, 0.25).tolist() == [[0, 0, 0, 1], [0, 1, 0, 0], [0, 0, 0, 0]]
    assert window(states, actions, 3, 4, 1.0).tolist() == [[0, 1, 2, 1], [1, 1, 0, 0], [0, 0, 0, 0]]


def test_the_clone_samples_the_window_frequencies_and_never_an_action_it_did_not_take():
    """Counts [3, 1, 0] in state 0: softmax(theta / tau) = [0.75, 0.25, ~e^-20]; state 1 was not
    visited and keeps the plan's row."""
    clone = load_bench("offline_follow").clone_theta
    plan_theta = np.array([[0.0, 5.0, 0.0], [1.0, 2.0, 3.0]])
    tau = 0.5
    theta = clone(plan_theta, np.array([[3, 1, 0], [0, 0, 0]]), tau)
    z = theta[0] / tau
    p = np.exp(z - z.max())
    p /= p.sum()
    np.testing.assert_allclose(p[:2], [0.75, 0.25], rtol=1e-6)
    assert p[2] < 1e-8
    np.testing.assert_array_equal(theta[1], plan_theta[1])
