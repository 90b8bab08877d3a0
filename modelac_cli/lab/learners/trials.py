"""Flip trials: one-state experiments on the robot, judged by reward per second.

A learner on a fixed representation settles in whichever gait it meets first (docs/lab/notebook.md,
"Where the runs stop"): by the time one state's other choice could be worth more, the actor tries it once in
a hundred visits and the slow gait resumes at once, so its worth never shows. A flip trial tries
it for long enough to see. For the first `after_s` seconds of robot time the actor learns alone
and settles in a gait; from then on the learner's steps are cut into segments of `length`
decision steps, one normal segment and then `per_baseline` trials, over and over:

- in a normal segment the actor acts and learns as always; the segment's reward per second, over
  its steps after the first quarter (the gait settles in that quarter), is the baseline;
- in each trial segment, one state s (drawn in proportion to its visits in the normal
  segment) always gets one other pose a (drawn evenly among the poses not yet rejected in s,
  never the actor's first choice there), whenever the robot does not already hold a; everything
  else acts as the actor says. Only the model learns from those steps: the actor and its value
  estimate stay as they were, since the behaviour was not the actor's;
- at the trial's end, if its reward per second (same quarter left out) beats the baseline by more
  than `margin` of the baseline's size, the actor's preferences for a and for its first choice in
  s are swapped, so a becomes the first choice with the probability the old one had and the actor
  goes on learning from there, and the trial's rate is the baseline of the next trial; otherwise
  (s, a) is rejected until the next swap.

So trials are a hill climb over one-state changes of the policy, scored on the robot itself,
beside the actor's own gradient steps. With `polish`, the actor stops learning when the trials
begin and acts greedily from then on, in normal segments and trials alike (the state on trial
excepted): baseline and trial then compare two deterministic tables, which the sampled policy's
own variety no longer blurs, and the trials polish the table the actor learned. Everything here
is plain numbers and numpy arrays in the learner's state dict: resume and replay repeat a run
exactly.

`TrialsExtension` makes them a learner extension (core/learners.py) of an actor-critic.

Measured on the crawler (docs/lab/notebook.md#21-flip-trials-a-hill-climb-on-the-robot-defeated-by-the-tables-many-limit-cycles), both forms end far below the plain actor:
one deterministic table has several limit cycles, a trial throws the robot from one into
another, and a segment's score says more about where it started than about the change tried.
"""

from __future__ import annotations

import numpy as np

BURN_FRACTION = 0.25
"""Share of each segment left out of its score: the gait changes at a segment's start."""
PER_BASELINE = 2
"""Trial segments after each normal one."""


