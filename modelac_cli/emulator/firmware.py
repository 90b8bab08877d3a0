"""The real4leg microcontroller, emulated: frames in, replies out, a pybullet robot as the body.

`Firmware` parses frames (backends/protocol.py), drives a `PybulletWorld` of the pybullet robot
named by the serial robot's [emulator] sim_robot with the servo targets it receives (counts ->
radians through the same calibration as the driver), samples joints and foot switches when asked,
and integrates two measuring wheels from the body's motion. `advance(n)` moves the physics n
substeps; the caller (serve.py) keeps that in step with wall time, or (`lockstep`) the firmware
advances itself by one poll period of robot time at each READ_STATE, so that robot time depends
only on what the host asked, not on how fast the machine is (tests on a loaded machine).

Safety as on the robot: a target outside the calibrated limits is refused (ERROR) and recorded;
no valid frame for `firmware_watchdog_s` (wall time) relaxes the servos; STOP hold or relax.

Fault injection (for tests of the driver, `Faults`): each reply is corrupted (one bit flipped)
with probability `corrupt_rate` or dropped with `drop_rate`; after `die_after_s` seconds or
`die_after_frames` frames (counted from the first valid frame) the firmware goes dead: it keeps
the line open but never answers again and its clock stops.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from modelac_cli.backends import protocol as P
from modelac_cli.backends.pybullet_world import PybulletWorld
from modelac_cli.backends.spec import RobotSpec
from modelac_cli.emulator.record import Recorder

RELAX_FORCE_N = 0.05
"""N m of joint friction when the servos are relaxed (torque off)."""


@dataclass(frozen=True)
class Faults:
    """What the emulated firmware does wrong on purpose."""

    corrupt_rate: float = 0.0
    """Probability that a reply has one bit flipped."""
    drop_rate: float = 0.0
    """Probability that a reply is not sent."""
    die_after_s: float = 0.0
    """Go dead this many wall seconds after the first valid frame; 0 = never."""
    die_after_frames: int = 0
    """Go dead after this many valid frames; 0 = never."""


class Firmware:
    """The microcontroller: frames in, frames out; physics advanced by `advance()`."""

    def __init__(self, real_spec: RobotSpec, sim_spec: RobotSpec, faults: Faults, record: Recorder, *, seed: int = 0,
                 lockstep: bool = False):
        """real_spec: the serial robot (calibration, limits, watchdog); sim_spec: the pybullet
        robot with the same joints that moves behind it; seed: of the fault-injection draws;
        lockstep: each READ_STATE first advances the physics by the link's `poll_period_s` of
        robot time (the caller then never calls `advance`)."""
        self.settings = real_spec.serial
        self.cal = P.Calibration.from_settings(self.settings.calibration, self.settings.safety)
        self.faults = faults
        self.record = record
        self.rng = np.random.default_rng(seed)
        self.world = PybulletWorld(sim_spec.physics, sim_spec.joint_names, sim_spec.folder)
        self.world.build(sim_spec.u_to_angle(np.asarray(sim_spec.physics.start_u, dtype=np.float64)))
        self.dt = self.world.dt
        self.n_substeps = 0
        self.status = P.STATUS_HOLDING
        self.targets = self.cal.safe_counts(np.asarray(self._angles()))
        self.world.command(self.cal.counts_to_angle(self.targets))
        self.wheel_offset_x = self.settings.emulator.wheel_offset_x_m
        self.wheel_counts = [0.0, 0.0]
        self._wheel_pos = self._wheel_points()
        self.parser = P.FrameParser()
        self.frames_seen = 0
        self.first_frame_wall: float | None = None
        self.last_frame_wall = time.monotonic()
        self.dead = False
        self.lockstep_poll_s = self.settings.link.poll_period_s if lockstep else 0.0
        self._lockstep_t = 0.0

    def _angles(self) -> list[float]:
        return [s[0] for s in self.world.joint_states()]

    # -------------------------------------------------------------- physics

    @property
    def time_us(self) -> int:
        return int(round(self.n_substeps * self.dt * 1e6)) & 0xFFFFFFFF

    def _wheel_points(self) -> list[tuple[float, float, float]]:
        """World positions of the left (+y) and right (-y) wheel contact points, and the body's forward axis."""
        pos, fwd, left = self.world.base_axes()
        half = self.cal.track_width_m / 2.0
        x = self.wheel_offset_x
        pts = [tuple(pos[i] + x * fwd[i] + side * half * left[i] for i in range(3)) for side in (1.0, -1.0)]
        return [*pts, fwd]

    def substep(self) -> None:
        self.world.substep()
        self.n_substeps += 1
        new = self._wheel_points()
        fx, fy = new[2][0], new[2][1]
        norm = math.hypot(fx, fy) or 1.0
        fx, fy = fx / norm, fy / norm
        counts_per_m = self.cal.wheel_counts_per_rev / (2.0 * math.pi * self.cal.wheel_radius_m)
        for k in range(2):
            dx = new[k][0] - self._wheel_pos[k][0]
            dy = new[k][1] - self._wheel_pos[k][1]
            self.wheel_counts[k] += (dx * fx + dy * fy) * counts_per_m
        self._wheel_pos = new

    def advance(self, n: int) -> None:
        if self.dead:
            return
        for _ in range(n):
            self.substep()
        if (
            self.settings.safety.firmware_watchdog_s > 0
            and not self.status & P.STATUS_RELAXED
            and self.first_frame_wall is not None
            and time.monotonic() - self.last_frame_wall > self.settings.safety.firmware_watchdog_s
        ):
            self._relax()
            self.status |= P.STATUS_WATCHDOG
            self.record("watchdog", time_us=self.time_us)

    def _relax(self) -> None:
        self.world.relax(RELAX_FORCE_N)
        self.status = (self.status | P.STATUS_RELAXED) & ~P.STATUS_HOLDING

    def sample(self) -> P.State:
        counts = np.clip(self.cal.angle_to_counts(self._angles()), 0, 0xFFFF)
        touch = self.world.touch()
        wl, wr = (int(round(w)) for w in self.wheel_counts)
        wrap = lambda v: ((v + 2**31) % 2**32) - 2**31  # noqa: E731 - int32 encoder counters wrap
        return P.State(self.time_us, tuple(int(v) for v in counts), touch, self.status, wrap(wl), wrap(wr))

    # ---------------------------------------------------------------- frames

    def receive(self, data: bytes) -> list[bytes]:
        """Bytes from the host -> reply frames to send (after fault injection)."""
        if self.dead:
            return []
        out = []
        for frame in self.parser.feed(data):
            now = time.monotonic()
            if self.first_frame_wall is None:
                self.first_frame_wall = now
            self.frames_seen += 1
            self.last_frame_wall = now
            cfg = self.faults
            if (cfg.die_after_frames and self.frames_seen > cfg.die_after_frames) or (
                cfg.die_after_s and now - self.first_frame_wall > cfg.die_after_s
            ):
                self.dead = True
                self.record("dead", frames=self.frames_seen, time_us=self.time_us)
                return out
            reply = self.handle(frame)
            if reply is None:
                continue
            wire = P.encode_frame(frame.seq, *reply)
            r = self.rng.random()
            if r < cfg.drop_rate:
                self.record("dropped", seq=frame.seq)
                continue
            if self.rng.random() < cfg.corrupt_rate:
                buf = bytearray(wire)
                i = int(self.rng.integers(len(buf)))
                buf[i] ^= 1 << int(self.rng.integers(8))
                wire = bytes(buf)
                self.record("corrupted", seq=frame.seq, byte=i)
            out.append(wire)
        return out

    def handle(self, frame: P.Frame) -> tuple[int, bytes] | None:
        """One valid request -> (reply type, reply body)."""
        try:
            P.check_body(frame)
        except P.ProtocolError:
            code = P.ERR_UNKNOWN_TYPE if frame.type not in P.BODY_LENGTHS else P.ERR_BAD_LENGTH
            return P.ERROR, P.encode_error(code, frame.type)
        t = frame.type
        if t == P.HEARTBEAT:
            return P.HEARTBEAT_REPLY, P.encode_heartbeat_reply(P.HeartbeatReply(P.PROTOCOL_VERSION, P.N_JOINTS, self.status, self.time_us))
        if t == P.READ_STATE:
            if self.lockstep_poll_s:
                self._lockstep_t += self.lockstep_poll_s
                self.advance(int(round(self._lockstep_t / self.dt)) - self.n_substeps)
            return P.STATE, P.encode_state(self.sample())
        if t == P.SET_TARGETS:
            counts = np.asarray(P.decode_targets(frame.body), dtype=np.int64)
            ok = self.cal.in_limits(counts)
            pos = self.world.base_pose()[0]
            self.record("targets", counts=counts.tolist(), in_range=bool(ok.all()), time_us=self.time_us,
                        body_x=round(pos[0], 6), body_y=round(pos[1], 6), seq=frame.seq, frame=self.frames_seen)
            if not ok.all():
                self.record("out_of_range", counts=counts.tolist(), joints=np.flatnonzero(~ok).tolist())
                return P.ERROR, P.encode_error(P.ERR_TARGET_OUT_OF_RANGE, t)
            self.targets = counts
            self.world.command(self.cal.counts_to_angle(counts))
            self.status &= ~(P.STATUS_RELAXED | P.STATUS_HOLDING | P.STATUS_WATCHDOG)
            return P.STATE, P.encode_state(self.sample())
        if t == P.STOP:
            mode = frame.body[0]
            pos = self.world.base_pose()[0]
            self.record("stop", mode="relax" if mode == P.STOP_RELAX else "hold", time_us=self.time_us,
                        body_x=round(pos[0], 6), body_y=round(pos[1], 6))
            if mode == P.STOP_RELAX:
                self._relax()
            else:
                self.world.command(np.asarray(self._angles()))
                self.status = (self.status | P.STATUS_HOLDING) & ~P.STATUS_RELAXED
            return P.STOPPED, bytes((mode,))
        return P.ERROR, P.encode_error(P.ERR_UNKNOWN_TYPE, t)

    def close(self) -> None:
        self.world.close()
