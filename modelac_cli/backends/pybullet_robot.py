"""A simulated legged robot (DESIGN 2) behind the `Robot` protocol: any URDF robot whose robot.toml
has `backend = "pybullet"`, the crawler among them.

One `PybulletRobot` owns one `PybulletWorld` (backends/pybullet_world.py), and with it one physics
client; everything it knows about the robot comes from the spec's typed settings ([physics] and
[step], backends/settings.py).

A decision step (`execute`) sets the joints' position-control targets once, then substeps until
one of the end rules of backends/step_end.py fires, counted in substeps:
    0 REACHED  every joint is within `tolerance_rad` of its target (but not before `min_substeps`),
    1 TOUCH    the debounced touch vector changed (a new raw vector held `debounce_substeps` substeps),
    2 STALL    not at target and every joint slower than `stall_velocity` for `stall_substeps`,
    3 TIMEOUT  `timeout_s` of robot time passed.
The checks run in that order after every substep. A step that leaves the body tilted more than
`fallen_tilt_deg` from upright, its base below `fallen_below_m` (through the floor, which the
solver lets a fast gait do now and then), or (when `fallen_base_contact_n` is set) the base pressed
on the ground harder than that, ends as 4 FALLEN, with reward and progress 0. Per substep
the loop makes exactly three pybullet calls: stepSimulation, one getJointStates and one
getContactPoints(robot, plane).

Self-target rule (DESIGN 7): commanding the pose the robot already holds does not end the step at
once; REACHED needs at least `min_substeps` substeps, so standing still costs robot time like any
other step. See docs/decisions-crawler.md.

The seed changes nothing in the physics: the start state is the same for every seed (determinism
without perturbation). It is accepted for the protocol's sake and kept as `self.seed`.
"""

from __future__ import annotations

import math
import time

import numpy as np

from modelac_cli.backends.base import FALLEN, RobotLifecycle, StepResult
from modelac_cli.backends.pybullet_world import PybulletWorld
from modelac_cli.backends.spec import N_TOUCH, RobotSpec
from modelac_cli.backends.step_end import StepEnd
from modelac_cli.errors import InputError
from modelac_cli.tasks import Heading, Rules, score, yaw_of


def build(spec: RobotSpec, *, seed: int = 0, gui: bool = False, port: str | None = None) -> PybulletRobot:
    """The registry's way in (backends/registry.py): a simulated robot; a serial port makes no sense."""
    if port:
        raise InputError(f"--port is for serial robots; robot {spec.name!r} is simulated")
    return PybulletRobot(spec, seed=seed, gui=gui)


