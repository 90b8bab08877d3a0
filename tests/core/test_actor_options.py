"""The actor options beyond the paper, each against an answer that can be computed: the product's
(the speed reward, the actor's floor and entropy gradient, the semi-Markov critic) and the lab
variants' learner extensions, made here through the lab's learner keywords (modelac_cli/lab/learners)."""

import numpy as np
import pytest

from modelac_cli.core import ChainWorld, SoftmaxActor, TransitionModel
from modelac_cli.lab.learners import learner_from_state_dict, make_learner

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


def assert_resumes_exactly(make, world, steps, seed):
    """Two learners from `make` run `steps` each on `world`; the second is rebuilt from its state
    dict; both run `steps` more: their states must be identical. Returns the rebuilt one."""
    a, b = make(), make()
    rng_a, rng_b = np.random.default_rng(seed), np.random.default_rng(seed)
    run(a, world, steps, rng_a)
    run(b, world, steps, rng_b)
    b = learner_from_state_dict(b.state_dict())
    run(a, world, steps, rng_a)
    run(b, world, steps, rng_b)
    assert_same_state(a.state_dict(), b.state_dict())
    return b


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_a_normalised_run_does_not_depend_on_the_reward_unit(method):
    world = SparseWorld(6, 3, seed=4)
    kw = {"alpha": 0.05, "td_scale": "rms", "entropy": 0.01}
    if method == "modelac":
        kw["model_actor"] = 0.01
    mm = make_learner(method, 6, 3, **kw)
    m = make_learner(method, 6, 3, **kw)
    a_mm = actions_of(mm, Scaled(world, 1000.0), 3000, seed=1)
    a_m = actions_of(m, world, 3000, seed=1)
    assert a_mm == a_m
    np.testing.assert_allclose(mm.actor.theta, m.actor.theta, rtol=1e-6, atol=1e-9)
    # the paper's actor is not invariant: the same change of unit changes what it does
    kw.pop("td_scale")
    assert actions_of(make_learner(method, 6, 3, **kw), Scaled(world, 1000.0), 3000, seed=1) != \
        actions_of(make_learner(method, 6, 3, **kw), world, 3000, seed=1)


def test_td_scale_is_the_running_rms_of_the_td_errors():
    learner = make_learner("ac", 3, 2, td_scale="rms", td_scale_rate=0.5)
    assert learner.td_sigma(4.0) == pytest.approx(4.0)  # bias-corrected: the first error itself
    # (0.5 * 16 + 0.5 * (4 - 0.5 * 16) ... ) by hand: ms = 8 then 8 + 0.5 (1 - 8) = 4.5; c = 0.75
    assert learner.td_sigma(1.0) == pytest.approx(np.sqrt(4.5 / 0.75))
    assert make_learner("ac", 3, 2).td_sigma(123.0) == 1.0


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


def test_entropy_pulls_a_peaked_policy_toward_uniform_when_rewards_say_nothing():
    theta = np.tile([3.0, 0.0, 0.0], (2, 1))
    world = ChainWorld(2, goal_reward=0.0, trap_reward=0.0)
    with_bonus = make_learner("ac", 2, 2, alpha=0.5, entropy=1.0, theta=theta[:, :2])
    without = make_learner("ac", 2, 2, alpha=0.5, theta=theta[:, :2])
    rng = np.random.default_rng(0)
    run(with_bonus, world, 400, rng)
    run(without, world, 400, np.random.default_rng(0))
    np.testing.assert_array_equal(without.actor.theta, theta[:, :2])  # zero TD errors: no change
    assert np.abs(with_bonus.policy() - 0.5).max() < 0.05


