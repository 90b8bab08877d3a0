"""The actor steps on the TD error divided by its running RMS, so the reward's unit does not matter."""

from __future__ import annotations

import math
from dataclasses import dataclass

from modelac_cli import checks
from modelac_cli.lab import Variant, register, text

TD_SCALES = ("none", "rms")
"""The actor's step on the TD error as it is, or on its ratio to the running RMS."""


@dataclass(frozen=True)
class TdScale:
    td_scale: str = "none"
    """none: the actor steps on the TD error as it is; rms: on the TD error divided by its running
    RMS, so alpha counts typical errors and the reward's unit does not matter."""
    td_scale_rate: float = 0.01
    """Rate of the running mean square of the TD errors (td_scale rms)."""


class RmsScale:
    """A learner extension (core/learners.py): the actor steps on delta / sigma, sigma the running
    RMS of the TD errors (an exponential average of delta^2 with rate `rate`, bias-corrected as in
    Adam), so alpha is in units of "one typical TD error" and a run is invariant to the reward's
    unit; the critic keeps the raw TD errors. State: the mean square td_ms and its count td_n."""

    def __init__(self, rate: float = 0.01):
        if not 0.0 < rate <= 1.0:
            raise ValueError(f"td_scale_rate must be in (0, 1], got {rate}")
        self.rate = float(rate)
        self.td_ms, self.td_n = 0.0, 0  # running mean of delta^2 (uncorrected) and its count

    def fresh(self) -> "RmsScale":
        return RmsScale(self.rate)

    def scale(self, delta: float) -> float:
        """Fold delta into the running mean square and return sigma."""
        self.td_n += 1
        self.td_ms += self.rate * (delta * delta - self.td_ms)
        ms = self.td_ms / (1.0 - (1.0 - self.rate) ** self.td_n)
        return math.sqrt(ms) if ms > 0.0 else 1.0

    def state_dict(self) -> dict:
        return {"td_scale": "rms", "td_scale_rate": self.rate, "td_ms": self.td_ms, "td_n": self.td_n}

    def load(self, d) -> None:
        self.td_ms, self.td_n = float(d.get("td_ms", 0.0)), int(d.get("td_n", 0))


def _check(config) -> None:
    checks.choice("--td-scale", config.td_scale, TD_SCALES)
    checks.number("--td-scale-rate", config.td_scale_rate, above=0, high=1)


def _stored(d):
    if "td_scale" not in d or text(d["td_scale"]) == "none":  # files before it: the plain actor
        return None
    return RmsScale(float(d.get("td_scale_rate", 0.01)))


VARIANT = register(Variant(
    choices={"td_scale": TD_SCALES},
    name="td-scale", settings=TdScale, active=lambda c: c.td_scale != "none", check=_check,
    summary="a unit-free actor step (TD error over its running RMS); for a reward of another unit",
    notebook="The step size against the reward's scale",
    extension=lambda c: RmsScale(c.td_scale_rate) if c.td_scale == "rms" else None, stored_extension=_stored,
    demo={"td_scale": "rms"}))