class PybulletRobot(RobotLifecycle):
    """A simulated robot. Observation (J + 4,): joint angles in rad, then touch bits FL, FR, BL, BR.

    Reward: the robot's task (spec.task) scored on the body base's pose at the step's start and
    end (tasks.score, the one definition logs are relabelled with): for forward, mm of travel
    along the heading it had at the step's start (spec.reward.frame "step") or at reset ("reset"),
    minus spec.reward.turn_penalty_mm_per_rad times the step's absolute change of heading, minus
    the net-turn penalty. Progress: the task's measure of reported speeds (forward: mm along the
    reset heading; tasks.py).
    `deterministic`: the same resets and commands reproduce the same observations bit for bit, so
    `train --resume` can bring a fresh robot back to a logged state by re-executing its actions.
    """

    deterministic = True

    def __init__(self, spec: RobotSpec, *, seed: int = 0, gui: bool = False):
        if spec.physics is None or spec.folder is None:
            raise InputError(f"robot {spec.name!r} is not a pybullet robot with a folder")
        self.spec = spec
        self.seed = seed
        self._gui = gui
        step = spec.step
        self._dt = spec.physics.time_step_s
        self._timeout_substeps = max(1, int(round(step.timeout_s / self._dt)))
        self._fallen_up_z = math.cos(math.radians(step.fallen_tilt_deg))
        self._start_q = spec.u_to_angle(np.asarray(spec.physics.start_u, dtype=np.float64))
        self._base_contact_counts = math.isfinite(step.fallen_base_contact_n)
        self._rules = Rules.of(spec.reward)

        self.on_substep = None
        """Optional callable of no arguments, called after every physics substep of `execute`
        (a video recorder takes its frames there); None costs one comparison per substep."""
        self.world = PybulletWorld(spec.physics, spec.joint_names, spec.folder, gui=gui)
        self._closed = False
        self.reset(seed)

    @property
    def substep_s(self) -> float:
        """Robot time of one physics substep, seconds."""
        return self._dt

    def _obs(self) -> np.ndarray:
        bits = [(self._touch >> k) & 1 for k in range(N_TOUCH)]
        return np.array([*self._q, *bits], dtype=np.float64)

    # -------------------------------------------------------------- protocol

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Episode restart: a fresh world, the robot at the origin heading +x, settled in the start pose.

        Returns the observation (J + 4,). Robot time restarts at 0 (settling is not counted)."""
        if seed is not None:
            self.seed = seed
        self._check_open()
        world = self.world
        world.build(self._start_q)
        self._touch = world.touch()
        self._q = [s[0] for s in world.joint_states()]
        self._time_s = 0.0
        self._heading = Heading(yaw_of(world.base_pose()[1]), 0.0)  # the task's episode state (tasks.score)
        return self._obs()

    def observe(self) -> np.ndarray:
        self._check_open()
        self._q = [s[0] for s in self.world.joint_states()]
        return self._obs()

    def body_pose(self) -> np.ndarray:
        self._check_open()
        pos, orn = self.world.base_pose()
        return np.array([*pos, *orn], dtype=np.float64)

    def execute(self, target_u: np.ndarray) -> StepResult:
        """Drive the joints toward target_u (J,) in joint coordinates until an event ends the step.

        reward: mm of body-base travel along the reset heading during the step."""
        self._check_open()
        world, rules = self.world, self.spec.step
        q_target = self.spec.u_to_angle(np.clip(np.asarray(target_u, dtype=np.float64), 0.0, 1.0))
        qt = [float(q) for q in q_target]
        start_pos, start_orn = world.base_pose()
        world.command(q_target)

        substep, joint_states, read_touch = world.substep, world.joint_states, world.touch
        tol, vstall = rules.tolerance_rad, rules.stall_velocity
        end = StepEnd(self._touch, min_elapsed=rules.min_substeps, debounce=rules.debounce_substeps,
                      stall_after=rules.stall_substeps, timeout_after=self._timeout_substeps)
        update = end.update
        n = 0
        pace = self._gui
        hook = self.on_substep
        while True:
            substep()
            n += 1
            if hook is not None:
                hook()
            states = joint_states()
            raw = read_touch()
            at_target = True
            for s, q in zip(states, qt):
                if abs(s[0] - q) > tol:
                    at_target = False
                    break
            moving = False
            if not at_target:
                for s in states:
                    if abs(s[1]) > vstall:
                        moving = True
                        break
            if pace:
                time.sleep(self._dt)
            reason = update(n, 1, at_target, moving, raw)
            if reason is not None:
                break
        self._touch = end.touch
        self._q = [s[0] for s in states]
        pos, orn = world.base_pose()
        duration = n * self._dt
        x, y = orn[0], orn[1]
        fell = (pos[2] < rules.fallen_below_m or 1.0 - 2.0 * (x * x + y * y) < self._fallen_up_z
                or (self._base_contact_counts and world.base_contact_force() > rules.fallen_base_contact_n))
        if fell:
            reason = FALLEN
        start_pose = (*start_pos, *start_orn)
        end_pose = (*pos, *orn)
        heading = self._heading
        reward, progress, self._heading = score(self.spec.task, self._rules, start_pose, end_pose, duration, fell, heading)
        self._time_s += duration
        return StepResult(
            obs=self._obs(),
            reward=reward,
            progress=progress,
            duration_s=duration,
            end_reason=reason,
            body_pose=np.array(end_pose, dtype=np.float64),
            robot_time_s=self._time_s,
            substeps=n,
            start_pose=np.array(start_pose, dtype=np.float64),
            heading=heading,
        )

    # ------------------------------------------------- probes (check-robot)

    def foot_positions(self) -> np.ndarray:
        """(4, 3) foot link positions (m) in the body's frame (x forward, y left, z up), FL, FR, BL, BR."""
        self._check_open()
        return self.world.foot_positions()

    def foot_forces(self) -> np.ndarray:
        """(4,) normal force (N) of the ground on each foot now, FL, FR, BL, BR."""
        self._check_open()
        return np.array(self.world.foot_forces(), dtype=np.float64)

    def raw_touch(self) -> int:
        """The touch bitmask of this substep before debouncing (bit k = foot k)."""
        self._check_open()
        return self.world.touch()

    def base_contact_force(self) -> float:
        """Normal force (N) of the ground on the base link now."""
        self._check_open()
        return self.world.base_contact_force()

    def frame(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB picture (height, width, 3) uint8 from a camera following the body (backends/camera.py)."""
        self._check_open()
        return self.world.frame(width, height)

    def close(self) -> None:
        """Release the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            self.world.close()

    def __del__(self) -> None:
        if getattr(self, "_closed", True) is False:
            try:
                self.close()
            except Exception:  # interpreter shutdown: pybullet may already be gone
                pass
