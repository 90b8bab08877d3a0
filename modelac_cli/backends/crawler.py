"""The pybullet crawler (DESIGN 2): a four-legged, eight-joint robot behind the `Robot` protocol.

One `CrawlerRobot` owns one pybullet physics client (DIRECT, or GUI on request), so several robots in
one process never share a world: every pybullet call passes `physicsClientId`. Physics runs at a fixed
time step and is stepped by hand; the same calls give bit-identical observations.

A decision step (`execute`) sets the joints' position-control targets once, then substeps until
    0 REACHED  every joint is within `tolerance_rad` of its target (but not before `min_substeps`),
    1 TOUCH    the debounced touch vector changed (a new raw vector held `debounce_substeps` substeps),
    2 STALL    not at target and every joint slower than `stall_velocity` for `stall_substeps`,
    3 TIMEOUT  `timeout_s` of robot time passed.
The checks run in that order after every substep. A step that leaves the body tilted more than
`fallen_tilt_deg` from upright or its base below `fallen_below_m` (through the floor, which the
solver lets a fast gait do now and then) ends as 4 FALLEN, with reward and progress 0. Per substep the loop makes exactly three pybullet
calls: stepSimulation, one getJointStates and one getContactPoints(robot, plane).

Self-target rule (DESIGN 7): commanding the pose the robot already holds does not end the step at
once; REACHED needs at least `min_substeps` substeps, so standing still costs robot time like any
other step. See docs/decisions-crawler.md.

The seed changes nothing in the physics: the start state is the same for every seed (determinism
without perturbation). It is accepted for the protocol's sake and kept as `self.seed`.
"""

from __future__ import annotations

import math
import os
import socket
import sys
import time

import numpy as np


def _import_pybullet():
    """Import pybullet without its build-time banner on stderr, so that a command's stderr holds
    only what modelac says (one line for an error)."""
    try:
        fd = sys.stderr.fileno()
    except (AttributeError, OSError, ValueError):  # stderr replaced (e.g. captured in tests)
        import pybullet

        return pybullet
    sys.stderr.flush()
    saved, devnull = os.dup(fd), os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
        import pybullet
    finally:
        os.dup2(saved, fd)
        os.close(saved)
        os.close(devnull)
    return pybullet


pb = _import_pybullet()

DISPLAY_TIMEOUT_S = 2.0


def check_display() -> None:
    """Refuse --gui with one line unless an X server answers on $DISPLAY: pybullet's GUI prints
    "cannot connect to X server" and then hangs for ever when there is none."""
    display = os.environ.get("DISPLAY", "")
    host, _, rest = display.rpartition(":")
    number = rest.split(".")[0]
    if not number.isdigit():
        raise InputError("--gui needs a screen: DISPLAY is not set" if not display else f"--gui: DISPLAY {display!r} is not an X display")
    try:
        if host in ("", "unix"):
            with socket.socket(socket.AF_UNIX) as s:
                s.settimeout(DISPLAY_TIMEOUT_S)
                s.connect(f"/tmp/.X11-unix/X{number}")
        else:
            socket.create_connection((host, 6000 + int(number)), timeout=DISPLAY_TIMEOUT_S).close()
    except OSError:
        raise InputError(f"--gui needs a screen: no X server answers on DISPLAY {display!r}") from None
import pybullet_data  # noqa: E402

from modelac_cli.backends.base import FALLEN, REACHED, STALL, TIMEOUT, TOUCH, RobotLifecycle, StepResult, debounce_touch
from modelac_cli.backends.camera import follow_frame
from modelac_cli.backends.spec import N_TOUCH, RobotSpec
from modelac_cli.errors import InputError

FOOT_LINKS_DEFAULT = ("fl_foot", "fr_foot", "bl_foot", "br_foot")


def _per_joint(value, n_joints: int, key: str) -> list[float]:
    """A [physics] motor setting: one number for every joint, or a list of n_joints numbers."""
    if isinstance(value, (int, float)):
        return [float(value)] * n_joints
    if len(value) != n_joints:
        raise InputError(f"[physics] {key} must be a number or a list of {n_joints} numbers")
    return [float(v) for v in value]


