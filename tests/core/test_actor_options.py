"""The product's actor options beyond the paper (the speed reward; the actor's floor and entropy
gradient and the semi-Markov critic, which lab variants build on), each against an answer that can
be computed; and the helpers the lab's learner tests share (tests/lab/test_actor_extensions.py)."""

import numpy as np
import pytest

from modelac_cli.core import ChainWorld, SoftmaxActor, TransitionModel
from modelac_cli.core import make_learner
from modelac_cli.core.factory import learner_from_state_dict

from tests.core.test_learners import SparseWorld, assert_same_state, run

CHAIN = ChainWorld(5, slip=0.1, trap_reward=0.2)


class Scaled:
    """A world whose every reward is multiplied by `k` (another reward unit)."""

    def __init__(self, world, k):
        self.world, self.k = world, k
        self.n_states, self.n_actions = world.n_states, world.n_actions

    def step(self, s, a, rng):
        s2, r, d = self.world.step(s, a, rng)
        return s2, self.k * r, d


def actions_of(learner, world, steps, seed):
    rng = np.random.default_rng(seed)
    taken = []
    s = 0
    for t in range(steps):
        if t % 20 == 0:
            learner.end_episode()
            s = int(rng.integers(world.n_states))
        a = learner.act(s, rng)
        taken.append(a)
        s2, r, d = world.step(s, a, rng)
        learner.update(s, a, r, s2, d)
        s = s2
    return taken


def assert_resumes_exactly(make, world, steps, seed, rebuild=learner_from_state_dict):
    """Two learners from `make` run `steps` each on `world`; the second is rebuilt from its state
    dict (by `rebuild`); both run `steps` more: their states must be identical. Returns the
    rebuilt one."""
    a, b = make(), make()
    rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
    run(a, world, steps, rng_a)
    run(b, world, steps, rng_b)
    b = rebuild(b.state_dict())
    run(a, world, steps, rng_a)
    run(b, world, steps, rng_b)
    assert_same_state(a.state_dict(), b.state_dict())
    return b


def test_entropy_gradient_matches_finite_differences():
    rng = np.random.default_rng(0)
    actor = SoftmaxActor(2, 5, tau=0.7, theta=rng.normal(size=(2, 5)))
    allowed = np.array([True, True, False, True, True])

    def entropy(theta_row):
        a = SoftmaxActor(1, 5, tau=0.7, theta=theta_row[None])
        p = a.row(0, allowed)
        p = p[p > 0]
        return -(p * np.log(p)).sum()

    g = actor.entropy_gradient(1, allowed)
    eps = 1e-6
    for k in range(5):
        up, down = actor.theta[1].copy(), actor.theta[1].copy()
        up[k] += eps
        down[k] -= eps
        assert g[k] == pytest.approx((entropy(up) - entropy(down)) / (2 * eps), abs=1e-7)
    assert g[2] == 0.0


class TwoPaces:
    """One state, two actions: a long step (0.1 s, 2 mm) or a short one (0.02 s, 1 mm). Per step
    the long one earns more; per second the short one (50 mm/s against 20)."""

    n_states, n_actions = 1, 2

    def step(self, s, a, rng):
        return (0, 2.0, 0.1) if a == 0 else (0, 1.0, 0.02)


def pace_chosen(method, make=make_learner, **options):
    """(the pace a learner settles on in TwoPaces after 3000 steps, the learner `make` builds);
    it must be sure of it."""
    learner = make(method, 1, 2, alpha=0.05, **options)
    run(learner, TwoPaces(), 3000, np.random.default_rng(0), episode_len=0)
    chosen = learner.greedy_action(0)
    assert learner.policy()[0, chosen] > 0.9
    return chosen, learner


def test_the_semi_markov_critic_solves_the_discounted_system_by_hand():
    from modelac_cli.core import iterate_policy, solve_policy
    from modelac_cli.core.critic import step_discounts
    from modelac_cli.core.toyworlds import random_sparse_model

    rng = np.random.default_rng(3)
    S, A = 7, 3
    s, a, s2, n, rsum, _ = random_sparse_model(S, A, rng, max_next=3)
    dsum = n * rng.uniform(0.01, 0.2, size=n.size)
    model = TransitionModel.from_coo(S, A, s, a, s2, n, rsum, dsum, untried="self-loop")
    pi = rng.dirichlet(np.ones(A), size=S)
    g = step_discounts(0.2, model.mean_duration(), 0.05)
    P, R = model.P, model.R
    r_pi = np.einsum("sa,sat,sat->s", pi, P, R)
    P_pi = np.einsum("sa,sa,sat->st", pi, g, P)
    expected = np.linalg.solve(np.eye(S) - P_pi, r_pi)
    np.testing.assert_allclose(solve_policy(model, pi, g), expected, rtol=1e-10)
    np.testing.assert_allclose(iterate_policy(model, pi, g, tol=1e-10)[0], expected, atol=1e-9)
    # the same duration everywhere is a per-step discount of gamma ** duration
    same = np.full((S, A), 0.2 ** 0.05)
    np.testing.assert_allclose(solve_policy(model, pi, same), solve_policy(model, pi, 0.2 ** 0.05), rtol=1e-12)


