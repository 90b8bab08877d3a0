import itertools

import numpy as np
import pytest

from modelac_cli.core import critic
from modelac_cli.core.critic import (evaluate_policy, greedy_policy, iterate_policy, q_values, solve_policy,
                                     value_iteration)
from modelac_cli.core.model import TransitionModel
from modelac_cli.core.toyworlds import ChainWorld, random_sparse_model

GAMMA = 0.9


def _random_model(S, A, seed, **rule):
    rng = np.random.default_rng(seed)
    m = TransitionModel.from_coo(S, A, *random_sparse_model(S, A, rng, max_next=3), **rule)
    pi = rng.dirichlet(np.ones(A), size=S)
    return m, pi


def _direct(m, pi, gamma):
    """V_pi from the dense effective P, R by a plain linear solve."""
    P, R = m.P, m.R
    P_pi = np.einsum("sa,sat->st", pi, P)
    r_pi = np.einsum("sa,sat,sat->s", pi, P, R)
    return np.linalg.solve(np.eye(m.n_states) - gamma * P_pi, r_pi)


@pytest.mark.parametrize("rule", ["optimistic", "self-loop", "prior"])
def test_policy_evaluation_matches_a_direct_linear_solve(rule):
    m, pi = _random_model(12, 4, 0, untried=rule)
    m.grow(14)  # two states with only untried pairs
    pi = np.vstack([pi, np.full((2, 4), 0.25)])
    V = _direct(m, pi, GAMMA)
    np.testing.assert_allclose(solve_policy(m, pi, GAMMA), V, atol=1e-10)
    Vi, sweeps = iterate_policy(m, pi, GAMMA, tol=1e-9)
    assert np.abs(Vi - V).max() <= 1e-9 and sweeps > 1
    np.testing.assert_allclose(evaluate_policy(m, pi, GAMMA, method="iterate", tol=1e-9), V, atol=1e-9)
    # Bellman equation V(s) = sum_a pi sum_s' P [R + gamma V]
    np.testing.assert_allclose(V, np.einsum("sa,sat,sat->s", pi, m.P, m.R + GAMMA * V[None, None, :]), atol=1e-9)


def test_warm_start_from_the_answer_stops_at_once():
    m, pi = _random_model(20, 3, 1)
    V = solve_policy(m, pi, GAMMA)
    Vw, sweeps = iterate_policy(m, pi, GAMMA, V0=V, tol=1e-8)
    assert sweeps == 1 and np.abs(Vw - V).max() <= 1e-8


def test_sparse_paths_agree_with_dense(monkeypatch):
    m, pi = _random_model(200, 8, 2)  # above DENSE_MAX_STATES: sparse backup
    assert m.n_states > critic.DENSE_MAX_STATES
    V_dense_lapack = solve_policy(m, pi, GAMMA)
    monkeypatch.setattr(critic, "DENSE_SOLVE_MAX", 10)
    V_splu = solve_policy(m, pi, GAMMA)
    np.testing.assert_allclose(V_splu, V_dense_lapack, atol=1e-9)
    Vi = evaluate_policy(m, pi, GAMMA, tol=1e-9)  # auto -> iterate at this size
    assert np.abs(Vi - V_splu).max() <= 1e-9
    monkeypatch.setattr(critic, "DENSE_MAX_STATES", 1000)
    np.testing.assert_allclose(evaluate_policy(m, pi, GAMMA), V_splu, atol=1e-9)


def test_value_iteration_matches_enumeration_of_deterministic_policies():
    m, _ = _random_model(4, 3, 3)
    S, A = 4, 3
    best = np.full(S, -np.inf)
    for actions in itertools.product(range(A), repeat=S):
        pi = np.zeros((S, A))
        pi[np.arange(S), actions] = 1.0
        best = np.maximum(best, _direct(m, pi, GAMMA))
    V, Q = value_iteration(m, GAMMA, tol=1e-11)
    np.testing.assert_allclose(V, best, atol=1e-9)
    np.testing.assert_allclose(Q, q_values(m, V, GAMMA), atol=1e-9)
    pi = np.zeros((S, A))
    pi[np.arange(S), greedy_policy(Q)] = 1.0
    np.testing.assert_allclose(_direct(m, pi, GAMMA), best, atol=1e-9)


def test_value_iteration_on_the_chain_has_the_closed_form():
    w = ChainWorld(6)
    P, R = w.true_model()
    counts = np.round(P * 10).astype(np.int64)
    m = TransitionModel.from_dense(counts, counts * R, counts * 0.1)
    V, Q = value_iteration(m, GAMMA, tol=1e-12)
    s = np.arange(6)
    np.testing.assert_allclose(V, GAMMA ** (5 - s) / (1 - GAMMA), atol=1e-10)
    np.testing.assert_array_equal(greedy_policy(Q), w.best_actions())


def test_bad_arguments():
    m, pi = _random_model(5, 2, 4)
    with pytest.raises(ValueError):
        solve_policy(m, pi, 1.0)
    with pytest.raises(ValueError):
        evaluate_policy(m, pi[:3], GAMMA)
    with pytest.raises(ValueError):
        evaluate_policy(m, pi, GAMMA, method="magic")
