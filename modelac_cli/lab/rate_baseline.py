"""Time costs reward: the learner sees each reward minus rho x the step's duration."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class RateBaseline:
    rate_baseline: float = 0.0
    """Time costs reward: the learner sees each reward minus rho x the step's duration, rho the
    reward per second so far (a running average forgetting this fraction per step, never below 0),
    so a per-step learner maximises speed (0: off)."""


def _check(config) -> None:
    checks.number("--rate-baseline", config.rate_baseline, low=0, below=1)


VARIANT = register(Variant(
    name="rate-baseline", settings=RateBaseline, active=lambda c: bool(c.rate_baseline), check=_check,
    summary="reward minus the running reward rate times the step's duration; level on fresh data",
    notebook="Time costs reward: the rate baseline",
    learner_keywords=lambda c: {"rate_baseline": c.rate_baseline},
    later={"rate_baseline": 0.0}, demo={"rate_baseline": 0.01}))
