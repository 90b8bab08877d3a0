"""A population: modelac improves several policies at once from the shared model, taking turns."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.lab import Variant, refuse_idle, register

SHARES = ("is", "own")
"""What the policies learn from: every step importance-weighted, or their own turns."""


@dataclass(frozen=True)
class Population:
    policies: int = 1
    """Method modelac: improve this many policies at once from the shared model (importance-
    weighted actor updates), taking turns on the robot, and keep the best-scored one (1: one)."""
    segment_steps: int = 300
    """Decision steps each policy of a population acts before the next one takes over."""
    share: str = "is"
    """What the policies learn from: every step, importance-weighted (is), or only their own turns
    (own: independent searches sharing the model)."""
    cull_after: float = 0.0
    """With policies: after this many robot-minutes keep the best-scored policy for good; it alone
    acts and learns for the rest of the run (0: the policies take turns to the end)."""


def _check(config) -> None:
    checks.choice("--share", config.share, SHARES)
    if config.policies < 1 or config.segment_steps < 1:
        raise InputError("--policies and --segment-steps must be at least 1")
    if config.policies > 1 and config.method != "modelac":
        raise InputError("--policies above 1 needs --method modelac (every policy's critic comes from the shared model)")
    checks.number("--cull-after", config.cull_after, low=0)
    if config.cull_after and config.policies < 2:
        raise InputError("--cull-after chooses among several policies: it needs --policies 2 or more")
    if config.policies <= 1:
        refuse_idle(config, Population, ("segment_steps", "share"), "--policies above 1")


def _composite(config):
    if config.method != "modelac" or config.policies <= 1:
        return None
    from functools import partial

    from modelac_cli.lab.learners.population import ModelACPopulation

    return partial(ModelACPopulation.build, policies=config.policies, segment_steps=config.segment_steps, share=config.share,
                   cull_after_s=60.0 * config.cull_after)


def _stored(d):
    if int(d.get("policies", 1)) <= 1:
        return None
    from modelac_cli.lab.learners.population import ModelACPopulation

    return ModelACPopulation.from_state_dict


VARIANT = register(Variant(
    choices={"share": SHARES},
    name="population", settings=Population, active=lambda c: c.policies > 1, check=_check,
    summary="several policies from one model taking turns (the paper's remedy); below one policy",
    notebook="Where the runs stop: one decision in one state",
    composite=_composite, stored_composite=_stored, with_prev_pose_bias=False, later={"cull_after": 0.0},
    demo={"method": "modelac", "policies": 2, "segment_steps": 5}))