def test_the_model_actor_improves_states_the_robot_never_visits():
    """Given the true chain model, model_actor alone (alpha tiny) makes 'right' likely in every
    state, while only state 0 is ever visited; without it the unvisited rows stay uniform."""
    P, R = CHAIN.true_model()
    counts = np.rint(P * 1000).astype(np.int64)
    learners = {eta: make_learner("modelac", 5, 2, alpha=1e-9, model_actor=eta,
                                  model=TransitionModel.from_dense(counts, R * counts, 0.1 * counts))
                for eta in (0.0, 2.0)}
    for learner in learners.values():
        for _ in range(300):
            learner.update(0, 0, 0.2, 0, 0.1)  # always the trap, always state 0
    assert (learners[2.0].policy()[:, 1] > 0.9).all()
    np.testing.assert_allclose(learners[0.0].policy()[1:], 0.5, atol=1e-6)


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_options_survive_a_state_dict_round_trip(method):
    kw = {"alpha": 0.05, "td_scale": "rms", "td_scale_rate": 0.05, "entropy": 0.02}
    if method == "modelac":
        kw["model_actor"] = 0.01
    b = assert_resumes_exactly(lambda: make_learner(method, 6, 3, **kw), SparseWorld(6, 3, seed=2), 500, seed=5)
    assert [type(e).__name__ for e in b.extensions][:2] == ["RmsScale", "EntropyPull"] and b.extensions[1].c == 0.02


class TwoPaces:
    """One state, two actions: a long step (0.1 s, 2 mm) or a short one (0.02 s, 1 mm). Per step
    the long one earns more; per second the short one (50 mm/s against 20)."""

    n_states, n_actions = 1, 2

    def step(self, s, a, rng):
        return (0, 2.0, 0.1) if a == 0 else (0, 1.0, 0.02)


def pace_chosen(method, **options):
    """(the pace a learner settles on in TwoPaces after 3000 steps, the learner); it must be sure of it."""
    learner = make_learner(method, 1, 2, alpha=0.05, **options)
    run(learner, TwoPaces(), 3000, np.random.default_rng(0), episode_len=0)
    chosen = learner.greedy_action(0)
    assert learner.policy()[0, chosen] > 0.9
    return chosen, learner


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_discounting_per_second_prefers_the_faster_pace_and_per_step_the_longer_step(method):
    assert {g: pace_chosen(method, gamma_per_s=g)[0] for g in (0.0, 0.1)} == {0.0: 0, 0.1: 1}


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


def test_a_population_keeps_its_best_policy_and_resumes_exactly():
    """Chain world: the best policy (always right) is found, the kept policy is the best-scored
    one, the shared model counts each step once, and a state-dict round trip continues exactly."""
    from modelac_cli.lab.learners.population import ModelACPopulation

    kw = {"alpha": 0.1, "policies": 3, "segment_steps": 50}
    pop = make_learner("modelac", 5, 2, **kw)
    twin = make_learner("modelac", 5, 2, **kw)
    assert isinstance(pop, ModelACPopulation)
    rng_a, rng_b = np.random.default_rng(0), np.random.default_rng(0)
    run(pop, CHAIN, 3000, rng_a)
    run(twin, CHAIN, 3000, rng_b)
    assert pop.model.visits().sum() == 3000  # one shared model, one count per step
    assert all(m.model is pop.model for m in pop.members)
    assert pop.scored.all() and pop.actor is pop.members[int(pop.scores.argmax())].actor
    assert [pop.greedy_action(s) for s in range(5)] == CHAIN.best_actions().tolist()
    twin = learner_from_state_dict(twin.state_dict())
    assert all(m.model is twin.model for m in twin.members)
    run(pop, CHAIN, 500, rng_a)
    run(twin, CHAIN, 500, rng_b)
    assert_same_state(pop.state_dict(), twin.state_dict())


def test_importance_ratios_leave_the_acting_policy_on_policy():
    """The behaviour policy's update in a population equals a lone ModelAC's on the same step;
    a policy that would never take the action (ratio 0) only loses its trace."""
    from modelac_cli.core import ModelAC

    pop = make_learner("modelac", 3, 2, policies=2, init_noise=0.0)
    lone = ModelAC(3, 2)
    pop.members[1].actor.theta[0] = [50.0, -50.0]  # policy 1 almost never takes action 1 in state 0
    pop.members[1].actor.pi[0] = [1.0, 0.0]
    for learner in (pop, lone):
        learner.update(0, 1, 2.0, 1, 0.1)
    np.testing.assert_array_equal(pop.members[0].actor.theta, lone.actor.theta)
    np.testing.assert_array_equal(pop.members[1].actor.theta[0], [50.0, -50.0])
    assert not pop.members[1].actor.active.any()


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


