"""The lab variants' learner extensions and composites (modelac_cli/lab), made through the lab's
learner keywords (lab/learners/__init__.py), each against an answer that can be computed: a
reward-scale invariance, hand computations of the TD error, toy worlds with a known best policy,
and state-dict round trips through the lab's stored extensions and composites."""

import numpy as np
import pytest

from modelac_cli.core import ChainWorld, TransitionModel
from modelac_cli.lab.learners import learner_from_state_dict, make_learner
from tests.core import test_actor_options as core_options
from tests.core.test_actor_options import CHAIN, Scaled, VariedSteps, actions_of
from tests.core.test_learners import SparseWorld, assert_same_state, run


def assert_resumes_exactly(make, world, steps, seed):
    """tests/core's check, the learner rebuilt through the lab's hooks."""
    return core_options.assert_resumes_exactly(make, world, steps, seed, rebuild=learner_from_state_dict)


def pace_chosen(method, **options):
    """tests/core's pace_chosen, the learner made with the lab's keywords."""
    return core_options.pace_chosen(method, make=make_learner, **options)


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


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_discounting_per_second_prefers_the_faster_pace_and_per_step_the_longer_step(method):
    assert {g: pace_chosen(method, gamma_per_s=g)[0] for g in (0.0, 0.1)} == {0.0: 0, 0.1: 1}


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
