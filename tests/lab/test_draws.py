"""Draws: independent starts of one learner in turn, the best-scored one continued."""

import numpy as np
import pytest

from modelac_cli.lab.learners import make_learner
from modelac_cli.lab.learners.draws import Draws
from modelac_cli.core.learners import ActorCritic

from tests.core.test_actor_options import CHAIN
from tests.core.test_learners import SparseWorld
from tests.lab.test_actor_extensions import assert_resumes_exactly


def walk(learner, world, steps, seed):
    """(s, a, r, d, member acting) of every step of `steps` on `world`."""
    rng = np.random.default_rng(seed)
    s, taken = 0, []
    for _ in range(steps):
        k = learner.current
        a = learner.act(s, rng)
        s2, r, d = world.step(s, a, rng)
        learner.update(s, a, r, s2, d)
        taken.append((s, a, r, d, k))
        s = s2
    return taken


@pytest.mark.parametrize("method", ["ac", "modelac"])
def test_draws_run_in_turn_and_the_best_scored_one_goes_on_alone(method):
    """3 draws of 40 steps on the chain: draw k is member k's alone (the others' thetas do not
    move), its score is the reward per second of its last 8 steps (the last fifth), and after
    the third the member with the best score acts and learns for the rest of the run."""
    learner = make_learner(method, 5, 2, alpha=0.2, draws=3, draw_steps=40)
    assert isinstance(learner, Draws) and learner.draws == 3
    start = [m.actor.theta.copy() for m in learner.members]
    rng = np.random.default_rng(1)
    s, taken = 0, []
    for t in range(200):
        before = [m.actor.theta.copy() for m in learner.members]
        k = learner.current
        a = learner.act(s, rng)
        s2, r, d = CHAIN.step(s, a, rng)
        learner.update(s, a, r, s2, d)
        taken.append((r, d, k))
        for j, m in enumerate(learner.members):  # only the member that acted learned
            assert np.array_equal(m.actor.theta, before[j]) or j == k
        s = s2
    for k in range(3):
        draw = taken[40 * k: 40 * (k + 1)]
        assert {step[2] for step in draw} == {k}
        scored = draw[32:]
        assert learner.scores[k] == pytest.approx(sum(r for r, _, _ in scored) / sum(d for _, d, _ in scored))
        assert not np.array_equal(learner.members[k].actor.theta, start[k])  # each draw learned
    chosen = int(np.argmax(learner.scores))
    assert learner.chosen == learner.current == chosen
    assert {step[2] for step in taken[120:]} == {chosen}
    assert learner.actor is learner.members[chosen].actor and learner.V is learner.members[chosen].V
    assert learner.model.visits().sum() == 200  # one shared model counted every step once
    assert all(m.model is learner.model for m in learner.members)


def test_a_draw_spans_robot_time_and_a_model_critic_starts_from_the_model_as_it_stands():
    """draw_s: a draw ends at the first step reaching that much robot time; the next modelac
    member starts with V of the shared model (every step of the earlier draw in it) under its
    own, unchanged policy."""
    world = SparseWorld(6, 3, seed=2)
    learner = make_learner("modelac", 6, 3, alpha=0.1, draws=2, draw_s=3.0)
    taken = walk(learner, world, 300, seed=4)
    first = taken[: [t[4] for t in taken].index(1)]  # the first draw: the steps before member 1 acts
    assert sum(t[3] for t in first[:-1]) < 3.0 <= sum(t[3] for t in first)
    # rebuild the moment the second draw begins: its critic is the model's V under its policy
    again = make_learner("modelac", 6, 3, alpha=0.1, draws=2, draw_s=3.0)
    walk(again, world, len(first), seed=4)
    second = again.members[1]
    assert again.current == 1 and second.model.visits().sum() == len(first)
    np.testing.assert_allclose(second.V, second.evaluate()[0], atol=1e-9)
    assert np.abs(second.V).sum() > 0


