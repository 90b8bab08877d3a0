"""split_tables: a previous-pose policy table as the bias actor's point and previous-pose tables."""

import numpy as np
import pytest

from modelac_cli.core.bias_tables import split_tables


def test_an_additive_table_comes_back_exactly():
    rng = np.random.default_rng(0)
    S, P, A = 5, 4, 3
    point, prev = rng.normal(size=(S, A)), rng.normal(size=(P, A))
    theta = (point[:, None, :] + prev[None, :, :]).reshape(S * P, A)
    got_point, got_prev = split_tables(theta, P)
    np.testing.assert_allclose(got_point[:, None, :] + got_prev[None, :, :], theta.reshape(S, P, A), atol=1e-9)
    # the constant per action sits in the point table: prev has mean 0 over its rows
    np.testing.assert_allclose(got_prev.mean(axis=0), 0.0, atol=1e-12)
    np.testing.assert_allclose(got_prev, prev - prev.mean(axis=0), atol=1e-9)


def test_a_two_by_two_interaction_splits_as_computed_by_hand():
    # one action; theta[s, p] = [[1, 0], [0, 0]] with unit weights: the least-squares additive
    # fit of a 2 x 2 table is row mean + column mean - grand mean: [[0.75, 0.25], [0.25, -0.25]]
    theta = np.array([[1.0], [0.0], [0.0], [0.0]])
    point, prev = split_tables(theta, 2)
    fit = point[:, None, 0] + prev[None, :, 0]
    np.testing.assert_allclose(fit, [[0.75, 0.25], [0.25, -0.25]], atol=1e-9)
    np.testing.assert_allclose(prev[:, 0], [0.25, -0.25], atol=1e-9)  # column mean - grand mean
    np.testing.assert_allclose(point[:, 0], [0.5, 0.0], atol=1e-9)  # row mean


def test_weights_decide_whose_preference_survives():
    # a 2 x 2 table (one action) with an interaction r = t00 - t01 - t10 + t11 = 2 cannot be
    # additive: weighted least squares leaves residuals e = theta - fit with w e = lam s,
    # s = [[1, -1], [-1, 1]] and lam = r / sum(1 / w) (a Lagrange multiplier, by hand), so the
    # well-seen states keep their preference almost whole and the rare ones give way
    theta = np.array([[1.0], [-1.0], [0.0], [0.0]])
    w = np.array([[100.0, 1.0], [1.0, 100.0]])
    point, prev = split_tables(theta, 2, w.ravel())
    fit = point[:, None, 0] + prev[None, :, 0]
    lam = 2.0 / (1 / 100 + 1 + 1 + 1 / 100)
    expected = theta.reshape(2, 2) - lam * np.array([[1, -1], [-1, 1]]) / w
    np.testing.assert_allclose(fit, expected, atol=1e-9)
    assert abs(fit[0, 0] - 1.0) < 0.01 and abs(fit[0, 1] + 1.0) > 0.9


def test_an_unseen_state_does_not_pull():
    # point 1 seen only after pose 1: the fit is exact on the three seen states whatever the
    # unseen (1, 0) says
    theta = np.array([[1.0], [-1.0], [5.0], [0.0]])
    point, prev = split_tables(theta, 2, np.array([100.0, 1.0, 0.0, 1.0]))
    fit = point[:, None, 0] + prev[None, :, 0]
    np.testing.assert_allclose([fit[0, 0], fit[0, 1], fit[1, 1]], [1.0, -1.0, 0.0], atol=1e-9)


def test_unseen_points_get_zero_rows_and_bad_shapes_are_refused():
    theta = np.ones((6, 2))
    point, prev = split_tables(theta, 3, np.array([1, 1, 1, 0, 0, 0]))
    assert np.all(point[1] == 0.0)
    with pytest.raises(ValueError):
        split_tables(np.ones((5, 2)), 3)
    with pytest.raises(ValueError):
        split_tables(theta, 3, -np.ones(6))


def test_below_best_floors_deep_preferences_and_centres_rows():
    """Row [0, -1, -20] at depth 5: [0, -1, -5] centred, [2, 1, -3]; a row within the depth only
    loses its mean, so its softmax is the same."""
    from modelac_cli.core.bias_tables import below_best

    out = below_best(np.array([[0.0, -1.0, -20.0], [3.0, 2.0, 1.0]]), depth=5.0)
    np.testing.assert_allclose(out, [[2.0, 1.0, -3.0], [1.0, 0.0, -1.0]])
    with pytest.raises(ValueError):
        below_best(np.zeros((1, 2)), depth=0.0)
