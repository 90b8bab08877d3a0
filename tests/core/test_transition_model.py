import numpy as np
import pytest

from modelac_cli.core.critic import value_iteration
from modelac_cli.core.model import TransitionModel
from modelac_cli.core.toyworlds import random_sparse_model

# a hand-made trajectory over 3 states, 2 actions: (s, a, s2, reward mm, duration s)
TRAJ = [
    (0, 1, 1, 5.0, 0.2),
    (1, 1, 2, 3.0, 0.3),
    (2, 0, 0, -1.0, 0.1),
    (0, 1, 1, 7.0, 0.4),
    (1, 1, 1, 0.0, 0.05),
    (1, 1, 2, 1.0, 0.25),
]


def _model(**rule):
    m = TransitionModel(3, 2, **rule)
    for s, a, s2, r, d in TRAJ:
        m.update(s, a, s2, r, d)
    return m


def test_counts_against_a_hand_made_trajectory():
    counts, rsum, dsum = _model().to_dense()
    assert counts.sum() == 6
    assert counts[0, 1, 1] == 2 and counts[1, 1, 2] == 2 and counts[1, 1, 1] == 1 and counts[2, 0, 0] == 1
    assert rsum[0, 1, 1] == 12.0 and rsum[1, 1, 2] == 4.0 and rsum[2, 0, 0] == -1.0
    assert dsum[0, 1, 1] == pytest.approx(0.6) and dsum[1, 1, 2] == pytest.approx(0.55)
    m = _model(untried="self-loop")
    np.testing.assert_array_equal(m.visits(), [[0, 2], [0, 3], [1, 0]])
    P = m.P
    assert P[1, 1, 2] == pytest.approx(2 / 3) and P[1, 1, 1] == pytest.approx(1 / 3)
    assert m.R[1, 1, 2] == pytest.approx(2.0) and m.R[0, 1, 1] == pytest.approx(6.0)
    assert m.expected_reward()[1, 1] == pytest.approx(4.0 / 3)
    assert m.mean_duration()[1, 1] == pytest.approx(0.6 / 3)
    np.testing.assert_allclose(P.sum(axis=2), 1.0)


def test_untried_rule_self_loop():
    m = _model(untried="self-loop")
    assert m.P[0, 0, 0] == 1.0 and m.P[0, 0].sum() == 1.0
    assert m.expected_reward()[0, 0] == 0.0


def test_untried_rule_optimistic_defaults_to_best_mean_reward():
    m = _model()
    assert m.untried == "optimistic"
    best = 6.0  # mean reward of (0, 1): (5 + 7) / 2
    assert m.fallback_reward() == best
    assert m.P[2, 1, 2] == 1.0 and m.expected_reward()[2, 1] == best
    assert m.expected_reward()[0, 1] == pytest.approx(6.0)  # tried pairs are pure ML
    m2 = _model(optimistic_reward=50.0)
    assert m2.expected_reward()[0, 0] == 50.0
    assert TransitionModel(2, 2).expected_reward().tolist() == [[0.0, 0.0], [0.0, 0.0]]


def test_untried_rule_prior_mixes_a_self_loop_into_every_pair():
    m = _model(untried="prior", prior_count=2.0, optimistic_reward=10.0)
    # (1, 1): counts s2=1:1, s2=2:2, plus 2 phantom self-loops on 1 with reward 10 each
    np.testing.assert_allclose(m.P[1, 1], [0.0, 3 / 5, 2 / 5])
    assert m.expected_reward()[1, 1] == pytest.approx((4.0 + 2 * 10.0) / 5)
    assert m.P[0, 0, 0] == 1.0 and m.expected_reward()[0, 0] == 10.0
    with pytest.raises(ValueError):
        TransitionModel(2, 2, untried="prior", prior_count=0.0)
    with pytest.raises(ValueError):
        TransitionModel(2, 2, untried="nonsense")


def test_untried_rule_changes_the_plan():
    # state 0: action 0 tried (reward 1, stays); action 1 never tried
    for rule, expected in (("self-loop", 0), ("optimistic", 0), ("prior", 0)):
        m = TransitionModel(1, 2, untried=rule)
        m.update(0, 0, 0, 1.0, 0.1)
        # ties go to action 0: with the default r0 = best mean = 1 both look equally good
        assert value_iteration(m, 0.9)[1][0].argmax() == expected
    m = TransitionModel(1, 2, untried="optimistic", optimistic_reward=2.0)
    m.update(0, 0, 0, 1.0, 0.1)
    V, Q = value_iteration(m, 0.9, tol=1e-10)
    assert Q[0].argmax() == 1 and V[0] == pytest.approx(2.0 / 0.1)
    m = TransitionModel(1, 2, untried="self-loop")
    m.update(0, 0, 0, 1.0, 0.1)
    V, Q = value_iteration(m, 0.9, tol=1e-10)
    assert Q[0, 1] == pytest.approx(0.9 * V[0]) and V[0] == pytest.approx(10.0)


