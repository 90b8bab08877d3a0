"""When a decision step ends: the rules every backend applies, in one place (DESIGN 2, DESIGN 7).

A backend sets its joint targets once, then reads its robot tick by tick (a physics substep, a
state poll) and gives each reading to `StepEnd.update`, which answers with the end reason or None
(go on). The rules, checked in this order on every reading:

    0 REACHED  every joint within tolerance of its target, once `min_elapsed` has passed;
    1 TOUCH    the debounced touch vector changed: a new raw vector held `debounce` readings;
    2 STALL    not at target and no joint moving for `stall_after`;
    3 TIMEOUT  `timeout_after` has passed.

Time is counted in the backend's own unit (substeps on the simulator, microseconds of the firmware
clock on the serial robot): `elapsed` and `dt` of each reading, and the three limits, share it.
"""

from __future__ import annotations

from modelac_cli.backends.base import REACHED, STALL, TIMEOUT, TOUCH


def debounce_touch(raw: int, touch: int, candidate: int, held: int) -> tuple[int, int]:
    """One reading of the touch debounce: returns the new (candidate, held).

    `touch` is the debounced vector the step started from, `candidate` a different raw vector
    seen `held` readings in a row. A reading equal to `touch` clears the count; a new vector
    restarts it at 1. The caller ends the step with TOUCH once `held` reaches its debounce
    length (substeps on the crawler, polls on real4leg)."""
    if raw == touch:
        return candidate, 0
    if raw == candidate:
        return candidate, held + 1
    return raw, 1


class StepEnd:
    """The end rules of one decision step that started with the debounced touch vector `touch`.

    use_touch False: touch changes never end the step (the serial robot's reset); `touch` then
    stays what it was."""

    def __init__(self, touch: int, *, min_elapsed: float, debounce: int, stall_after: float, timeout_after: float,
                 use_touch: bool = True):
        self.touch = touch
        self._candidate, self._held = touch, 0
        self._still = 0
        self._min, self._debounce, self._stall, self._timeout = min_elapsed, debounce, stall_after, timeout_after
        self._use_touch = use_touch

    def update(self, elapsed: float, dt: float, at_target: bool, moving: bool, raw_touch: int) -> int | None:
        """One reading: time since the step started and since the last reading, whether every joint
        is at its target, whether any joint moves faster than the stall speed, the raw touch bits.

        Returns REACHED, TOUCH, STALL or TIMEOUT when the step ends, else None; on TOUCH `touch`
        is the new debounced vector."""
        self._candidate, self._held = debounce_touch(raw_touch, self.touch, self._candidate, self._held)
        self._still = 0 if at_target or moving else self._still + dt
        if at_target and elapsed >= self._min:
            return REACHED
        if self._use_touch and self._held >= self._debounce:
            self.touch, self._held = self._candidate, 0
            return TOUCH
        if self._still >= self._stall:
            return STALL
        if elapsed >= self._timeout:
            return TIMEOUT
        return None