def test_a_probability_floor_keeps_every_offered_pose_and_its_gradient_is_exact():
    rng = np.random.default_rng(1)
    theta = rng.normal(size=(2, 5)) * 10.0
    actor = SoftmaxActor(2, 5, tau=0.8, theta=theta, floor=0.2)
    allowed = np.array([True, False, True, True, True])
    p = actor.row(1, allowed)
    assert p[1] == 0.0 and p.sum() == pytest.approx(1.0) and (p[allowed] >= 0.2 / 4 - 1e-15).all()

    def logp(row, a):
        other = SoftmaxActor(1, 5, tau=0.8, theta=row[None], floor=0.2)
        return np.log(other.row(0, allowed)[a])

    eps = 1e-6
    for a in (0, 3):
        g = actor.grad_log_pi(1, a, allowed)
        for k in range(5):
            up, down = theta[1].copy(), theta[1].copy()
            up[k] += eps
            down[k] -= eps
            assert g[k] == pytest.approx((logp(up, a) - logp(down, a)) / (2 * eps), abs=1e-6)


class VariedSteps:
    """A world whose steps last 0.01-0.2 s (drawn per step, `k` times that: another time unit),
    each paying a reward that grows with its duration, so per step and per second disagree."""

    def __init__(self, world, k=1.0):
        self.world, self.k = world, k
        self.n_states, self.n_actions = world.n_states, world.n_actions

    def step(self, s, a, rng):
        s2, r, _ = self.world.step(s, a, rng)
        d = float(rng.uniform(0.01, 0.2))
        return s2, r * (1.0 + 10.0 * d), self.k * d


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_paid_its_speed_a_per_step_learner_prefers_the_faster_pace(method):
    """TwoPaces: the long step pays 2 mm, the short one 1 mm, so paid the reward the long one
    wins; paid the speed times 0.02 s (20 mm/s x 0.02 = 0.4 against 50 x 0.02 = 1.0 a step),
    the short one. With D = 0.05 s the short step (0.02 s) is paid its 1 mm, the long one
    2 mm x 0.05 / 0.1 = 1.0: a tie, so D is the longest step paid in full."""
    assert pace_chosen(method)[0] == 0
    assert pace_chosen(method, speed_reward=0.02)[0] == 1


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_the_speed_reward_td_error_and_critic_by_hand(method):
    """Each TD error is r / max(d, D) x D + 0.9 V(s') - V(s); the model keeps the raw rewards;
    modelac's V solves the policy's system with each pair paid the mean of its steps' pay."""
    rng = np.random.default_rng(4)
    world = VariedSteps(SparseWorld(5, 3, seed=1))
    learner = make_learner(method, 5, 3, alpha=0.01, speed_reward=0.05)
    raw_rewards, paid = {}, {}
    s = 0
    for _ in range(80):
        a = learner.act(s, rng)
        s2, r, d = world.step(s, a, rng)
        before_V = learner.V.copy()
        out = learner.update(s, a, r, s2, d)
        assert out["td_error"] == pytest.approx(0.05 * r / max(d, 0.05) + 0.9 * before_V[s2] - before_V[s], abs=1e-12)
        raw_rewards.setdefault((s, a), []).append(r)
        paid.setdefault((s, a), []).append(0.05 * r / max(d, 0.05))
        pi = learner.actor.behaviour_policy().copy()
        s = s2
    m = learner.model
    raw = np.zeros((5, 3))
    for (i, j), rewards in raw_rewards.items():
        raw[i, j] = np.mean(rewards)
    tried = m.visits() > 0
    np.testing.assert_allclose(m.expected_reward()[tried], raw[tried], rtol=1e-12)
    if method == "modelac":
        # the critic's DP, run now under the policy `pi` the learner holds, against a solve by hand
        speed = np.zeros((5, 3))
        for (i, j), pay in paid.items():
            speed[i, j] = np.mean(pay)
        r0 = speed[tried].max()  # the optimistic rule over the speed rewards
        R = np.where(tried, speed, r0)
        np.testing.assert_allclose(m.expected_reward() + learner.reward_offset(), R, rtol=1e-12)
        V, _ = learner.evaluate()
        expected = np.linalg.solve(np.eye(5) - 0.9 * np.einsum("sa,sat->st", pi, m.P), (pi * R).sum(axis=1))
        np.testing.assert_allclose(V, expected, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_the_speed_reward_does_not_depend_on_the_time_unit(method):
    """Durations k times longer and D k times longer pay the same speed rewards: the same actions
    (a per-step learner); paid the raw reward the durations would not matter at all, so this
    also checks the speed reward is used."""
    world = SparseWorld(6, 3, seed=4)
    a_s = actions_of(make_learner(method, 6, 3, alpha=0.05, speed_reward=0.05), VariedSteps(world), 3000, seed=1)
    a_ms = actions_of(make_learner(method, 6, 3, alpha=0.05, speed_reward=50.0), VariedSteps(world, 1000.0), 3000, seed=1)
    assert a_s == a_ms
    assert a_s != actions_of(make_learner(method, 6, 3, alpha=0.05), VariedSteps(world), 3000, seed=1)
