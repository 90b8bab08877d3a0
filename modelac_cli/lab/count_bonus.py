"""A count bonus: the actor's TD error gets c / sqrt(N(s, a)) on top, so rare poses keep being tried."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class CountBonus:
    count_bonus: float = 0.0
    """Exploration bonus c (reward unit): the actor steps on the TD error plus c / sqrt(N(s, a)),
    N the pair's count so far (0: none)."""


def _check(config) -> None:
    checks.number("--count-bonus", config.count_bonus, low=0)


VARIANT = register(Variant(
    name="count-bonus", settings=CountBonus, active=lambda c: bool(c.count_bonus), check=_check,
    summary="an exploration bonus on rarely tried pairs; below the defaults",
    notebook="Where the runs stop: one decision in one state",
    learner_keywords=lambda c: {"count_bonus": c.count_bonus}, demo={"count_bonus": 20.0}))
