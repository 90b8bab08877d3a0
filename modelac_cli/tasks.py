"""Tasks: a step's reward as a function of the body's motion (DESIGN 9, docs/guide/tasks.md).

A task is one function of what a step did to the body: its pose at the step's start and at its end
(x, y, z in metres, quaternion x, y, z, w), the step's duration (s), whether it fell, and the
episode's heading state (`Heading`: the heading at reset and the fading net turn). The simulator
computes each step's reward through it (backends/pybullet_robot.py), and any log that kept its
body poses can be scored again for another task without the robot (pipeline/relabel.py): the same
function, the same floats.

    forward     mm per step: travel along the heading robot.toml's [reward] frame names (the
                step's start heading, or the heading at reset), minus turn_penalty_mm_per_rad x
                |turn| and the net-turn penalty. Exactly the reward modelac always paid.
    backward    mm per step: the same with the direction reversed (travel against that heading),
                the same turn penalties.
    turn-left   mrad per step: the heading change, counter-clockwise (seen from above) positive,
                minus drift_penalty_mrad_per_mm x the body's horizontal translation in mm.
    turn-right  mrad per step: the same, clockwise positive.

A step that falls pays 0 in every task. Each task also has a progress measure, what its reported
speed is made of: forward and backward travel along (against) the heading at reset in mm, the turn
tasks their signed heading change in mrad, reported as a turn rate in deg/s.

This module imports only the standard library (it is read by `--help` and by the backends).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

FORWARD, BACKWARD, TURN_LEFT, TURN_RIGHT = "forward", "backward", "turn-left", "turn-right"
TASK_NAMES = (FORWARD, BACKWARD, TURN_LEFT, TURN_RIGHT)
"""Every task --task and robot.toml's [reward] task accept."""
DEFAULT_TASK = FORWARD

DEG_PER_MRAD = 180.0 / (1000.0 * math.pi)
"""Degrees in one milliradian (turn rates are reported in deg/s)."""


@dataclass(frozen=True)
class TaskInfo:
    """What a task pays and how its speed is reported.

    reward_unit: unit of its reward per step; speed_key: the summary key of its speed figure (the
    rate of its progress over robot time, in speed_unit); speed_name: that figure's name in words;
    speed_per_progress: speed_unit per (progress unit per second); short: the speed's name in a
    narrow progress bar."""

    name: str
    reward_unit: str
    progress_unit: str
    speed_name: str
    speed_unit: str
    speed_key: str
    speed_per_progress: float
    short: str
    description: str


TASKS = {
    FORWARD: TaskInfo(FORWARD, "mm", "mm", "forward speed", "mm/s", "forward_speed_mm_s", 1.0, "fwd",
                      "travel along the heading, minus the turn penalties"),
    BACKWARD: TaskInfo(BACKWARD, "mm", "mm", "backward speed", "mm/s", "backward_speed_mm_s", 1.0, "bwd",
                       "travel against the heading, minus the turn penalties"),
    TURN_LEFT: TaskInfo(TURN_LEFT, "mrad", "mrad", "left turn rate", "deg/s", "left_turn_rate_deg_s", DEG_PER_MRAD, "left",
                        "counter-clockwise heading change, minus the drift penalty"),
    TURN_RIGHT: TaskInfo(TURN_RIGHT, "mrad", "mrad", "right turn rate", "deg/s", "right_turn_rate_deg_s", DEG_PER_MRAD, "right",
                         "clockwise heading change, minus the drift penalty"),
}
"""Task name -> what it pays and how its speed is named."""


def task_info(name: str) -> TaskInfo:
    """The task called `name` (a name of TASK_NAMES; the caller has checked it)."""
    return TASKS[name]


def check_task(name, what: str = "--task") -> str:
    """`name` if it names a task, else one line (InputError) listing the tasks."""
    from modelac_cli.errors import InputError

    if name not in TASKS:
        raise InputError(f"{what} must be one of {', '.join(TASK_NAMES)}, got {name!r}")
    return name


def task_of(attrs) -> str:
    """The task a stored file's rewards were paid for (its `task` attribute); files from before
    tasks existed were paid for forward."""
    value = attrs.get("task", FORWARD) if attrs is not None else FORWARD
    return value.decode() if isinstance(value, bytes) else str(value)


class Heading(NamedTuple):
    """The episode's heading state at a step's start (both restart at reset).

    reset_yaw: the body's heading at reset, rad (frame "reset" measures travel along it);
    net_turn: the fading sum of the signed turns since reset, rad (the net-turn penalty's)."""

    reset_yaw: float
    net_turn: float


