"""An entropy bonus: each step pulls the visited state's policy toward uniform."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register


@dataclass(frozen=True)
class Entropy:
    entropy: float = 0.0
    """Entropy bonus: each step pulls the visited state's policy toward uniform by alpha times this
    times the entropy gradient (0: none)."""


def _check(config) -> None:
    checks.number("--entropy", config.entropy, low=0)


VARIANT = register(Variant(
    name="entropy", settings=Entropy, active=lambda c: bool(c.entropy), check=_check,
    summary="an entropy pull toward uniform; narrower spread, no run reached the fast gait",
    notebook="Where the runs stop: one decision in one state",
    learner_keywords=lambda c: {"entropy": c.entropy}, with_prev_pose_bias=False, demo={"entropy": 3.0}))
