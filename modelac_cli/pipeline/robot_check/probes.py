"""Measurements of a simulated robot for `modelac check-robot`: where the feet go when one joint
moves, how the start pose stands and what its feet carry, and what random poses do (falls, step
ends, touch flicker). Each returns plain numbers; pipeline/robot_check/check.py turns them into verdicts.

Every measurement starts from a reset seeded `seed`; the physics is deterministic, so the numbers
depend on the robot folder, the seed and the budgets only.
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from modelac_cli.backends.base import FALLEN, STALL, TIMEOUT, TOUCH, StepResult
from modelac_cli.backends.spec import N_TOUCH, RobotSpec
from modelac_cli.pipeline.controllers import RandomPolicy
from modelac_cli.pipeline.rollout import rollout

DIRECTION_STEPS = 3
"""Decision steps one joint target is held before the foot is measured (the step may end early, at a touch)."""
HOLD_STEPS_MAX = 400
"""Most decision steps the start pose is re-commanded while it is held."""


def tilt_deg(pose: np.ndarray) -> float:
    """Angle (deg) between the body's up axis and the world's, of a body pose (7,)."""
    x, y = pose[3], pose[4]
    return math.degrees(math.acos(max(-1.0, min(1.0, 1.0 - 2.0 * (x * x + y * y)))))


def foot_travel(robot, spec: RobotSpec, *, low: float, high: float, seed: int, tick=None) -> np.ndarray:
    """(J, 3) mm: how the foot of joint j's leg moves in the body's frame (x forward, y left, z up)
    when joint j alone goes from u = low to u = high, the other joints held at the start pose.
    Measured in the simulator from the foot link, one reset per joint; `tick()` after every step."""
    per_leg = spec.n_joints // N_TOUCH
    start = np.asarray(spec.physics.start_u, dtype=np.float64)
    travel = np.zeros((spec.n_joints, 3))
    for j in range(spec.n_joints):
        robot.reset(seed)
        ends = []
        for u in (low, high):
            target = start.copy()
            target[j] = u
            for _ in range(DIRECTION_STEPS):
                robot.execute(target)
                if tick is not None:
                    tick()
            ends.append(robot.foot_positions()[j // per_leg])
        travel[j] = 1000.0 * (ends[1] - ends[0])
    return travel


@dataclass
class Stance:
    """The start pose, right after reset and after `held_s` of commanding it again.

    height_m, tilt_deg: the base at reset; touching: (4,) touch bits at reset; end_*: the same at
    the end of the hold; forces_n: (4,) mean normal force on each foot over the hold's step ends;
    fallen: the hold ended in a fall (or the reset pose already counts as fallen), fallen_after_s
    its robot time; base_force_n: ground force on the base link at reset."""

    height_m: float
    tilt_deg: float
    touching: np.ndarray
    base_force_n: float
    end_height_m: float = 0.0
    end_tilt_deg: float = 0.0
    end_touching: np.ndarray = field(default_factory=lambda: np.zeros(N_TOUCH))
    forces_n: np.ndarray = field(default_factory=lambda: np.zeros(N_TOUCH))
    fallen: bool = False
    fallen_after_s: float = 0.0
    held_s: float = 0.0


def counts_as_fallen(spec: RobotSpec, pose: np.ndarray, base_force_n: float) -> bool:
    """The backend's fallen rule ([step] fallen_*) applied to a body pose and base contact force."""
    rules = spec.step
    return bool(pose[2] < rules.fallen_below_m or tilt_deg(pose) > rules.fallen_tilt_deg
                or (math.isfinite(rules.fallen_base_contact_n) and base_force_n > rules.fallen_base_contact_n))


def stance(robot, spec: RobotSpec, *, hold_s: float, seed: int, tick=None) -> Stance:
    """Reset, read the start pose, then command it again for `hold_s` of robot time."""
    obs = robot.reset(seed)
    pose = robot.body_pose()
    out = Stance(height_m=float(pose[2]), tilt_deg=tilt_deg(pose), touching=obs[-N_TOUCH:].copy(),
                 base_force_n=robot.base_contact_force())
    out.fallen = counts_as_fallen(spec, pose, out.base_force_n)
    start = np.asarray(spec.physics.start_u, dtype=np.float64)
    forces, t = [], 0.0
    for _ in range(HOLD_STEPS_MAX):
        if out.fallen or t >= hold_s:
            break
        result = robot.execute(start)
        t += result.duration_s
        forces.append(robot.foot_forces())
        if tick is not None:
            tick()
        if result.end_reason == FALLEN:
            out.fallen, out.fallen_after_s = True, t
        obs, pose = result.obs, result.body_pose
    out.forces_n = np.mean(forces, axis=0) if forces else robot.foot_forces()
    out.end_height_m, out.end_tilt_deg, out.end_touching, out.held_s = float(pose[2]), tilt_deg(pose), obs[-N_TOUCH:].copy(), t
    return out


