"""bench/offline_follow.py's two variants of plan --follow, on hand-made steps and counts."""

import numpy as np

from tests.conftest import load_bench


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
