"""The previous-pose bias actor (train, on by default; lab train --prev-pose-bias for modelac): preferences that are a point's plus the
previous pose's, a critic on points, and exact state-dict round trips."""

import numpy as np
import pytest

from modelac_cli.core import make_learner
from modelac_cli.core.actor import PrevPoseBiasActor
from tests.core.test_actor_options import assert_resumes_exactly
from tests.core.test_learners import SparseWorld

A = 3
P = A + 1  # previous poses: 0..A-1, and A for none yet


def test_one_step_moves_the_point_and_the_previous_pose_table_by_the_same_gradient():
    """x = 1 P + 2 (point 1 after pose 2): alpha delta times d log pi(a|x) lands on point row 1 and
    previous-pose row 2; point 0 after pose 2 changes with them (the table is shared), point 0
    after pose 0 does not; theta stays the sum of the two tables everywhere."""
    actor = PrevPoseBiasActor(2 * P, A, tau=0.5)
    x, a = 1 * P + 2, 1
    g = actor.grad_log_pi(x, a)
    actor.accumulate(x, a)
    actor.step(3.0, 0.1)
    np.testing.assert_allclose(actor.point[1], 0.3 * g)
    np.testing.assert_allclose(actor.prev[2], 0.3 * g)
    assert not actor.point[0].any() and not actor.prev[[0, 1, 3]].any()
    for y in range(2 * P):
        np.testing.assert_allclose(actor.theta[y], actor.point[y // P] + actor.prev[y % P])
    assert actor.theta[0 * P + 2].any() and not actor.theta[0 * P + 0].any()
    np.testing.assert_allclose(actor.pi[0 * P + 2], np.exp(actor.theta[2] / 0.5) / np.exp(actor.theta[2] / 0.5).sum())


def test_traces_decay_and_clear_on_both_tables():
    actor = PrevPoseBiasActor(2 * P, A)
    actor.accumulate(P + 1, 0)
    actor.decay(0.5)
    before = actor.point_trace.copy(), actor.prev_trace.copy()
    actor.accumulate(P + 1, 0)
    np.testing.assert_allclose(actor.point_trace[1], before[0][1] + 2 * before[0][1])
    np.testing.assert_allclose(actor.prev_trace[1], before[1][1] + 2 * before[1][1])
    actor.clear_traces()
    assert not actor.point_trace.any() and not actor.prev_trace.any()


def test_growth_adds_points_and_keeps_the_previous_pose_table():
    actor = PrevPoseBiasActor(P, A)
    actor.accumulate(2, 1)
    actor.step(1.0, 1.0)
    prev = actor.prev.copy()
    actor.grow(3 * P)
    assert actor.theta.shape == (3 * P, A) and actor.point.shape == (3, A)
    np.testing.assert_allclose(actor.prev, prev)
    np.testing.assert_allclose(actor.theta[2 * P + 2], prev[2])  # a new point starts from the shared table
    with pytest.raises(ValueError):
        actor.grow(3 * P + 1)


def test_the_ac_critic_values_points_whatever_the_pose_before():
    learner = make_learner("ac", 2 * P, A, alpha=0.1, beta=0.5, prev_pose_bias=True)
    learner.update(1 * P + 2, 0, 10.0, 0 * P + 0, 0.05)
    assert learner.V[1 * P] == pytest.approx(5.0) and np.count_nonzero(learner.V) == 1
    learner.update(1 * P + 0, 0, 0.0, 0 * P + 1, 0.05)  # the same point after another pose: the same V
    assert learner.V[1 * P] == pytest.approx(5.0 + 0.5 * (0.0 - 5.0)) and np.count_nonzero(learner.V) == 1


@pytest.mark.parametrize("method", ["ac", "modelac"])
def test_a_bias_learner_resumes_exactly_from_its_state_dict(method):
    world = SparseWorld(2 * P, A, seed=3)
    rebuilt = assert_resumes_exactly(lambda: make_learner(method, 2 * P, A, alpha=0.05, prev_pose_bias=True), world, 400, seed=2)
    assert isinstance(rebuilt.actor, PrevPoseBiasActor)


def test_a_bias_learner_refuses_what_needs_free_rows():
    from modelac_cli.lab.learners import make_learner as lab_learner  # the entropy pull is a lab extension

    with pytest.raises(ValueError):
        lab_learner("ac", 2 * P, A, prev_pose_bias=True, entropy=1.0)
    with pytest.raises(ValueError):
        PrevPoseBiasActor(2 * P + 1, A)
