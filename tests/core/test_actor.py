import numpy as np
import pytest

from modelac_cli.core.actor import SoftmaxActor, softmax_rows, theta_from_q


def _log_pi(theta, tau, s, a):
    z = theta[s] / tau
    return z[a] - np.log(np.exp(z - z.max()).sum()) - z.max()


@pytest.mark.parametrize("tau", [1.0, 0.7, 3.0])
def test_eligibility_matches_finite_differences(tau):
    rng = np.random.default_rng(0)
    theta = rng.normal(size=(4, 5))
    actor = SoftmaxActor(4, 5, tau=tau, theta=theta)
    s, a, h = 2, 3, 1e-6
    fd = np.zeros((4, 5))
    for i in range(4):
        for j in range(5):
            tp, tm = theta.copy(), theta.copy()
            tp[i, j] += h
            tm[i, j] -= h
            fd[i, j] = (_log_pi(tp, tau, s, a) - _log_pi(tm, tau, s, a)) / (2 * h)
    np.testing.assert_allclose(actor.grad_log_pi(s, a), fd[s], atol=1e-8)
    assert np.abs(np.delete(fd, s, axis=0)).max() < 1e-8  # other rows: zero


def test_probs_and_sampling():
    theta = np.array([[0.0, np.log(3.0)]])
    actor = SoftmaxActor(1, 2, theta=theta)
    np.testing.assert_allclose(actor.probs(0), [0.25, 0.75])
    draws = [actor.sample(0, np.random.default_rng(7)) for _ in range(3)]
    assert len(set(draws)) == 1  # same generator state, same draw
    rng = np.random.default_rng(1)
    freq = np.mean([actor.sample(0, rng) for _ in range(4000)])
    assert abs(freq - 0.75) < 0.03


def test_trace_update_by_hand():
    actor = SoftmaxActor(3, 2)
    actor.accumulate(1, 0)  # pi uniform: grad row 1 = [0.5, -0.5]
    np.testing.assert_allclose(actor.trace[1], [0.5, -0.5])
    rows = actor.step(delta=2.0, alpha=0.1)
    assert rows.tolist() == [1]
    np.testing.assert_allclose(actor.theta[1], [0.1, -0.1])
    np.testing.assert_allclose(actor.pi[1], softmax_rows(np.array([[0.1, -0.1]]), 1.0)[0])
    np.testing.assert_array_equal(actor.pi[0], [0.5, 0.5])
    actor.decay(0.9)
    np.testing.assert_allclose(actor.trace[1], [0.45, -0.45])


def test_trace_pruning_drops_old_rows():
    actor = SoftmaxActor(2, 2)
    actor.accumulate(0, 1)
    steps = 0
    while actor.active[0]:
        actor.decay(0.9, prune=1e-12)
        steps += 1
    assert steps == int(np.ceil(np.log(1e-12 / 0.5) / np.log(0.9)))
    assert not actor.trace.any()


def test_grow_keeps_parameters():
    actor = SoftmaxActor(2, 3, theta=[[1.0, 0.0, 0.0], [0.0, 2.0, 0.0]])
    actor.accumulate(1, 2)
    pi = actor.policy()
    actor.grow(4)
    np.testing.assert_array_equal(actor.policy()[:2], pi)
    np.testing.assert_allclose(actor.policy()[2:], 1 / 3)
    assert actor.theta.shape == (4, 3) and actor.active.tolist() == [False, True, False, False]


def test_theta_from_q():
    Q = np.array([[1.0, 3.0, 2.0], [5.0, 5.0, 5.0]])
    theta = theta_from_q(Q, tau=0.5, mode="bonus", greedy_prob=0.8)
    pi = softmax_rows(theta, 0.5)
    np.testing.assert_allclose(pi[0], [0.1, 0.8, 0.1])
    np.testing.assert_allclose(pi[1], 1 / 3)  # nothing known: uniform
    pi_b = softmax_rows(theta_from_q(Q, tau=0.5, mode="boltzmann"), 0.5)
    np.testing.assert_allclose(pi_b, softmax_rows(Q / 0.5, 1.0))
    with pytest.raises(ValueError):
        theta_from_q(Q, 1.0, greedy_prob=1.0)
