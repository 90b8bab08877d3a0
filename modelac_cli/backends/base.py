"""The one small interface between the learning loop and a robot (DESIGN 2).

A backend offers `reset`, `observe`, `execute` (one target pose until an event) and `close`. The
learning code sees only observations, rewards and step outcomes; it never imports a backend: it
asks `backends/registry.py` for the robot a spec describes. This module imports no robot.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from modelac_cli.backends.spec import RobotSpec

REACHED, TOUCH, STALL, TIMEOUT, FALLEN = 0, 1, 2, 3, 4


@dataclass(frozen=True)
class StepResult:
    """The outcome of one decision step.

    obs: (J + 4,) observation after the step: joint angles in radians, then touch bits.
    reward: the learning signal of the step, in the spec's reward unit (mm by default): forward
        travel of the body (crawler: along its heading at the step's start, minus a turning penalty;
        real4leg: mean wheel travel minus the wheels' difference).
    progress: forward travel during the step along the heading the robot had at reset (mm), the
        measure every reported speed is made of (real4leg: the mean wheel travel).
    duration_s: robot time the step took, seconds.
    end_reason: REACHED, TOUCH, STALL, TIMEOUT or FALLEN (see spec.END_REASONS); FALLEN ends the
        episode: the decision loop resets the robot before the next step.
    body_pose: (7,) x, y, z in metres and quaternion x, y, z, w; NaN where the robot cannot know it.
    robot_time_s: robot time since reset at the end of the step, seconds.
    substeps: physics or control ticks the step took.
    start_pose: (7,) the body pose at the step's start, as body_pose; None where unknown.
    heading: the episode's heading state at the step's start (tasks.Heading: reset_yaw rad,
        net_turn rad); None where unknown. With the two poses it makes the step's reward for any
        task computable later from the log (pipeline/relabel.py).
    """

    obs: np.ndarray
    reward: float
    progress: float
    duration_s: float
    end_reason: int
    body_pose: np.ndarray
    robot_time_s: float
    substeps: int
    start_pose: np.ndarray | None = None
    heading: tuple[float, float] | None = None


class Robot(Protocol):
    spec: RobotSpec

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Put the robot in its start state; returns the observation (J + 4,)."""

    def observe(self) -> np.ndarray:
        """The current observation (J + 4,) without moving."""

    def body_pose(self) -> np.ndarray:
        """(7,) current body pose, NaN where unknown."""

    def execute(self, target_u: np.ndarray) -> StepResult:
        """Drive the joints toward target_u (J,) in joint coordinates until an event ends the step."""

    def close(self) -> None:
        """Stop the robot and release it (idempotent)."""


class RobotLifecycle:
    """What every backend does alike around `close()`: a context manager, and a refusal to act
    once closed. A backend sets `self._closed = False` once it is open and implements `close()`;
    until then it counts as closed."""

    _closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise RuntimeError(f"this {type(self).__name__} is closed")


class Probe(Protocol):
    """What a simulated robot can also tell (`modelac check-robot`): measurements no real robot of
    the paper's kind has. A backend offers these or none of them."""

    def foot_positions(self) -> np.ndarray:
        """(4, 3) foot positions (m) in the body's frame: x forward, y left, z up; FL, FR, BL, BR."""

    def foot_forces(self) -> np.ndarray:
        """(4,) normal force (N) of the ground on each foot, FL, FR, BL, BR."""

    def raw_touch(self) -> int:
        """The touch bitmask before debouncing (bit k = foot k)."""

    def base_contact_force(self) -> float:
        """Normal force (N) of the ground on the body's base link."""