def _yaw(quaternion) -> float:
    """Heading (rad) of a body orientation quaternion (x, y, z, w): its rotation about z."""
    x, y, z, w = quaternion
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


class CrawlerRobot(RobotLifecycle):
    """A simulated crawler. Observation (J + 4,): joint angles in rad, then touch bits FL, FR, BL, BR.

    Reward (mm): forward travel of the body base during a step along the heading it had at the
    step's start (spec.reward_frame "step") or at reset ("reset"), minus
    spec.turn_penalty_mm_per_rad times the step's absolute change of heading. Progress (mm): the
    travel along the reset heading, the measure of reported speeds.
    `deterministic`: the same resets and commands reproduce the same observations bit for bit, so
    `train --resume` can bring a fresh robot back to a logged state by re-executing its actions.
    """

    deterministic = True

    def __init__(self, spec: RobotSpec, *, seed: int = 0, gui: bool = False):
        self.spec = spec
        self.seed = seed
        self._gui = gui
        phys, step = spec.physics, spec.step
        if spec.folder is None:
            raise InputError(f"robot {spec.name!r} has no folder to find its URDF in")
        self._urdf = str(spec.folder / phys.get("urdf", "crawler.urdf"))
        self._dt = float(phys.get("time_step_s", 1.0 / 240.0))
        self._solver_iterations = int(phys.get("solver_iterations", 50))
        self._gravity = float(phys.get("gravity_mps2", 9.81))
        self._force = _per_joint(phys.get("motor_force_n", 3.0), spec.n_joints, "motor_force_n")
        self._kp = _per_joint(phys.get("position_gain", 0.3), spec.n_joints, "position_gain")
        self._kd = _per_joint(phys.get("velocity_gain", 1.0), spec.n_joints, "velocity_gain")
        self._max_velocity = _per_joint(phys.get("max_velocity", 8.0), spec.n_joints, "max_velocity")
        self._foot_friction = float(phys.get("foot_friction", 1.0))
        self._body_friction = float(phys.get("body_friction", 0.6))
        self._touch_threshold = float(phys.get("touch_force_threshold_n", 0.2))
        self._foot_names = tuple(phys.get("foot_links", FOOT_LINKS_DEFAULT))
        self._start_u = np.asarray(phys.get("start_u", [0.5] * spec.n_joints), dtype=np.float64)
        self._settle_substeps = int(round(float(phys.get("settle_s", 0.5)) / self._dt))
        self._start_height = float(phys.get("start_height_m", 0.09))
        self._debounce = int(step.get("debounce_substeps", 3))
        self._tolerance = float(step.get("tolerance_rad", 0.03))
        self._min_substeps = int(step.get("min_substeps", 24))
        self._stall_substeps = int(step.get("stall_substeps", 24))
        self._stall_velocity = float(step.get("stall_velocity", 0.05))
        self._timeout_substeps = max(1, int(round(float(step.get("timeout_s", 1.0)) / self._dt)))
        self._fallen_up_z = math.cos(math.radians(float(step.get("fallen_tilt_deg", 70.0))))
        self._fallen_below_m = float(step.get("fallen_below_m", -0.02))
        if len(self._foot_names) != N_TOUCH:
            raise InputError(f"robot {spec.name!r}: [physics] foot_links must name {N_TOUCH} links")

        self.on_substep = None
        """Optional callable of no arguments, called after every physics substep of `execute`
        (a video recorder takes its frames there); None costs one comparison per substep."""
        if gui:
            check_display()
        self._client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self._client < 0:
            raise RuntimeError("pybullet could not start a physics client")
        self._closed = False
        self.reset(seed)

    # ----------------------------------------------------------------- world

    def _build(self) -> None:
        c = self._client
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0.0, 0.0, -self._gravity, physicsClientId=c)
        pb.setTimeStep(self._dt, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            numSolverIterations=self._solver_iterations, deterministicOverlappingPairs=1, physicsClientId=c
        )
        self._plane = pb.loadURDF(
            str(pybullet_data.getDataPath() + "/plane.urdf"), useFixedBase=True, physicsClientId=c
        )
        self._robot = pb.loadURDF(self._urdf, [0.0, 0.0, self._start_height], physicsClientId=c)
        r = self._robot
        by_joint, by_link = {}, {}
        for i in range(pb.getNumJoints(r, physicsClientId=c)):
            info = pb.getJointInfo(r, i, physicsClientId=c)
            by_joint[info[1].decode()] = i
            by_link[info[12].decode()] = i
        try:
            self._joints = [by_joint[n] for n in self.spec.joint_names]
            self._feet = [by_link[n] for n in self._foot_names]
        except KeyError as exc:
            raise InputError(f"{self._urdf} has no joint or link {exc}") from None
        self._foot_slot = {link: k for k, link in enumerate(self._feet)}
        pb.changeDynamics(self._plane, -1, lateralFriction=1.0, physicsClientId=c)
        for link in [-1, *range(pb.getNumJoints(r, physicsClientId=c))]:
            mu = self._foot_friction if link in self._foot_slot else self._body_friction
            pb.changeDynamics(r, link, lateralFriction=mu, physicsClientId=c)

        q0 = self.spec.u_to_angle(self._start_u)
        for j, q in zip(self._joints, q0):
            pb.resetJointState(r, j, float(q), 0.0, physicsClientId=c)
        self.command(q0)
        for _ in range(self._settle_substeps):
            pb.stepSimulation(physicsClientId=c)
        self._touch = self._read_touch()
        self._q = self._read_joints()[0]
        self._time_s = 0.0
        pos, orn = pb.getBasePositionAndOrientation(r, physicsClientId=c)
        yaw = _yaw(orn)
        self._heading = (math.cos(yaw), math.sin(yaw))

    @property
    def substep_s(self) -> float:
        """Robot time of one physics substep, seconds."""
        return self._dt

    @property
    def client_id(self) -> int:
        """The pybullet physics client this robot owns (for benchmarks and tools)."""
        return self._client

    def command(self, q_target: np.ndarray) -> None:
        """Position-control targets q_target (J,) in radians for all joints, set once per decision step.

        setJointMotorControlArray of this pybullet build takes no maxVelocity, so one
        setJointMotorControl2 per joint (8 calls per step, not per substep)."""
        c, r = self._client, self._robot
        for i, (j, q) in enumerate(zip(self._joints, q_target)):
            pb.setJointMotorControl2(
                r, j, pb.POSITION_CONTROL, targetPosition=float(q), force=self._force[i],
                positionGain=self._kp[i], velocityGain=self._kd[i], maxVelocity=self._max_velocity[i],
                physicsClientId=c,
            )

    def _read_joints(self) -> tuple[list[float], list[float]]:
        states = pb.getJointStates(self._robot, self._joints, physicsClientId=self._client)
        return [s[0] for s in states], [s[1] for s in states]

    def _read_touch(self) -> int:
        """Raw touch bitmask (bit k = foot k): summed normal force of foot-ground contacts above threshold."""
        force = [0.0] * N_TOUCH
        slot = self._foot_slot
        for cp in pb.getContactPoints(bodyA=self._robot, bodyB=self._plane, physicsClientId=self._client):
            k = slot.get(cp[3])
            if k is not None:
                force[k] += cp[9]
        th = self._touch_threshold
        return sum(1 << k for k in range(N_TOUCH) if force[k] > th)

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
        self._build()
        return self._obs()

    def observe(self) -> np.ndarray:
        self._check_open()
        self._q = self._read_joints()[0]
        return self._obs()

    def body_pose(self) -> np.ndarray:
        self._check_open()
        pos, orn = pb.getBasePositionAndOrientation(self._robot, physicsClientId=self._client)
        return np.array([*pos, *orn], dtype=np.float64)

    def execute(self, target_u: np.ndarray) -> StepResult:
        """Drive the joints toward target_u (J,) in joint coordinates until an event ends the step.

        reward: mm of body-base travel along the reset heading during the step."""
        self._check_open()
        c, r = self._client, self._robot
        q_target = self.spec.u_to_angle(np.clip(np.asarray(target_u, dtype=np.float64), 0.0, 1.0))
        qt = [float(q) for q in q_target]
        start_pos, start_orn = pb.getBasePositionAndOrientation(r, physicsClientId=c)
        self.command(q_target)

        step, get_states, get_contacts = pb.stepSimulation, pb.getJointStates, pb.getContactPoints
        joints, plane, slot = self._joints, self._plane, self._foot_slot
        tol, vstall, th = self._tolerance, self._stall_velocity, self._touch_threshold
        debounce, min_n = self._debounce, self._min_substeps
        stall_n, timeout_n = self._stall_substeps, self._timeout_substeps
        touch = self._touch
        candidate, held = touch, 0
        still = 0
        n = 0
        reason = TIMEOUT
        pace = self._gui
        hook = self.on_substep
        while True:
            step(physicsClientId=c)
            n += 1
            if hook is not None:
                hook()
            states = get_states(r, joints, physicsClientId=c)
            f0 = f1 = f2 = f3 = 0.0
            for cp in get_contacts(bodyA=r, bodyB=plane, physicsClientId=c):
                k = slot.get(cp[3])
                if k == 0:
                    f0 += cp[9]
                elif k == 1:
                    f1 += cp[9]
                elif k == 2:
                    f2 += cp[9]
                elif k == 3:
                    f3 += cp[9]
            raw = (f0 > th) | ((f1 > th) << 1) | ((f2 > th) << 2) | ((f3 > th) << 3)
            candidate, held = debounce_touch(raw, touch, candidate, held)
            at_target = True
            for s, q in zip(states, qt):
                if abs(s[0] - q) > tol:
                    at_target = False
                    break
            if pace:
                time.sleep(self._dt)
            if at_target:
                still = 0
                if n >= min_n:
                    reason = REACHED
                    break
            else:
                still += 1
                for s in states:
                    if abs(s[1]) > vstall:
                        still = 0
                        break
            if held >= debounce:
                touch, held = candidate, 0
                reason = TOUCH
                break
            if still >= stall_n:
                reason = STALL
                break
            if n >= timeout_n:
                reason = TIMEOUT
                break
        self._touch = touch
        self._q = [s[0] for s in states]
        pos, orn = pb.getBasePositionAndOrientation(r, physicsClientId=c)
        dx, dy = pos[0] - start_pos[0], pos[1] - start_pos[1]
        hx, hy = self._heading
        progress_mm = 1000.0 * (dx * hx + dy * hy)
        yaw0, yaw1 = _yaw(start_orn), _yaw(orn)
        if self.spec.reward_frame == "reset":
            reward_mm = progress_mm
        else:
            reward_mm = 1000.0 * (dx * math.cos(yaw0) + dy * math.sin(yaw0))
        turn = abs(math.remainder(yaw1 - yaw0, math.tau))
        reward_mm -= self.spec.turn_penalty_mm_per_rad * turn
        x, y = orn[0], orn[1]
        if pos[2] < self._fallen_below_m or 1.0 - 2.0 * (x * x + y * y) < self._fallen_up_z:
            reason, reward_mm, progress_mm = FALLEN, 0.0, 0.0
        duration = n * self._dt
        self._time_s += duration
        return StepResult(
            obs=self._obs(),
            reward=reward_mm,
            progress=progress_mm,
            duration_s=duration,
            end_reason=reason,
            body_pose=np.array([*pos, *orn], dtype=np.float64),
            robot_time_s=self._time_s,
            substeps=n,
        )

    def frame(self, width: int = 320, height: int = 240) -> np.ndarray:
        """An RGB picture (height, width, 3) uint8 from a camera following the body (backends/camera.py)."""
        self._check_open()
        return follow_frame(pb, self._client, self._robot, self._plane, width, height)

    def close(self) -> None:
        """Release the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                pb.disconnect(physicsClientId=self._client)
            except pb.error:
                pass

    def __del__(self) -> None:
        if getattr(self, "_closed", True) is False:
            try:
                self.close()
            except Exception:  # interpreter shutdown: pybullet may already be gone
                pass