class _Watch:
    """A controller wrapper over random poses: counts falls per pose, keeps the joint error of
    steps that timed out or stalled, and marks resets in the raw touch record."""

    def __init__(self, inner, spec: RobotSpec, raw: list):
        self.inner, self.raw = inner, raw
        self.targets_q = spec.u_to_angle(spec.poses.targets_u)
        self.n_joints = spec.n_joints
        self.commanded = Counter()
        self.falls = Counter()
        self.short_errors = []
        self.touch_substeps = []

    def act(self, obs, step):
        action = self.inner.act(obs, step)
        self.commanded[action] += 1
        return action

    def observe(self, obs, action, result: StepResult):
        if result.end_reason == FALLEN:
            self.falls[action] += 1
            self.raw.append(-1)  # the robot resets: raw touch runs end here
        elif result.end_reason in (TIMEOUT, STALL):
            self.short_errors.append(np.abs(result.obs[: self.n_joints] - self.targets_q[action]))
        elif result.end_reason == TOUCH:
            self.touch_substeps.append(result.substeps)


@dataclass
class RandomRun:
    """What `steps` uniform random poses did.

    end_reasons: counts by name; falls: per pose index; commanded: per pose index; speed_mm_s:
    forward speed; short_error_rad: (J,) mean |joint - target| over steps that timed out or
    stalled (NaN when none did); touch_substeps: substeps of every step that ended by touch;
    flicker: per foot, raw touch runs shorter than the debounce window (filtered out) and runs of
    one to two windows (got through, then flipped back), and the robot time they were counted over."""

    steps: int
    robot_time_s: float
    speed_mm_s: float
    end_reasons: dict
    falls: dict
    commanded: dict
    short_error_rad: np.ndarray
    touch_substeps: list
    flicker_filtered: np.ndarray
    flicker_escaped: np.ndarray
    raw_changes: np.ndarray


def touch_runs(raw: list[int], debounce: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per foot (4,): raw bit changes, runs shorter than `debounce` substeps between two changes
    (flickers the debounce hides) and runs of debounce..2*debounce-1 (flickers that got through).
    `raw`: one bitmask per substep, -1 where the robot was reset."""
    changes, filtered, escaped = np.zeros(N_TOUCH, int), np.zeros(N_TOUCH, int), np.zeros(N_TOUCH, int)
    segments, current = [], []
    for value in raw:
        if value < 0:
            segments.append(current)
            current = []
        else:
            current.append(value)
    segments.append(current)
    for seg in segments:
        if len(seg) < 2:
            continue
        bits = (np.asarray(seg)[:, None] >> np.arange(N_TOUCH)) & 1
        for k in range(N_TOUCH):
            flips = np.flatnonzero(np.diff(bits[:, k]))  # a change between substep i and i + 1
            changes[k] += len(flips)
            runs = np.diff(flips)  # lengths of the runs between two changes (interior runs only)
            filtered[k] += int(np.sum(runs < debounce))
            escaped[k] += int(np.sum((runs >= debounce) & (runs < 2 * debounce)))
    return changes, filtered, escaped


def random_run(robot, spec: RobotSpec, *, steps: int, seed: int, on_step=None) -> RandomRun:
    """`steps` uniform random poses from a reset seeded `seed` (a fall resets the robot), recording
    the raw touch bits of every substep."""
    raw: list[int] = []
    watch = _Watch(RandomPolicy(spec.poses.n_actions, np.random.default_rng(seed)), spec, raw)
    robot.on_substep = lambda: raw.append(robot.raw_touch())
    try:
        stats = rollout(robot, watch, steps, seed=seed, on_progress=on_step)
    finally:
        robot.on_substep = None
    changes, filtered, escaped = touch_runs(raw, spec.step.debounce_substeps)
    errors = np.mean(watch.short_errors, axis=0) if watch.short_errors else np.full(spec.n_joints, np.nan)
    return RandomRun(steps=steps, robot_time_s=stats.robot_time_s, speed_mm_s=stats.speed,
                     end_reasons=dict(stats.summary()["end_reasons"]), falls=dict(watch.falls), commanded=dict(watch.commanded),
                     short_error_rad=errors, touch_substeps=watch.touch_substeps,
                     flicker_filtered=filtered, flicker_escaped=escaped, raw_changes=changes)



