"""An exploration floor: the behaviour mixes a share of uniform over the offered poses."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class ProbFloor:
    prob_floor: float = 0.0
    """Exploration floor f in [0, 1): act with (1 - f) softmax + f uniform over the offered poses
    (eligibility and critic use the mixture), so no pose is ever dropped (0: none)."""


def _check(config) -> None:
    checks.number("--prob-floor", config.prob_floor, low=0, below=1)


VARIANT = register(Variant(
    name="prob-floor", settings=ProbFloor, active=lambda c: bool(c.prob_floor), check=_check,
    summary="a floor of uniform exploration under the softmax; no run reached the fast gait with it",
    notebook="Where the runs stop: one decision in one state",
    learner_keywords=lambda c: {"prob_floor": c.prob_floor}, demo={"prob_floor": 0.1}))