def test_the_floor_is_learned_with_and_survives_a_round_trip():
    b = assert_resumes_exactly(lambda: make_learner("modelac", 6, 3, alpha=0.05, prob_floor=0.3),
                               SparseWorld(6, 3, seed=7), 400, seed=2)
    assert b.actor.floor == 0.3 and (b.actor.behaviour_policy() >= 0.1 - 1e-12).all()


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_the_count_bonus_adds_c_over_root_n_to_the_actors_td_error(method):
    """Two learners, one with count_bonus c: on the same steps the only difference is the actor's
    step, by alpha * c / sqrt(N(s, a)) times the eligibility, N counting this step too."""
    c, alpha = 3.0, 0.1
    plain = make_learner(method, 2, 2, alpha=alpha, lam=0.0)
    bonus = make_learner(method, 2, 2, alpha=alpha, lam=0.0, count_bonus=c)
    steps = [(0, 1, 1.0, 1), (1, 0, 0.5, 0), (0, 1, 1.0, 1), (0, 1, 2.0, 0)]
    for s, a, r, s2 in steps:
        before_plain, before_bonus = plain.actor.theta.copy(), bonus.actor.theta.copy()
        e = np.zeros(2)
        e[a] = 1.0
        e -= bonus.actor.row(s)  # grad log pi(a|s) at tau 1, the same for both (same theta so far)
        np.testing.assert_allclose(before_plain, before_bonus)
        plain.update(s, a, r, s2, 0.1)
        bonus.update(s, a, r, s2, 0.1)
        n = bonus.model.count(s, a)
        extra = (bonus.actor.theta - before_bonus) - (plain.actor.theta - before_plain)
        np.testing.assert_allclose(extra[s], alpha * c / np.sqrt(n) * e, atol=1e-12)
        # undo the bonus so both continue from the same policy
        bonus.actor.add_to_rows(s, -extra[s])
    np.testing.assert_allclose(plain.V, bonus.V, rtol=1e-12)  # the critic sees the real rewards only


def test_the_count_bonus_keeps_a_worse_but_rare_pose_tried():
    """A two-armed bandit (arm 0 pays 1, arm 1 pays 0): without the bonus the actor all but drops
    arm 1; with it arm 1 keeps being tried, and the better arm still wins."""
    taken = {}
    for c in (0.0, 20.0):
        learner = make_learner("ac", 1, 2, alpha=0.05, lam=0.0, count_bonus=c)
        rng = np.random.default_rng(0)
        for _ in range(3000):
            a = learner.act(0, rng)
            learner.update(0, a, 1.0 if a == 0 else 0.0, 0, 0.1)
        taken[c] = learner.model.count(0, 1)
        assert learner.greedy_action(0) == 0
    assert taken[20.0] > 2 * taken[0.0]


def test_a_population_that_shares_only_the_model_learns_each_policy_from_its_own_segments():
    """share 'own': while policy 0 acts, policy 1's actor does not move (and the reverse); the
    model counts every step; a state-dict round trip continues exactly."""
    kw = {"alpha": 0.1, "policies": 2, "segment_steps": 25, "share": "own"}
    pop = make_learner("modelac", 5, 2, **kw)
    rng = np.random.default_rng(0)
    s = 0
    for t in range(100):
        acting = pop.behaviour
        idle = pop.members[1 - acting].actor.theta.copy()
        a = pop.act(s, rng)
        s2, r, d = CHAIN.step(s, a, rng)
        pop.update(s, a, r, s2, d)
        np.testing.assert_array_equal(pop.members[1 - acting].actor.theta, idle)
        s = s2
    assert pop.model.visits().sum() == 100 and pop.scored.all()
    b = assert_resumes_exactly(lambda: make_learner("modelac", 5, 2, **kw), CHAIN, 300, seed=3)
    assert b.share == "own"
    with pytest.raises(ValueError, match="share"):
        make_learner("modelac", 5, 2, policies=2, share="all")


