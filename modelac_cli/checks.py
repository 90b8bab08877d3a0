"""Option checks shared by every command's config check, so that a new option gets the same rules:
a value of the right type, finite, inside its interval, one of its choices. Each check raises
`InputError` with one line naming the option ("--gamma must be in [0, 1), got 5.0").

Interval bounds: `low`/`high` are inclusive, `above`/`below` exclusive; omit a side to leave it open.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Iterable

from modelac_cli.errors import InputError

SEED_MAX = 2**32 - 1
"""Largest seed: every seed, plus the trial or episode offsets added to it, fits an int64 attribute
and every random generator of numpy and pybullet."""


def _interval(low, high, above, below) -> str:
    left = f"[{low:g}" if low is not None else f"({above:g}" if above is not None else "(-inf"
    right = f"{high:g}]" if high is not None else f"{below:g})" if below is not None else "inf)"
    return f"{left}, {right}"


def number(flag: str, value, *, low=None, high=None, above=None, below=None) -> float:
    """A finite real number inside the interval; returns it as a float."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise InputError(f"{flag} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise InputError(f"{flag} must be a finite number, got {value}")
    outside = (
        (low is not None and value < low)
        or (high is not None and value > high)
        or (above is not None and value <= above)
        or (below is not None and value >= below)
    )
    if outside:
        if above == 0 and low is high is below is None:
            raise InputError(f"{flag} must be positive, got {value:g}")
        if low == 0 and high is above is below is None:
            raise InputError(f"{flag} must be zero or positive, got {value:g}")
        raise InputError(f"{flag} must be in {_interval(low, high, above, below)}, got {value:g}")
    return float(value)


def integer(flag: str, value, *, low=None, high=None) -> int:
    """A whole number (not a bool, not a float) in [low, high]; returns it."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise InputError(f"{flag} must be a whole number, got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        if high is None:
            rule = {0: "zero or positive", 1: "positive"}.get(low, f"at least {low}")
            raise InputError(f"{flag} must be {rule}, got {value}")
        raise InputError(f"{flag} must be in [{low}, {high}], got {value}")
    return int(value)


def seed(value, flag: str = "--seed") -> int:
    return integer(flag, value, low=0, high=SEED_MAX)


def choice(flag: str, value, choices: Iterable[str]) -> str:
    choices = tuple(choices)
    if not isinstance(value, str) or value not in choices:
        raise InputError(f"{flag} must be one of {', '.join(choices)}, got {value!r}")
    return value


def text(flag: str, value) -> str:
    if not isinstance(value, str):
        raise InputError(f"{flag} must be a string, got {value!r}")
    return value
