"""An exploration floor: the behaviour mixes a share of uniform over the offered poses."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register, scalar_extension


@dataclass(frozen=True)
class ProbFloor:
    prob_floor: float = 0.0
    """Exploration floor f in [0, 1): act with (1 - f) softmax + f uniform over the offered poses
    (eligibility and critic use the mixture), so no pose is ever dropped (0: none)."""


class UniformFloor:
    """A learner extension (core/learners.py): the actor is built with `floor` f, so it acts with
    (1 - f) pi + f uniform over the offered actions, and its eligibility and the critic's policy
    are those of that mixture (core/actor.py): in every state every offered action keeps at least
    f / (number offered), however peaked theta gets. Snapshots keep theta; a stored policy is the
    softmax without the floor."""

    def __init__(self, floor: float):
        if not 0.0 < floor < 1.0:
            raise ValueError(f"prob_floor must be in (0, 1), got {floor}")
        self.floor = float(floor)

    def fresh(self) -> "UniformFloor":
        return UniformFloor(self.floor)

    def actor_options(self) -> dict:
        return {"floor": self.floor}

    def state_dict(self) -> dict:
        return {"prob_floor": self.floor}


def _check(config) -> None:
    checks.number("--prob-floor", config.prob_floor, low=0, below=1)


VARIANT = register(Variant(
    name="prob-floor", settings=ProbFloor, active=lambda c: bool(c.prob_floor), check=_check,
    summary="a floor of uniform exploration under the softmax; no run reached the fast gait with it",
    notebook="Where the runs stop: one decision in one state",
    **scalar_extension("prob_floor", UniformFloor),
    demo={"prob_floor": 0.1}))
