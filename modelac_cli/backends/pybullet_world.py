"""One pybullet world: a ground plane and one legged robot from its URDF, stepped by hand.

`PybulletWorld` is the only code that talks to pybullet about a robot's body: it builds the world
from a robot's typed [physics] settings, looks its joints and foot links up once, sets motor
targets, steps the physics, and reads joint states, touch and the base pose. The simulated robot
(`pybullet_robot.PybulletRobot`, behind the `Robot` protocol) and the emulated serial firmware
(`modelac_cli.emulator`) both drive their physics through it.

One world owns one physics client (DIRECT, or GUI on request), so several worlds in one process
never share anything: every pybullet call passes `physicsClientId`. Physics runs at a fixed time
step; the same calls give bit-identical states.
"""

from __future__ import annotations

import math
import os
import socket
import sys
from pathlib import Path

import numpy as np

from modelac_cli.backends.robot_folder import urdf_path
from modelac_cli.backends.settings import N_TOUCH, PybulletPhysics
from modelac_cli.errors import InputError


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
import pybullet_data  # noqa: E402

from modelac_cli.backends.camera import follow_frame  # noqa: E402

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


class PybulletWorld:
    """A plane and one robot. Joint order: `joint_names`; touch bit k: foot link k of `physics.foot_links`.

    `build(q0)` (re)creates the world with the joints at q0 (J,) radians and lets it settle;
    after that `command`, `relax`, `substep`, `joint_states`, `touch` and `base_pose` act on it.
    """

    def __init__(self, physics: PybulletPhysics, joint_names: tuple[str, ...], folder: Path, *, gui: bool = False):
        self.physics = physics
        self.joint_names = tuple(joint_names)
        self.urdf = urdf_path(physics.urdf, folder)
        if not self.urdf.is_file():
            raise InputError(f"{folder / 'robot.toml'}: [physics] urdf {physics.urdf!r}: no such file {self.urdf}")
        self.dt = physics.time_step_s
        if gui:
            check_display()
        self.client = pb.connect(pb.GUI if gui else pb.DIRECT)
        if self.client < 0:
            raise RuntimeError("pybullet could not start a physics client")
        self._closed = False

    def build(self, q0: np.ndarray) -> None:
        """A fresh world: the robot's base at (0, 0, start_height_m) heading start_yaw_deg, its joints at q0
        (J,) radians and commanded to hold them, then `settle_s` of physics."""
        c, phys = self.client, self.physics
        pb.resetSimulation(physicsClientId=c)
        pb.setGravity(0.0, 0.0, -phys.gravity_mps2, physicsClientId=c)
        pb.setTimeStep(self.dt, physicsClientId=c)
        pb.setPhysicsEngineParameter(
            numSolverIterations=phys.solver_iterations, deterministicOverlappingPairs=1, physicsClientId=c
        )
        self.plane = pb.loadURDF(
            str(pybullet_data.getDataPath() + "/plane.urdf"), useFixedBase=True, physicsClientId=c
        )
        heading = pb.getQuaternionFromEuler([0.0, 0.0, math.radians(phys.start_yaw_deg)])
        self.body = r = pb.loadURDF(str(self.urdf), [0.0, 0.0, phys.start_height_m], heading, physicsClientId=c)
        by_joint, by_link = {}, {}
        for i in range(pb.getNumJoints(r, physicsClientId=c)):
            info = pb.getJointInfo(r, i, physicsClientId=c)
            by_joint[info[1].decode()] = i
            by_link[info[12].decode()] = i
        try:
            self.joints = [by_joint[n] for n in self.joint_names]
            feet = [by_link[n] for n in phys.foot_links]
        except KeyError as exc:
            raise InputError(f"{self.urdf} has no joint or link {exc}") from None
        self.foot_slot = {link: k for k, link in enumerate(feet)}
        """pybullet link index -> touch bit of that foot."""
        pb.changeDynamics(self.plane, -1, lateralFriction=phys.plane_friction, physicsClientId=c)
        for link in [-1, *range(pb.getNumJoints(r, physicsClientId=c))]:
            mu = phys.foot_friction if link in self.foot_slot else phys.body_friction
            pb.changeDynamics(r, link, lateralFriction=mu, physicsClientId=c)
        for j, q in zip(self.joints, q0):
            pb.resetJointState(r, j, float(q), 0.0, physicsClientId=c)
        self.command(q0)
        for _ in range(int(round(phys.settle_s / self.dt))):
            pb.stepSimulation(physicsClientId=c)

    def command(self, q_target: np.ndarray) -> None:
        """Position-control targets q_target (J,) in radians for all joints, with the motor settings.

        setJointMotorControlArray of this pybullet build takes no maxVelocity, so one
        setJointMotorControl2 per joint (once per decision step, not per substep)."""
        c, r, phys = self.client, self.body, self.physics
        for i, (j, q) in enumerate(zip(self.joints, q_target)):
            pb.setJointMotorControl2(
                r, j, pb.POSITION_CONTROL, targetPosition=float(q), force=phys.motor_force_n[i],
                positionGain=phys.position_gain[i], velocityGain=phys.velocity_gain[i],
                maxVelocity=phys.max_velocity[i], physicsClientId=c,
            )

    def relax(self, friction_n_m: float) -> None:
        """Torque off: every joint only resists motion with `friction_n_m` N m."""
        n = len(self.joints)
        pb.setJointMotorControlArray(
            self.body, self.joints, pb.VELOCITY_CONTROL, targetVelocities=[0.0] * n,
            forces=[friction_n_m] * n, physicsClientId=self.client,
        )

    def substep(self) -> None:
        """Advance the physics by one time step (`dt` seconds)."""
        pb.stepSimulation(physicsClientId=self.client)

    def joint_states(self) -> list[tuple]:
        """Per joint (J,) pybullet's state tuple: [0] the angle in rad, [1] the speed in rad/s."""
        return pb.getJointStates(self.body, self.joints, physicsClientId=self.client)

    def foot_forces(self) -> list[float]:
        """(4,) summed normal force (N) of the ground on each foot link, order FL, FR, BL, BR."""
        force = [0.0] * N_TOUCH
        slot = self.foot_slot
        for cp in pb.getContactPoints(bodyA=self.body, bodyB=self.plane, physicsClientId=self.client):
            k = slot.get(cp[3])
            if k is not None:
                force[k] += cp[9]
        return force

    def touch(self) -> int:
        """Raw touch bitmask (bit k = foot k): summed normal force of foot-ground contacts above
        `touch_force_threshold_n`."""
        force = self.foot_forces()
        th = self.physics.touch_force_threshold_n
        raw = 0
        for k, f in enumerate(force):  # a loop, not sum(): this runs once per substep
            if f > th:
                raw |= 1 << k
        return raw

    def base_contact_force(self) -> float:
        """Summed normal force (N) of the ground on the base link (-1)."""
        contacts = pb.getContactPoints(bodyA=self.body, bodyB=self.plane, linkIndexA=-1, physicsClientId=self.client)
        return sum(cp[9] for cp in contacts)

    def base_pose(self) -> tuple[tuple[float, float, float], tuple[float, float, float, float]]:
        """The base's position (m) and orientation quaternion (x, y, z, w)."""
        return pb.getBasePositionAndOrientation(self.body, physicsClientId=self.client)

    def base_axes(self) -> tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]:
        """The base's position (m), forward (+x) and left (+y) axes in world coordinates."""
        pos, orn = self.base_pose()
        m = pb.getMatrixFromQuaternion(orn)
        return pos, (m[0], m[3], m[6]), (m[1], m[4], m[7])

    def foot_positions(self) -> np.ndarray:
        """(4, 3) position (m) of each foot link's frame in the base's frame (x forward, y left,
        z up of the body), order FL, FR, BL, BR: where the legs put the feet, whatever the body does."""
        c = self.client
        pos, orn = self.base_pose()
        inv_pos, inv_orn = pb.invertTransform(pos, orn)
        feet = sorted(self.foot_slot, key=self.foot_slot.get)
        out = np.empty((len(feet), 3))
        for k, link in enumerate(feet):
            world = pb.getLinkState(self.body, link, computeForwardKinematics=1, physicsClientId=c)[4]
            out[k] = pb.multiplyTransforms(inv_pos, inv_orn, world, (0.0, 0.0, 0.0, 1.0))[0]
        return out

    def frame(self, width: int, height: int) -> np.ndarray:
        """An RGB picture (height, width, 3) uint8 from a camera following the base (backends/camera.py)."""
        return follow_frame(pb, self.client, self.body, self.plane, width, height)

    def close(self) -> None:
        """Release the physics client (idempotent)."""
        if not self._closed:
            self._closed = True
            try:
                pb.disconnect(physicsClientId=self.client)
            except pb.error:
                pass
