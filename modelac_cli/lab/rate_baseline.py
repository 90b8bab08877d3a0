"""Time costs reward: the learner sees each reward minus rho x the step's duration.

rho is the reward per second achieved so far: a running average sum(r) / sum(d) over the steps,
each sum decayed by (1 - eta) per step (about 1 / eta steps of memory), taken before the step, and
0 while it is negative or nothing has been counted. A step then pays only for what it earns beyond
what its time would earn at the current pace, so even a learner that discounts per step maximises
reward per second (at the fixed point rho is the policy's own rate: Dinkelbach's method for ratio
objectives); the critic's model subtracts rho times each pair's mean duration. RunningRate below is
the learner extension (core/learners.py) that does it.
"""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register, scalar_extension


@dataclass(frozen=True)
class RateBaseline:
    rate_baseline: float = 0.0
    """Time costs reward: the learner sees each reward minus rho x the step's duration, rho the
    reward per second so far (a running average forgetting this fraction per step, never below 0),
    so a per-step learner maximises speed (0: off)."""


class RunningRate:
    """The time cost of a learner: rho, the decayed reward per second of the steps so far.

    A learner extension (core/learners.py): the TD error's reward is r - rho d, rho before this
    step, d the step's duration (then the step goes into rho), and the critic's rewards are offset
    by -rho x each pair's mean duration (untried pairs: the mean of all steps). eta: the fraction
    of each sum forgotten per step, in (0, 1). State: the decayed sums of reward (the robot's
    reward unit) and duration (s), stored in the learner's state dict as rate_r and rate_t beside
    rate_baseline = eta, the names runs stored before the lab existed use."""

    def __init__(self, eta: float):
        if not 0.0 < eta < 1.0:
            raise ValueError(f"rate_baseline must be in (0, 1), got {eta}")
        self.eta = float(eta)
        self.rate_r, self.rate_t = 0.0, 0.0

    def fresh(self) -> "RunningRate":
        return RunningRate(self.eta)

    def rate(self) -> float:
        if self.rate_t <= 0.0:
            return 0.0
        return max(0.0, self.rate_r / self.rate_t)

    def track(self, r: float, duration: float) -> None:
        keep = 1.0 - self.eta
        self.rate_r = keep * self.rate_r + r
        self.rate_t = keep * self.rate_t + duration

    def td_reward(self, r: float, duration: float) -> float:
        rho = self.rate()
        self.track(r, duration)
        return r - rho * duration

    def reward_offset(self, learner):
        return -self.rate() * learner.step_durations()

    def state_dict(self) -> dict:
        return {"rate_baseline": self.eta, "rate_r": self.rate_r, "rate_t": self.rate_t}

    def load(self, d) -> None:
        self.rate_r, self.rate_t = float(d.get("rate_r", 0.0)), float(d.get("rate_t", 0.0))


def _check(config) -> None:
    checks.number("--rate-baseline", config.rate_baseline, low=0, below=1)


VARIANT = register(Variant(
    name="rate-baseline", settings=RateBaseline, active=lambda c: bool(c.rate_baseline), check=_check,
    summary="reward minus the running reward rate times the step's duration; level on fresh data",
    notebook="Time costs reward: the rate baseline",
    **scalar_extension("rate_baseline", RunningRate),
    later={"rate_baseline": 0.0}, demo={"rate_baseline": 0.01}))