def test_draws_grow_together_and_round_trip_exactly():
    learner = make_learner("ac", 5, 2, alpha=0.1, draws=2, draw_steps=30, speed_reward=0.05)
    walk(learner, CHAIN, 40, seed=0)
    learner.grow(7)
    assert learner.n_states == 7 and all(m.actor.theta.shape == (7, 2) and m.V.size == 7 for m in learner.members)
    assert all(m.speed_sum.size == 14 for m in learner.members)
    # a state-dict round trip in the middle of the second draw and after the choice continues exactly
    for steps in (45, 80):
        b = assert_resumes_exactly(lambda: make_learner("ac", 5, 2, alpha=0.1, draws=2, draw_steps=30), CHAIN, steps, seed=3)
        assert isinstance(b, Draws) and isinstance(b.members[0], ActorCritic)
    assert b.chosen >= 0


def test_draws_refuse_what_they_cannot_do():
    with pytest.raises(ValueError, match="one of them"):
        make_learner("ac", 5, 2, draws=2)
    with pytest.raises(ValueError, match="one of them"):
        make_learner("ac", 5, 2, draws=2, draw_s=1.0, draw_steps=10)
    with pytest.raises(ValueError, match="one actor-critic"):
        make_learner("rnd-dp", 5, 2, draws=2, draw_steps=10)
    with pytest.raises(ValueError, match="one actor-critic"):
        make_learner("modelac", 5, 2, draws=2, draw_steps=10, policies=2)
    assert not isinstance(make_learner("ac", 5, 2, draws=1, draw_steps=10), Draws)  # one draw: the plain learner


def test_with_episodes_a_draw_runs_on_to_the_end_of_its_episode():
    """at_episode_end: the draw that used its 40 steps at step 40 goes on until the episode
    boundary at step 50 (episodes of 25 steps), so the next draw starts with an episode."""
    learner = make_learner("ac", 5, 2, alpha=0.1, draws=2, draw_steps=40, at_episode_end=True)
    rng = np.random.default_rng(2)
    s, acting, rewards = 0, [], []
    for t in range(150):
        if t and t % 25 == 0:
            learner.end_episode()
        acting.append(learner.current)
        a = learner.act(s, rng)
        s2, r, d = CHAIN.step(s, a, rng)
        learner.update(s, a, r, s2, d)
        rewards.append(r)
        s = s2
    assert acting[:50] == [0] * 50 and acting[50:100] == [1] * 50  # draws of 50 steps: 40 rounded up to the episode
    assert learner.chosen >= 0 and set(acting[100:]) == {learner.chosen}
    # scored from step 33 of the draw (past four fifths of its 40) to its end, 0.1 s per step
    assert learner.scores[1] == pytest.approx(sum(rewards[82:100]) / (18 * 0.1))
    b = assert_resumes_exactly(lambda: make_learner("ac", 5, 2, alpha=0.1, draws=2, draw_steps=40, at_episode_end=True), CHAIN, 45, seed=3)
    assert b.at_episode_end


def test_a_floor_keeps_the_first_learner_while_no_draw_walks():
    """floor: after a draw, a further one starts only if some draw so far scored above it. Above
    every score the first learner goes on alone after its draw (the second never acts); below
    them the draws run as without a floor."""
    high = make_learner("ac", 5, 2, alpha=0.2, draws=2, draw_steps=40, floor=1e6)
    taken = walk(high, CHAIN, 120, seed=1)
    assert high.chosen == 0 and {t[4] for t in taken} == {0}
    assert np.array_equal(high.members[1].actor.theta, np.zeros((5, 2)))
    low = make_learner("ac", 5, 2, alpha=0.2, draws=2, draw_steps=40, floor=-1.0)
    plain = make_learner("ac", 5, 2, alpha=0.2, draws=2, draw_steps=40)
    assert [t[4] for t in walk(low, CHAIN, 120, seed=1)] == [t[4] for t in walk(plain, CHAIN, 120, seed=1)]
    np.testing.assert_array_equal(low.actor.theta, plain.actor.theta)
    b = assert_resumes_exactly(lambda: make_learner("ac", 5, 2, alpha=0.2, draws=2, draw_steps=40, floor=0.5), CHAIN, 30, seed=2)
    assert b.has_floor and b.floor == 0.5