class FlipTrials:
    """Segments of `length` steps, normal and trial in turn (see the module docstring)."""

    def __init__(self, n_states: int, n_actions: int, length: int, *, after_s: float = 0.0, per_baseline: int = PER_BASELINE,
                 margin: float = 0.1, polish: bool = False):
        if length < 4:
            raise ValueError(f"flip_trials (steps per segment) must be at least 4, got {length}")
        if not (margin >= 0.0 and after_s >= 0.0 and per_baseline >= 1):
            raise ValueError(f"need margin >= 0, after_s >= 0, per_baseline >= 1; got {margin}, {after_s}, {per_baseline}")
        self.length, self.margin = int(length), float(margin)
        self.after_s, self.per_baseline, self.polish = float(after_s), int(per_baseline), bool(polish)
        self.burn = int(BURN_FRACTION * self.length)
        self.robot_time = 0.0  # seconds of the steps recorded so far
        self.t = -1  # steps recorded since the trials began; -1 before they begin
        self.visits = np.zeros(n_states)  # visits of the normal segment under way
        self.last_visits = np.zeros(n_states)  # visits of the last finished normal segment
        self.rejected = np.zeros((n_states, n_actions), dtype=bool)
        self.score_r, self.score_d = 0.0, 0.0  # reward and robot time of the segment's scored steps
        self.baseline = np.nan  # reward per second of the last normal segment, or of the last winning trial
        self.state, self.action = -1, -1  # the pair on trial, -1 while none
        self.trials, self.swaps = 0, 0

    # -- the schedule -------------------------------------------------------------------------
    def started(self) -> bool:
        """Whether the step about to be taken comes after the actor's time alone."""
        return self.t >= 0 or self.robot_time >= self.after_s

    def in_trial(self) -> bool:
        """Whether the step about to be taken belongs to a trial segment."""
        return self.t >= 0 and (self.t // self.length) % (self.per_baseline + 1) != 0

    def forced(self, s: int, theta: np.ndarray, rng, allowed=None) -> int | None:
        """The trial's pose if state s is on trial now (and the robot does not hold it), else
        None. The pair is drawn (one uniform from rng) at the first step of a trial."""
        if not self.in_trial():
            return None
        if self.state < 0 and self.t % self.length == 0:
            self._draw(theta, rng)
        if s != self.state or (allowed is not None and not allowed[self.action]):
            return None
        return self.action

    def _draw(self, theta: np.ndarray, rng) -> None:
        weights = self._weights(theta)
        if not weights.any():  # every pair of the visited states rejected: start over
            self.rejected[self.last_visits > 0] = False
            weights = self._weights(theta)
        if not weights.any():
            return
        flat = np.cumsum(weights.ravel())
        k = int(np.searchsorted(flat, rng.random() * flat[-1], side="right"))
        self.state, self.action = divmod(min(k, flat.size - 1), theta.shape[1])

    def _weights(self, theta: np.ndarray) -> np.ndarray:
        """(S, A) chance of each pair: a state's share of the normal segment's visits, split
        evenly over its poses that are not its first choice and not rejected."""
        open_ = ~self.rejected
        open_[np.arange(theta.shape[0]), theta.argmax(axis=1)] = False
        n_open = open_.sum(axis=1)
        share = np.where(n_open > 0, self.last_visits / np.maximum(n_open, 1), 0.0)
        return np.where(open_, share[:, None], 0.0)

    # -- one step -----------------------------------------------------------------------------
    def record(self, s: int, reward: float, duration_s: float, actor) -> bool:
        """Count the step just taken in state s; at a segment's end set the baseline or judge
        the trial (swapping the actor's preferences in the trial's state when it won). Returns
        whether the actor and V are to learn nothing from the step: a trial step, or with
        polish any step once the trials began."""
        if self.t < 0:
            if self.robot_time < self.after_s:
                self.robot_time += duration_s
                return False
            self.t = 0  # the first step begun after after_s opens the first normal segment
        self.robot_time += duration_s
        trial = self.in_trial()
        pos = self.t % self.length
        if trial and pos == 0:
            actor.clear_traces()  # the trial's behaviour is not the actor's
        if not trial:
            self.visits[s] += 1
        if pos >= self.burn:
            self.score_r += reward
            self.score_d += duration_s
        self.t += 1
        if pos == self.length - 1:
            rate = self.score_r / self.score_d if self.score_d > 0 else np.nan
            self.score_r, self.score_d = 0.0, 0.0
            if trial:
                self._judge(rate, actor)
            else:
                self.baseline = rate
                self.last_visits, self.visits = self.visits, np.zeros_like(self.visits)
        return trial or self.polish

    def _judge(self, rate: float, actor) -> None:
        s, a = self.state, self.action
        self.state, self.action = -1, -1
        if s < 0 or not np.isfinite(rate) or not np.isfinite(self.baseline):
            return
        self.trials += 1
        if rate > self.baseline + self.margin * abs(self.baseline):
            first = int(actor.theta[s].argmax())
            row = actor.theta[s].copy()
            row[a], row[first] = row[first], row[a]
            actor.set_row(s, row)
            self.rejected[:] = False
            self.swaps += 1
            self.baseline = rate
        else:
            self.rejected[s, a] = True

    def grow(self, n_states: int) -> None:
        extra = int(n_states) - self.visits.size
        if extra > 0:
            self.visits = np.concatenate([self.visits, np.zeros(extra)])
            self.last_visits = np.concatenate([self.last_visits, np.zeros(extra)])
            self.rejected = np.vstack([self.rejected, np.zeros((extra, self.rejected.shape[1]), dtype=bool)])

    # -- state dict ---------------------------------------------------------------------------
    _SCALARS = ("t", "score_r", "score_d", "baseline", "state", "action", "trials", "swaps", "robot_time")

    def state_dict(self) -> dict:
        d = {f"trial_{k}": getattr(self, k) for k in self._SCALARS}
        d.update(trial_length=self.length, trial_margin=self.margin, trial_after_s=self.after_s, trial_polish=self.polish,
                 trial_per_baseline=self.per_baseline, trial_visits=self.visits.copy(),
                 trial_last_visits=self.last_visits.copy(), trial_rejected=self.rejected.copy())
        return d

    @classmethod
    def from_state_dict(cls, d: dict) -> "FlipTrials | None":
        """The trials of a state dict, or None when it has none (length 0 or an older file)."""
        if int(d.get("trial_length", 0)) == 0:
            return None
        rejected = np.array(d["trial_rejected"], dtype=bool)
        self = cls(rejected.shape[0], rejected.shape[1], int(d["trial_length"]), after_s=float(d["trial_after_s"]),
                   per_baseline=int(d["trial_per_baseline"]), margin=float(d["trial_margin"]), polish=bool(d["trial_polish"]))
        for k in ("t", "state", "action", "trials", "swaps"):
            setattr(self, k, int(d[f"trial_{k}"]))
        for k in ("score_r", "score_d", "baseline", "robot_time"):
            setattr(self, k, float(d[f"trial_{k}"]))
        self.visits = np.array(d["trial_visits"], dtype=np.float64)
        self.last_visits = np.array(d["trial_last_visits"], dtype=np.float64)
        self.rejected = rejected
        return self


class TrialsExtension:
    """Flip trials as a learner extension (core/learners.py): the trial's state gets the trial's
    pose (`act`; with polish, greedy once the trials began), every step is recorded after the model
    counted it and a trial step (with polish, any step once they began) teaches the actor and V
    nothing (`skip`), and the trials grow with the learner and live in its state dict (trial_*)."""

    def __init__(self, length: int, *, after_s: float = 0.0, polish: bool = False):
        if int(length) < 4:
            raise ValueError(f"flip_trials (steps per segment) must be at least 4, got {length}")
        self.length, self.after_s, self.polish = int(length), float(after_s), bool(polish)
        self.trials: FlipTrials | None = None

    def fresh(self) -> "TrialsExtension":
        return TrialsExtension(self.length, after_s=self.after_s, polish=self.polish)

    def bind(self, learner) -> None:
        self.trials = FlipTrials(learner.n_states, learner.n_actions, self.length, after_s=self.after_s, polish=self.polish)

    def act(self, learner, s: int, rng, allowed=None):
        forced = self.trials.forced(s, learner.actor.theta, rng, allowed)
        if forced is not None:
            return forced
        if self.trials.polish and self.trials.started():
            return learner.actor.greedy(s, allowed)
        return None

    def skip(self, learner, s: int, r: float, duration: float) -> bool:
        return self.trials.record(s, r, duration, learner.actor)

    def grow(self, n_states: int) -> None:
        self.trials.grow(n_states)

    def state_dict(self) -> dict:
        return self.trials.state_dict()

    def load(self, d) -> None:
        self.trials = FlipTrials.from_state_dict(d)
