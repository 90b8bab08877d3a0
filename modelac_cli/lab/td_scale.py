"""The actor steps on the TD error divided by its running RMS, so the reward's unit does not matter."""

from __future__ import annotations

from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register

TD_SCALES = ("none", "rms")
"""The actor's step on the TD error as it is, or on its ratio to the running RMS (core's TD_SCALES)."""


@dataclass(frozen=True)
class TdScale:
    td_scale: str = "none"
    """none: the actor steps on the TD error as it is; rms: on the TD error divided by its running
    RMS, so alpha counts typical errors and the reward's unit does not matter."""
    td_scale_rate: float = 0.01
    """Rate of the running mean square of the TD errors (td_scale rms)."""


def _check(config) -> None:
    checks.choice("--td-scale", config.td_scale, TD_SCALES)
    checks.number("--td-scale-rate", config.td_scale_rate, above=0, high=1)


VARIANT = register(Variant(
    choices={"td_scale": TD_SCALES},
    name="td-scale", settings=TdScale, active=lambda c: c.td_scale != "none", check=_check,
    summary="a unit-free actor step (TD error over its running RMS); for a reward of another unit",
    notebook="The step size against the reward's scale",
    learner_keywords=lambda c: {"td_scale": c.td_scale, "td_scale_rate": c.td_scale_rate},
    demo={"td_scale": "rms"}))