@dataclass(frozen=True)
class Rules:
    """The settings a task's reward uses, from robot.toml's [reward] (settings.RewardSettings).

    frame: "step" or "reset" (forward, backward); turn_penalty_mm_per_rad, net_turn_penalty_mm_per_rad,
    net_turn_window_s (s): forward's and backward's turn penalties; drift_penalty_mrad_per_mm: the
    turn tasks' price of a millimetre of translation."""

    frame: str = "step"
    turn_penalty_mm_per_rad: float = 0.0
    net_turn_penalty_mm_per_rad: float = 0.0
    net_turn_window_s: float = 1.0
    drift_penalty_mrad_per_mm: float = 0.0

    @classmethod
    def of(cls, reward) -> "Rules":
        """The rules of a [reward] table (RewardSettings) or anything with the same attributes."""
        return cls(reward.frame, reward.turn_penalty_mm_per_rad, reward.net_turn_penalty_mm_per_rad,
                   reward.net_turn_window_s, reward.drift_penalty_mrad_per_mm)


def yaw_of(quaternion) -> float:
    """Heading (rad) of a body orientation quaternion (x, y, z, w): its rotation about z."""
    x, y, z, w = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class Outcome(NamedTuple):
    """A step scored for a task: reward (the task's unit), progress (its progress unit), and the
    episode's heading state after the step."""

    reward: float
    progress: float
    heading: Heading


def score(task: str, rules: Rules, start, end, duration_s: float, fell: bool, heading: Heading) -> Outcome:
    """One step of `task`: start and end (7,) body poses (x, y, z m, quaternion x y z w), the
    step's duration (s), whether it fell, and the episode's heading state at its start.

    The heading change of the step is turn = remainder(yaw(end) - yaw(start), 2 pi), rad,
    counter-clockwise positive. The net turn fades by keep = exp(-duration / net_turn_window_s)
    and takes the step's turn: net' = keep net + turn (for every task: it is the body's motion).
    forward: r = 1000 (dx hx + dy hy) - turn_penalty |turn| - net_turn_penalty |net'| (1 - keep),
    (hx, hy) the unit heading at the step's start (frame "step") or at reset ("reset"); backward:
    the travel term with the opposite sign; turn-left: 1000 turn - drift_penalty 1000 |(dx, dy)|;
    turn-right: -1000 turn - the same drift cost. A fallen step pays 0 and progresses 0."""
    x0, y0 = start[0], start[1]
    dx, dy = end[0] - x0, end[1] - y0
    yaw0, yaw1 = yaw_of(start[3:7]), yaw_of(end[3:7])
    turn = math.remainder(yaw1 - yaw0, math.tau)
    keep = math.exp(-duration_s / rules.net_turn_window_s)
    net_turn = keep * heading.net_turn + turn
    after = Heading(heading.reset_yaw, net_turn)
    if fell:
        return Outcome(0.0, 0.0, after)
    if task == FORWARD or task == BACKWARD:
        hx, hy = math.cos(heading.reset_yaw), math.sin(heading.reset_yaw)
        progress = 1000.0 * (dx * hx + dy * hy)
        if rules.frame == "reset":
            travel = progress
        else:
            travel = 1000.0 * (dx * math.cos(yaw0) + dy * math.sin(yaw0))
        cost = rules.turn_penalty_mm_per_rad * abs(turn)
        if rules.net_turn_penalty_mm_per_rad:
            cost += rules.net_turn_penalty_mm_per_rad * abs(net_turn) * (1.0 - keep)
        if task == FORWARD:
            return Outcome(travel - cost, progress, after)
        return Outcome(-travel - cost, -progress, after)
    sign = 1.0 if task == TURN_LEFT else -1.0
    turned = sign * 1000.0 * turn
    drift = rules.drift_penalty_mrad_per_mm * 1000.0 * math.hypot(dx, dy)
    return Outcome(turned - drift, turned, after)


def wheel_score(task: str, rules: Rules, d_left_mm: float, d_right_mm: float, track_width_m: float) -> tuple[float, float]:
    """(reward, progress) of one step of `task` measured by two wheels on the body (real4leg,
    DESIGN 1): dL, dR the wheels' travel in mm, their mean m = (dL + dR) / 2 the travel, their
    difference the turn (dR - dL) / track, rad, counter-clockwise positive. forward:
    m - |dL - dR| (the paper's), progress m; backward: -m - |dL - dR|, progress -m; turn-left:
    1000 turn - drift_penalty |m| (mrad), progress 1000 turn; turn-right: the turn's sign flipped.
    No body pose: the wheels are the measure, and a log of them cannot be relabelled."""
    travel = 0.5 * (d_left_mm + d_right_mm)
    if task == FORWARD:
        return travel - abs(d_left_mm - d_right_mm), travel
    if task == BACKWARD:
        return -travel - abs(d_left_mm - d_right_mm), -travel
    turned = (1.0 if task == TURN_LEFT else -1.0) * (d_right_mm - d_left_mm) / track_width_m  # mrad: mm / m
    return turned - rules.drift_penalty_mrad_per_mm * abs(travel), turned
