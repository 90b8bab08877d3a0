"""Flip trials (lab train --flip-trials): one-state experiments judged by reward per second."""

import numpy as np
import pytest

from modelac_cli.lab.learners import make_learner
from modelac_cli.lab.learners.trials import FlipTrials, TrialsExtension

from tests.conftest import load_bench
from tests.core.test_actor_options import TwoPaces
from tests.core.test_learners import SparseWorld
from tests.lab.test_actor_extensions import assert_resumes_exactly


def trials_of(learner) -> FlipTrials:
    """The flip trials of a learner (its TrialsExtension's)."""
    return next(e.trials for e in learner.extensions if isinstance(e, TrialsExtension))


def steps_on(learner, world, n, rng, s=0, allowed=None):
    """n steps; returns the actions taken."""
    taken = []
    for _ in range(n):
        a = learner.act(s, rng, allowed)
        s2, r, d = world.step(s, a, rng)
        learner.update(s, a, r, s2, d, allowed)
        taken.append(a)
        s = s2
    return taken


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_a_trial_of_the_faster_pace_swaps_it_in(method):
    """TwoPaces, the actor sure of the long pace (0: 20 mm/s) and not learning (alpha tiny):
    8 normal steps score 20 mm/s over their last 6; the 8 trial steps always take the short pace
    (50 mm/s), which beats 20 + 10%: the two preferences swap, and only the model learned from
    the trial."""
    learner = make_learner(method, 1, 2, alpha=1e-12, theta=np.array([[20.0, 0.0]]), flip_trials=8)
    rng = np.random.default_rng(0)
    assert steps_on(learner, TwoPaces(), 8, rng) == [0] * 8
    assert trials_of(learner).baseline == pytest.approx(2.0 / 0.1)
    theta, V = learner.actor.theta.copy(), learner.V.copy()
    assert steps_on(learner, TwoPaces(), 7, rng) == [1] * 7
    np.testing.assert_array_equal(learner.actor.theta, theta)  # the trial's steps teach the actor nothing
    np.testing.assert_array_equal(learner.V, V)
    assert steps_on(learner, TwoPaces(), 1, rng) == [1]
    np.testing.assert_allclose(learner.actor.theta, theta[:, ::-1])  # the last trial step judged it: swapped
    assert (trials_of(learner).trials, trials_of(learner).swaps) == (1, 1)
    assert learner.model.count(0, 1) == 8 and learner.model.count(0, 0) == 8  # the model learned from all 16
    assert trials_of(learner).baseline == pytest.approx(1.0 / 0.02)  # the winner's rate is the next trial's bar
    assert steps_on(learner, TwoPaces(), 8, rng) == [0] * 8  # the second trial: the long pace again, rejected
    assert (trials_of(learner).trials, trials_of(learner).swaps) == (2, 1) and trials_of(learner).rejected.tolist() == [[True, False]]
    assert steps_on(learner, TwoPaces(), 8, rng) == [1] * 8  # a normal segment: the actor takes the short pace


def test_a_losing_trial_is_rejected_and_the_actor_kept():
    learner = make_learner("modelac", 1, 2, alpha=1e-12, theta=np.array([[0.0, 20.0]]), flip_trials=8)
    rng = np.random.default_rng(0)
    assert steps_on(learner, TwoPaces(), 8, rng) == [1] * 8
    theta = learner.actor.theta.copy()
    assert steps_on(learner, TwoPaces(), 8, rng) == [0] * 8
    np.testing.assert_array_equal(learner.actor.theta, theta)
    assert trials_of(learner).rejected.tolist() == [[True, False]]
    assert (trials_of(learner).trials, trials_of(learner).swaps) == (1, 0)
    # every other pose of the visited state rejected: the next trial starts the sweep over
    assert steps_on(learner, TwoPaces(), 16, rng) == [0] * 8 + [1] * 8  # a second trial, then a normal segment
    assert trials_of(learner).trials == 2 and trials_of(learner).rejected.tolist() == [[True, False]]


def test_a_trial_needs_more_than_the_margin():
    """Baseline 20 mm/s; a trial at 21 (5% better) is not enough at the 10% margin, one at 23 is."""
    for reward, swapped in ((2.1, False), (2.3, True)):
        trials = FlipTrials(1, 2, 8)
        actor = make_learner("ac", 1, 2, theta=np.array([[20.0, 0.0]])).actor
        for t in range(16):
            trials.forced(0, actor.theta, np.random.default_rng(t))
            trials.record(0, 2.0 if t < 8 else reward, 0.1, actor)
        assert (trials.swaps == 1) == swapped


def test_trials_draw_visited_states_in_proportion_and_never_the_first_choice():
    trials = FlipTrials(4, 3, 8)
    theta = np.array([[5.0, 0, 0], [0, 5.0, 0], [0, 0, 5.0], [5.0, 0, 0]])
    trials.last_visits = np.array([6.0, 2.0, 0.0, 0.0])
    np.testing.assert_allclose(trials._weights(theta), [[0, 3, 3], [1, 0, 1], [0, 0, 0], [0, 0, 0]])
    rng, drawn = np.random.default_rng(1), []
    for _ in range(4000):
        trials.state = -1
        trials._draw(theta, rng)
        drawn.append((trials.state, trials.action))
    counts = {pair: drawn.count(pair) / len(drawn) for pair in set(drawn)}
    assert set(counts) == {(0, 1), (0, 2), (1, 0), (1, 2)}
    assert counts[(0, 1)] == pytest.approx(3 / 8, abs=0.03) and counts[(1, 0)] == pytest.approx(1 / 8, abs=0.03)


