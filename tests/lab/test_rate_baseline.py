"""The rate baseline, a lab variant (modelac_cli/lab/rate_baseline.py): the learner's time cost,
against hand computations, a toy world where it changes the preferred pace, and state-dict round
trips through the lab's extensions."""

import numpy as np
import pytest

from modelac_cli.core import make_learner
from modelac_cli.core.factory import learner_from_state_dict
from modelac_cli.lab import stored_composite, stored_extensions
from modelac_cli.lab.learners import make_learner as lab_learner
from modelac_cli.lab.rate_baseline import RunningRate
from tests.core.test_actor_options import pace_chosen
from tests.core.test_learners import SparseWorld, assert_same_state, run


def cost_of(learner) -> RunningRate:
    """The learner's time cost (its RunningRate extension)."""
    return next(e for e in learner.extensions if isinstance(e, RunningRate))


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_a_time_cost_makes_a_per_step_learner_prefer_the_faster_pace(method):
    """TwoPaces at gamma 0.9 per step: without the rate baseline the long step (2 mm per step)
    wins; with it each step pays rho x its duration, and at the short pace's rate (50 mm/s) the
    long step nets 2 - 5 = -3 mm against the short one's 0, so the short pace wins."""
    assert pace_chosen(method)[0] == 0
    chosen, learner = pace_chosen(method, extensions=[RunningRate(0.01)])
    assert chosen == 1
    assert cost_of(learner).rate() == pytest.approx(50.0, rel=0.05)  # the pace it settled on


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_the_rate_baseline_td_error_and_critic_by_hand(method):
    rng = np.random.default_rng(4)
    world = SparseWorld(5, 3, seed=1)
    learner = make_learner(method, 5, 3, alpha=0.01, extensions=[RunningRate(0.1)])
    s, steps = 0, []
    for _ in range(60):
        a = learner.act(s, rng)
        s2, r, d = world.step(s, a, rng)
        steps.append((r, d))
        before_V, before_rho, pi = learner.V.copy(), cost_of(learner).rate(), learner.actor.behaviour_policy().copy()
        out = learner.update(s, a, r, s2, d)
        assert out["td_error"] == pytest.approx(r - before_rho * d + 0.9 * before_V[s2] - before_V[s], abs=1e-12)
        s = s2
    # rho: sums of reward and duration, each decayed by 0.9 per step, never below 0
    R = T = 0.0
    for r, d in steps:
        R, T = 0.9 * R + r, 0.9 * T + d
    assert cost_of(learner).rate() == pytest.approx(max(0.0, R / T), rel=1e-12)
    if method == "modelac":  # V (of the policy before the step's actor update) solves the system with rewards r - rho d
        m = learner.model
        d = m.mean_duration()
        d = np.where(d > 0, d, (d * m.visits()).sum() / m.visits().sum())
        P = m.P
        r_pi = (pi * (m.expected_reward() - cost_of(learner).rate() * d)).sum(axis=1)
        expected = np.linalg.solve(np.eye(5) - 0.9 * np.einsum("sa,sat->st", pi, P), r_pi)
        np.testing.assert_allclose(learner.V, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("draws", [1, 2])
def test_the_rate_baseline_survives_a_state_dict_round_trip(draws):
    """The learner's state dict holds the time cost's entries (rate_baseline, rate_r, rate_t, the
    names of runs stored before the lab); the lab's stored_extensions rebuilds it from them, each
    member of draws its own."""
    world = SparseWorld(6, 3, seed=2)
    extra = {"draws": 2, "draw_steps": 300} if draws > 1 else {}
    make = lambda: lab_learner("modelac", 6, 3, alpha=0.05, time_cost=RunningRate(0.02), **extra)  # noqa: E731
    a, b = make(), make()
    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    run(a, world, 500, rng_a)
    run(b, world, 500, rng_b)
    stored = b.state_dict()
    b = learner_from_state_dict(stored, stored_extensions, stored_composite)
    run(a, world, 500, rng_a)
    run(b, world, 500, rng_b)
    assert_same_state(a.state_dict(), b.state_dict())
    members = b.members if draws > 1 else [b]
    assert all(cost_of(m).eta == 0.02 and cost_of(m).rate_t > 0 for m in members)
    assert len({id(cost_of(m)) for m in members}) == len(members)
    if draws == 1:
        plain = learner_from_state_dict(stored)  # without the lab's extensions: no time cost
        assert plain.extensions == []


def test_the_learner_without_a_time_cost_charges_nothing_and_stores_no_rate():
    learner = make_learner("ac", 3, 2, alpha=0.05)
    assert learner.extensions == [] and learner.reward_offset() is None and "rate_baseline" not in learner.state_dict()


def test_the_running_rate_by_hand():
    cost = RunningRate(0.5)
    assert cost.rate() == 0.0
    cost.track(10.0, 0.1)   # R = 10, T = 0.1
    cost.track(-30.0, 0.1)  # R = 5 - 30 = -25, T = 0.15: negative, charged as 0
    assert cost.rate() == 0.0
    cost.track(100.0, 0.05)  # R = -12.5 + 100 = 87.5, T = 0.075 + 0.05 = 0.125
    assert cost.rate() == pytest.approx(87.5 / 0.125)
    fresh = cost.fresh()
    assert fresh.eta == 0.5 and fresh.rate() == 0.0 and cost.rate() > 0
    with pytest.raises(ValueError):
        RunningRate(1.0)