def test_add_batch_equals_sequential_updates():
    rng = np.random.default_rng(0)
    S, A, T = 20, 4, 3000
    s, a = rng.integers(0, S, T), rng.integers(0, A, T)
    s2 = (s + rng.integers(0, 4, T)) % S
    r, d = rng.normal(size=T), rng.uniform(0.05, 0.5, T)
    seq, bat = TransitionModel(S, A), TransitionModel(S, A)
    for i in range(T):
        seq.update(s[i], a[i], s2[i], r[i], d[i])
    bat.add_batch(s[:1000], a[:1000], s2[:1000], r[:1000], d[:1000])
    bat.add_batch(s[1000:], a[1000:], s2[1000:], r[1000:], d[1000:])
    cs, rs, ds = seq.to_dense()
    cb, rb, db = bat.to_dense()
    np.testing.assert_array_equal(cs, cb)
    np.testing.assert_allclose(rs, rb, atol=1e-12)
    np.testing.assert_allclose(ds, db, atol=1e-12)
    np.testing.assert_array_equal(seq.to_coo()[2], bat.to_coo()[2])  # same first-seen edge order


def test_dense_and_coo_round_trips_are_exact():
    rng = np.random.default_rng(1)
    m = TransitionModel.from_coo(30, 8, *random_sparse_model(30, 8, rng))
    back = TransitionModel.from_coo(30, 8, *m.to_coo())
    for x, y in zip(m.to_coo(), back.to_coo()):
        np.testing.assert_array_equal(x, y)
    dense = m.to_dense()
    again = TransitionModel.from_dense(*dense).to_dense()
    for x, y in zip(dense, again):
        np.testing.assert_array_equal(x, y)
    assert dense[0].dtype == np.int64
    np.testing.assert_array_equal(m.expected_reward(), back.expected_reward())
    with pytest.raises(ValueError):
        TransitionModel.from_coo(2, 1, [0, 0], [0, 0], [1, 1], [1, 1], [0.0, 0.0], [0.1, 0.1])


def test_grow_keeps_indices_and_counts():
    m = _model()
    m.count_matrix()  # the sparse cache must follow growth too
    before = m.to_dense()
    m.grow(5)
    after = m.to_dense()
    np.testing.assert_array_equal(after[0][:3, :, :3], before[0])
    assert after[0][3:].sum() == 0 and after[0][:, :, 3:].sum() == 0
    m.update(4, 1, 3, 2.0, 0.1)
    m.update(0, 1, 4, 1.0, 0.1)
    np.testing.assert_array_equal(m.count_matrix().toarray(), m.to_dense()[0].reshape(10, 5))
    with pytest.raises(IndexError):
        m.update(5, 0, 0, 0.0, 0.1)
    with pytest.raises(ValueError):
        m.grow(4)


def test_sparse_cache_follows_updates_through_rebuilds():
    rng = np.random.default_rng(2)
    S, A = 40, 3
    m = TransitionModel(S, A)
    m.count_matrix()
    for _ in range(4000):  # rows collect many distinct next states: slots overflow, rebuilds
        m.update(int(rng.integers(S)), int(rng.integers(A)), int(rng.integers(S)), float(rng.normal()), 0.1)
    np.testing.assert_array_equal(m.count_matrix().toarray(), m.to_dense()[0].reshape(S * A, S))
    cached = m._row_reward_sums()
    k = m.nnz
    plain = np.bincount(m._e_row[:k], weights=m._e_r[:k], minlength=S * A)
    np.testing.assert_array_equal(cached, plain)  # same additions in the same order


def test_log_likelihood_by_hand():
    m = _model()
    s, a, s2 = [1, 1, 0], [1, 1, 1], [2, 1, 1]
    assert m.log_likelihood(s, a, s2) == pytest.approx(np.log(2 / 3) + np.log(1 / 3) + np.log(1.0))
    assert m.log_likelihood([0], [1], [0]) == -np.inf  # never seen
    assert m.log_likelihood([0], [0], [0]) == -np.inf  # untried pair
    # additive smoothing: (n + k) / (N + k S)
    assert m.log_likelihood([0, 0], [1, 0], [0, 2], smoothing=0.5) == pytest.approx(
        np.log(0.5 / (2 + 1.5)) + np.log(0.5 / 1.5))


def test_sparse_effective_transition_matrix_equals_dense():
    m = _model(untried="prior", prior_count=0.5)
    np.testing.assert_allclose(m.transition_csr().toarray(), m.P.reshape(6, 3))
