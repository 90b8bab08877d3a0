"""Discounting per second of robot time instead of per decision step (a semi-Markov learner)."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import METHODS, Variant, register, scalar_extension


@dataclass(frozen=True)
class GammaPerS:
    gamma_per_s: float = 0.0
    """Discount per second of robot time: a step of d s counts gamma_per_s ** d in the TD error,
    the critic and the traces, so the learner values travel per second (0: per step, with gamma)."""


class PerSecondDiscount:
    """A learner extension (core/learners.py): a step of d seconds is discounted by gamma_s ** d in
    place of gamma, and the critic's model discounts each pair by gamma_s ** its mean duration
    (pairs never tried: the mean of all steps). Stored as the learner's `gamma_per_s` entry."""

    def __init__(self, gamma_s: float):
        if not 0.0 < gamma_s < 1.0:
            raise ValueError(f"gamma_per_s must be in (0, 1), got {gamma_s}")
        self.gamma_s = float(gamma_s)

    def fresh(self) -> "PerSecondDiscount":
        return PerSecondDiscount(self.gamma_s)

    def discount(self, duration_s: float) -> float:
        return self.gamma_s ** duration_s

    def critic_gamma(self, learner):
        return self.gamma_s ** learner.step_durations()

    def state_dict(self) -> dict:
        return {"gamma_per_s": self.gamma_s}


def _check(config) -> None:
    checks.number("--gamma-per-s", config.gamma_per_s, low=0, below=1)


VARIANT = register(Variant(
    name="gamma-per-s", settings=GammaPerS, active=lambda c: bool(c.gamma_per_s), check=_check,
    summary="discount per second of robot time; 0.3 led on one shared representation, not on fresh data",
    notebook="Discounting per second, at a horizon that sees a gait cycle",
    **scalar_extension("gamma_per_s", PerSecondDiscount),
    methods=(*METHODS, "rnd-dp"), later={"gamma_per_s": 0.0}, demo={"gamma_per_s": 0.3}))
