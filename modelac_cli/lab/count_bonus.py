"""A count bonus: the actor's TD error gets c / sqrt(N(s, a)) on top, so rare poses keep being tried."""

from __future__ import annotations

import math
from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register, scalar_extension


@dataclass(frozen=True)
class CountBonus:
    count_bonus: float = 0.0
    """Exploration bonus c (reward unit): the actor steps on the TD error plus c / sqrt(N(s, a)),
    N the pair's count so far (0: none)."""


class RarityBonus:
    """A learner extension (core/learners.py): the actor steps on delta + c / sqrt(n(s_t, a_t))
    (times the TD scale sigma, so the bonus is in the reward's unit), n the model's count of the
    pair including this step: a rarely tried pose is credited for being rare, so the actor keeps
    trying it until its count makes the bonus small (the critic sees real rewards)."""

    def __init__(self, c: float):
        if not c > 0.0:
            raise ValueError(f"count_bonus must be > 0, got {c}")
        self.c = float(c)

    def fresh(self) -> "RarityBonus":
        return RarityBonus(self.c)

    def actor_delta(self, learner, s: int, a: int, delta: float, sigma: float) -> float:
        return delta + sigma * self.c / math.sqrt(max(learner.model.count(s, a), 1.0))

    def state_dict(self) -> dict:
        return {"count_bonus": self.c}


def _check(config) -> None:
    checks.number("--count-bonus", config.count_bonus, low=0)


VARIANT = register(Variant(
    name="count-bonus", settings=CountBonus, active=lambda c: bool(c.count_bonus), check=_check,
    summary="an exploration bonus on rarely tried pairs; below the defaults",
    notebook="Where the runs stop: one decision in one state",
    **scalar_extension("count_bonus", RarityBonus),
    demo={"count_bonus": 20.0}))
