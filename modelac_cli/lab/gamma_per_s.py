"""Discounting per second of robot time instead of per decision step (a semi-Markov learner)."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class GammaPerS:
    gamma_per_s: float = 0.0
    """Discount per second of robot time: a step of d s counts gamma_per_s ** d in the TD error,
    the critic and the traces, so the learner values travel per second (0: per step, with gamma)."""


def _check(config) -> None:
    checks.number("--gamma-per-s", config.gamma_per_s, low=0, below=1)


VARIANT = register(Variant(
    name="gamma-per-s", settings=GammaPerS, active=lambda c: bool(c.gamma_per_s), check=_check,
    summary="discount per second of robot time; 0.3 led on one shared representation, not on fresh data",
    notebook="Discounting per second, at a horizon that sees a gait cycle",
    learner_keywords=lambda c: {"gamma_per_s": c.gamma_per_s},
    later={"gamma_per_s": 0.0}, demo={"gamma_per_s": 0.3}))