def test_a_trial_pose_the_robot_holds_is_left_to_the_actor():
    """allowed masks the trial's pose: the actor's own draw is taken instead."""
    learner = make_learner("modelac", 1, 3, alpha=1e-12, theta=np.array([[20.0, 0.0, 0.0]]), flip_trials=8)
    rng = np.random.default_rng(0)
    steps_on(learner, TwoPacesOf3(), 8, rng)
    learner.act(0, rng)  # the trial's first step draws its pair
    trial_pose = trials_of(learner).action
    allowed = np.ones(3, dtype=bool)
    allowed[trial_pose] = False
    assert learner.act(0, rng, allowed) == 0  # the actor's choice where the trial's pose is held
    allowed[:] = True
    assert learner.act(0, rng, allowed) == trial_pose


class TwoPacesOf3(TwoPaces):
    n_actions = 3

    def step(self, s, a, rng):
        return super().step(s, min(a, 1), rng)


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_flip_trials_resume_exactly(method):
    b = assert_resumes_exactly(lambda: make_learner(method, 6, 3, alpha=0.05, flip_trials=12), SparseWorld(6, 3, seed=2), 505, seed=5)
    assert trials_of(b).trials > 0 and trials_of(b).t == 1010


def test_flip_trials_grow_with_the_representation():
    learner = make_learner("modelac", 2, 2, flip_trials=8)
    learner.grow(5)
    assert trials_of(learner).rejected.shape == (5, 2) and trials_of(learner).last_visits.shape == (5,)
    with pytest.raises(ValueError, match="flip_trials"):
        make_learner("ac", 2, 2, flip_trials=3)


def test_trials_begin_once_the_actor_has_had_its_robot_time():
    """after_s 0.95 with 0.1 s steps: the first 10 steps are the actor's alone; the 11th opens the
    first normal segment (8 steps), and the 19th step is the first trial step."""
    learner = make_learner("modelac", 1, 2, alpha=1e-12, theta=np.array([[20.0, 0.0]]), flip_trials=8, flip_trials_after_s=0.95)
    rng = np.random.default_rng(0)
    assert steps_on(learner, TwoPaces(), 18, rng) == [0] * 18
    assert trials_of(learner).t == 8 and trials_of(learner).baseline == pytest.approx(20.0)
    assert steps_on(learner, TwoPaces(), 1, rng) == [1]


@pytest.mark.parametrize("method", ["modelac", "ac"])
def test_polish_freezes_the_actor_and_acts_greedily_once_the_trials_begin(method):
    """theta prefers pose 0 only slightly (a sampled actor would take pose 1 about 45% of the
    time): with polish, from after_s on every normal step takes pose 0, the actor's parameters and
    V change only by the swap, and the model still learns from every step."""
    learner = make_learner(method, 1, 2, alpha=0.05, theta=np.array([[0.2, 0.0]]), flip_trials=8, flip_trials_after_s=0.45,
                           flip_trials_polish=True)
    rng = np.random.default_rng(3)
    taken = 0
    while not trials_of(learner).started():  # the actor's own time: sampled and learning
        taken += len(steps_on(learner, TwoPaces(), 1, rng))
    theta, V = learner.actor.theta.copy(), learner.V.copy()
    assert theta[0, 0] > theta[0, 1] and theta[0, 0] != 0.2  # it learned, and still prefers pose 0
    assert steps_on(learner, TwoPaces(), 8, rng) == [0] * 8
    np.testing.assert_array_equal(learner.actor.theta, theta)
    np.testing.assert_array_equal(learner.V, V)
    assert steps_on(learner, TwoPaces(), 8, rng) == [1] * 8  # the trial, won: swapped
    np.testing.assert_array_equal(learner.actor.theta, theta[:, ::-1])
    assert steps_on(learner, TwoPaces(), 16, rng) == [0] * 8 + [1] * 8  # a lost trial, then greedy on the winner
    np.testing.assert_array_equal(learner.V, V)
    assert learner.model.visits().sum() == taken + 32


def test_bench_segments_scores_a_segment_as_the_trials_do():
    """bench/segments.py's segment_rates, on the steps of a run, gives the learner's own baseline."""
    segments = load_bench("segments")
    learner = make_learner("modelac", 6, 3, alpha=0.05, flip_trials=12)
    world, rng, s = SparseWorld(6, 3, seed=2), np.random.default_rng(1), 0
    rewards, durations = [], []
    for _ in range(48):  # segments N T T N
        a = learner.act(s, rng)
        s2, r, d = world.step(s, a, rng)
        d = 0.05 + 0.01 * a  # steps of unequal length
        learner.update(s, a, r, s2, d)
        rewards.append(r)
        durations.append(d)
        s = s2
    rates = segments.segment_rates(np.array(rewards), np.array(durations), 0, 12)
    assert rates.size == 4 and trials_of(learner).baseline == pytest.approx(rates[3], rel=1e-12)
