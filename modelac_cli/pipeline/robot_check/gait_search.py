"""Open-loop gaits: the cycles of a pose set and how fast (and how straight) each one walks.

A cycle is a sequence of pose indices repeated from the reset posture. Cycles that command the pose
just held (a repeat, also across the wrap-around) are left out, and so are rotations of the same
cycle (kept once, smallest rotation first) and repetitions of a shorter one (6,7,6,7 is 6,7): 28
cycles of 2 poses, 112 of 3 and 588 of 4 for 8 poses. `run_cycle` walks one of them on a robot
from a fresh reset, so its numbers depend on the cycle, the step count and the seed only (the
same on a reused robot as on a new one). Used by `modelac check-robot` (its gait screen) and by
bench/best_gait.py (the exhaustive search that writes best_gait.json).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from modelac_cli.backends.base import FALLEN, Robot, StepResult
from modelac_cli.pipeline.controllers import CyclePolicy
from modelac_cli.pipeline.rollout import rollout


def canonical(cycle: tuple[int, ...]) -> tuple[int, ...]:
    """The smallest rotation of the cycle."""
    return min(cycle[i:] + cycle[:i] for i in range(len(cycle)))


def is_primitive(cycle: tuple[int, ...]) -> bool:
    """Not a repetition of a shorter cycle."""
    n = len(cycle)
    return not any(n % d == 0 and cycle == cycle[:d] * (n // d) for d in range(1, n))


def cycles(n_poses: int, max_length: int, min_length: int = 2) -> list[tuple[int, ...]]:
    """Every cycle of min_length..max_length poses without a repeated consecutive pose, one per
    rotation, shortest first, then in lexicographic order."""
    found = set()
    for length in range(min_length, max_length + 1):
        for c in itertools.product(range(n_poses), repeat=length):
            if any(c[i] == c[(i + 1) % length] for i in range(length)) or not is_primitive(c):
                continue
            found.add(canonical(c))
    return sorted(found, key=lambda c: (len(c), c))


def yaw_of_pose(pose: np.ndarray) -> float:
    """Heading (rad) of a body pose (7,): x, y, z, then the quaternion x, y, z, w."""
    x, y, z, w = pose[3:7]
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class _Track:
    """A controller wrapper that sums the body's turning and its path over the steps it drives."""

    def __init__(self, inner, robot: Robot):
        self.inner, self.robot = inner, robot
        self.turn_rad = 0.0
        self.path_m = 0.0
        self.falls = 0
        self._before = None

    def act(self, obs, step):
        self._before = self.robot.body_pose()
        return self.inner.act(obs, step)

    def observe(self, obs, action, result: StepResult):
        self.inner.observe(obs, action, result)
        before, after = self._before, result.body_pose
        if result.end_reason == FALLEN:
            self.falls += 1
        elif np.isfinite(before).all() and np.isfinite(after).all():
            self.turn_rad += math.remainder(yaw_of_pose(after) - yaw_of_pose(before), math.tau)
            self.path_m += float(np.hypot(*(after[:2] - before[:2])))


@dataclass(frozen=True)
class CycleRun:
    """One open-loop cycle walked from the reset posture.

    speed_mm_s: forward speed along the reset heading, mm per second of robot time;
    turn_deg_per_m: signed heading change (degrees, left positive) per metre of path walked;
    robot_time_s: the run's robot time; falls: steps that ended as fallen (each resets the robot).
    """

    cycle: tuple[int, ...]
    steps: int
    speed_mm_s: float
    robot_time_s: float
    turn_deg_per_m: float
    path_m: float
    falls: int

    def as_dict(self) -> dict:
        return {"cycle": ",".join(map(str, self.cycle)), "steps": self.steps, "speed_mm_s": round(self.speed_mm_s, 2),
                "robot_time_s": round(self.robot_time_s, 3), "turn_deg_per_m": round(self.turn_deg_per_m, 1),
                "path_m": round(self.path_m, 3), "falls": self.falls}


def run_cycle(robot: Robot, cycle: tuple[int, ...], steps: int, *, seed: int = 0) -> CycleRun:
    """Walk `cycle` for `steps` decision steps from a reset seeded `seed` (rollout's rules: a fall
    resets the robot and the cycle goes on)."""
    obs = robot.reset(seed)
    track = _Track(CyclePolicy(list(cycle)), robot)
    stats = rollout(robot, track, steps, seed=seed, obs=obs)
    turn = math.degrees(track.turn_rad) / track.path_m if track.path_m > 1e-3 else 0.0
    return CycleRun(tuple(cycle), steps, stats.speed, stats.robot_time_s, turn, track.path_m, track.falls)