def test_a_culled_population_keeps_the_best_scored_policy_and_only_it_acts_and_learns():
    """cull_after_s: at the end of the first turn finishing past that much robot time, the policy
    with the best score is chosen; from then on it alone acts and learns, it is the one kept even
    when another's stale score is higher, and a state-dict round trip continues exactly."""
    kw = {"alpha": 0.1, "policies": 3, "segment_steps": 20, "share": "own", "cull_after_s": 6.0}
    pop = make_learner("modelac", 5, 2, **kw)
    rng = np.random.default_rng(0)
    s, chosen = 0, None
    for t in range(400):
        if chosen is None and pop.culled >= 0:
            chosen = pop.culled
            assert pop.robot_time >= 6.0 and pop.scored.all()
            assert chosen == int(pop.scores.argmax())  # the best score when the turn ended
            frozen = [m.actor.theta.copy() for m in pop.members]
        a = pop.act(s, rng)
        s2, r, d = CHAIN.step(s, a, rng)
        pop.update(s, a, r, s2, d)
        s = s2
        if chosen is not None:
            assert pop.behaviour == chosen
    assert chosen is not None and pop.model.visits().sum() == 400
    for k, member in enumerate(pop.members):
        moved = not np.array_equal(member.actor.theta, frozen[k])
        assert moved == (k == chosen)
    others = [k for k in range(3) if k != chosen]
    pop.scores[others[0]] = pop.scores[chosen] + 100.0  # a stale score does not unseat the winner
    assert pop.actor is pop.members[chosen].actor
    b = assert_resumes_exactly(lambda: make_learner("modelac", 5, 2, **kw), CHAIN, 150, seed=3)
    assert b.culled >= 0 and b.cull_after_s == 6.0
    with pytest.raises(ValueError, match="cull_after_s"):
        make_learner("modelac", 5, 2, policies=2, cull_after_s=-1.0)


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


def test_the_speed_reward_survives_a_state_dict_round_trip():
    b = assert_resumes_exactly(lambda: make_learner("modelac", 6, 3, alpha=0.05, speed_reward=0.05),
                               VariedSteps(SparseWorld(6, 3, seed=2)), 500, seed=5)
    assert b.speed_reward == 0.05
    pop = assert_resumes_exactly(lambda: make_learner("modelac", 6, 3, alpha=0.05, speed_reward=0.05, policies=2),
                                 VariedSteps(SparseWorld(6, 3, seed=2)), 500, seed=5)
    assert all(member.speed_sum.sum() != 0 for member in pop.members)
    with pytest.raises(ValueError, match="speed_reward"):
        make_learner("ac", 6, 3, speed_reward=-1.0)


def test_counts_a_learner_starts_with_pay_their_pairs_summed_reward_over_summed_duration():
    """A model given at the start (fit-model's counts: only sums known) enters the speed sums as
    D x total reward / max(total duration, count x D) per pair; the learner's own steps then add
    their own speed rewards, and a population's policies each count every step."""
    m = TransitionModel(2, 2)
    m.update(0, 0, 1, 2.0, 0.1)
    m.update(0, 0, 1, 1.0, 0.2)  # pair (0, 0): 3 mm in 0.3 s, 10 mm/s
    m.update(1, 1, 0, 4.0, 0.1)  # pair (1, 1): 40 mm/s
    m.update(1, 0, 0, 1.0, 0.01)  # pair (1, 0): shorter than D, paid its reward
    learner = make_learner("modelac", 2, 2, speed_reward=0.05, model=m)
    np.testing.assert_allclose(learner.speed_sum, [2 * 0.05 * 10.0, 0.0, 1.0, 0.05 * 40.0])
    learner.update(0, 0, 0.5, 1, 0.01)  # 50 mm/s, but shorter than D: paid its 0.5 mm
    learner.update(0, 0, 1.0, 1, 0.1)  # 10 mm/s for 0.1 s: paid 0.5
    assert learner.speed_sum[0] == pytest.approx(1.0 + 0.5 + 0.5)
    learner.grow(3)
    assert learner.speed_sum.shape == (6,) and not learner.speed_sum[4:].any()
    pop = make_learner("modelac", 2, 2, speed_reward=0.05, policies=2)
    pop.update(0, 1, 1.0, 1, 0.1)
    assert [member.speed_sum[1] for member in pop.members] == [pytest.approx(0.5)] * 2
