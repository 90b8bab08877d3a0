"""The real4leg firmware, emulated: PROTOCOL.md on a pty or a TCP socket, a pybullet crawler behind it.

`Firmware` is the robot's microcontroller: it parses frames, drives a `PybulletWorld` of the
pybullet robot robots/<[emulator] sim_robot> with the servo targets it receives (counts -> radians through the same
calibration as the driver), samples joints and foot switches when asked, and integrates two
measuring wheels from the body's motion. Physics advances in step with wall time times `speed`
(1 = real time); when the machine cannot keep up, robot time runs slower and the firmware clock
in every STATE says so.

Safety as on the robot: a target outside the calibrated limits is refused (ERROR) and recorded;
no valid frame for `firmware_watchdog_s` (wall time) relaxes the servos; STOP hold or relax.

Fault injection (for tests of the driver): each reply is corrupted (one bit flipped) with
probability `corrupt_rate` or dropped with `drop_rate`; after `die_after_s` seconds or
`die_after_frames` frames (counted from the first valid frame) the firmware goes dead: it keeps
the line open but never answers again and its clock stops.

Record: with `record` set, every event the tests assert on is one JSON line, flushed at once:
`ready`, `client`, `targets` (counts, in_range, sim body x y), `out_of_range`, `stop` (mode),
`watchdog`, `dead`, `corrupted`, `dropped`.
"""

from __future__ import annotations

import errno
import json
import logging
import math
import os
import select
import socket
import time
import tty
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from modelac_cli import checks
from modelac_cli.backends import protocol as P
from modelac_cli.backends.pybullet_world import PybulletWorld
from modelac_cli.backends.spec import RobotSpec, load_robot
from modelac_cli.errors import InputError

log = logging.getLogger("modelac.emulator")

MAX_CATCHUP_SUBSTEPS = 48
"""Substeps simulated at most between two looks at the line; beyond it robot time slips."""
RELAX_FORCE_N = 0.05
"""N m of joint friction when the servos are relaxed (torque off)."""
MAX_SELECT_WAIT_S = 0.02


@dataclass(frozen=True)
class EmulatorConfig:
    """Settings of one `modelac emulate` run."""

    port: str = "pty"
    """`pty` (create a pty pair, serve the master) or socket://HOST:PORT (listen)."""
    speed: float = 1.0
    """Robot seconds per wall second."""
    corrupt_rate: float = 0.0
    """Probability that a reply has one bit flipped."""
    drop_rate: float = 0.0
    """Probability that a reply is not sent."""
    die_after_s: float = 0.0
    """Go dead this many wall seconds after the first valid frame; 0 = never."""
    die_after_frames: int = 0
    """Go dead after this many valid frames; 0 = never."""
    seed: int = 0
    """Seed of the fault-injection draws."""
    record: str | None = None
    """JSON-lines file of events (targets, stops, faults), or None."""
    robot: str = "real4leg"
    """The serial robot whose calibration and limits the firmware uses."""

    def check(self) -> None:
        checks.number("--speed", self.speed, above=0)
        checks.number("--corrupt-rate", self.corrupt_rate, low=0, high=1)
        checks.number("--drop-rate", self.drop_rate, low=0, high=1)
        checks.number("--die-after", self.die_after_s, low=0)
        checks.integer("--die-after-frames", self.die_after_frames, low=0)
        checks.seed(self.seed)
        if self.port != "pty":
            _host_port(self.port)
        if self.record is not None:
            record = Path(self.record)
            if record.is_dir():
                raise InputError(f"--record {record}: is a folder, give a file name")
            if not (record.parent if str(record.parent) else Path(".")).is_dir():
                raise InputError(f"--record {record}: folder {record.parent} does not exist")


def _host_port(url: str) -> tuple[str, int]:
    """(host, port) of socket://HOST:PORT (port 0 picks a free one), or one line."""
    if not url.startswith("socket://"):
        raise InputError(f"--port must be `pty` or socket://HOST:PORT, got {url!r}")
    host, _, port = url[len("socket://") :].split("?")[0].rpartition(":")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise InputError(f"--port {url}: the port must be a number in [0, 65535]")
    return host or "127.0.0.1", int(port)


class Recorder:
    def __init__(self, path: str | None):
        try:
            self._f = open(path, "a", buffering=1) if path else None
        except OSError as exc:
            raise InputError(f"--record {path}: cannot write ({exc.strerror or exc})") from None

    def __call__(self, event: str, **fields) -> None:
        if self._f is not None:
            self._f.write(json.dumps({"event": event, "wall": round(time.time(), 4), **fields}) + "\n")

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None


class Firmware:
    """The microcontroller: frames in, frames out; physics advanced by `advance()`."""

    def __init__(self, real_spec: RobotSpec, config: EmulatorConfig, record: Recorder):
        self.settings = real_spec.serial
        self.cal = P.Calibration.from_settings(self.settings.calibration, self.settings.safety)
        self.config = config
        self.record = record
        self.rng = np.random.default_rng(config.seed)
        sim_name = self.settings.emulator.sim_robot
        sim_spec = load_robot(sim_name)
        if sim_spec.physics is None:
            raise InputError(f"robot {sim_name!r} ([emulator] sim_robot of {real_spec.name!r}) is not a pybullet robot")
        if sim_spec.joint_names != real_spec.joint_names:
            raise InputError(f"robot {sim_name!r} has other joints than {real_spec.name!r}")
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
            cfg = self.config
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
            return P.STATE, P.encode_state(self.sample())
        if t == P.SET_TARGETS:
            counts = np.asarray(P.decode_targets(frame.body), dtype=np.int64)
            ok = self.cal.in_limits(counts)
            pos = self.world.base_pose()[0]
            self.record("targets", counts=counts.tolist(), in_range=bool(ok.all()), time_us=self.time_us,
                        body_x=round(pos[0], 6), body_y=round(pos[1], 6))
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


# -------------------------------------------------------------------- line


class _PtyLine:
    """The master side of a pty pair; the slave path is what the driver opens."""

    def __init__(self):
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line editing: bytes pass unchanged
        os.set_blocking(self.master, False)
        self.url = os.ttyname(self._slave)

    def fileno(self) -> int:
        return self.master

    def read(self) -> bytes:
        try:
            return os.read(self.master, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:  # EIO: no slave open right now
            if exc.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except (BlockingIOError, OSError):
            pass  # the host is not reading: the bytes are lost, as on a real UART

    def poll_fds(self) -> list[int]:
        return [self.master]

    def on_readable(self, fd: int) -> bytes:
        return self.read()

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class _SocketLine:
    """A TCP listener serving one client at a time (pyserial's socket:// URL on the driver side)."""

    def __init__(self, url: str, record: Recorder):
        try:
            self.listener = socket.create_server(_host_port(url))
        except OSError as exc:
            raise InputError(f"cannot listen on {url!r}: {exc}") from None
        self.listener.setblocking(False)
        h, p = self.listener.getsockname()[:2]
        self.url = f"socket://{h}:{p}"
        self.client: socket.socket | None = None
        self.record = record

    def poll_fds(self) -> list:
        return [self.client if self.client is not None else self.listener]

    def on_readable(self, fd) -> bytes:
        if self.client is None:
            self.client, addr = self.listener.accept()
            self.client.setblocking(False)
            self.client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.record("client", address=str(addr))
            return b""
        try:
            data = self.client.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:
            self.client.close()
            self.client = None
        return data

    def write(self, data: bytes) -> None:
        if self.client is not None:
            try:
                self.client.sendall(data)
            except OSError:
                pass

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.listener.close()


def serve(config: EmulatorConfig, *, on_ready: Callable[[str], None] | None = None,
          should_stop: Callable[[], bool] | None = None) -> dict:
    """Run the emulated robot until `should_stop()` or an exception (Ctrl-C, SIGTERM) ends it.

    on_ready(url) is called once the line is open, with the path or URL a driver connects to.
    Returns counters of what happened."""
    config.check()
    real_spec = load_robot(config.robot)
    if real_spec.backend != "serial":
        raise InputError(f"robot {config.robot!r} is not a serial robot")
    record = Recorder(config.record)
    firmware = Firmware(real_spec, config, record)
    line = _PtyLine() if config.port == "pty" else _SocketLine(config.port, record)
    record("ready", url=line.url, speed=config.speed)
    try:
        if on_ready is not None:
            on_ready(line.url)
        period = firmware.dt / config.speed  # wall seconds per substep
        t0 = time.monotonic()
        while should_stop is None or not should_stop():
            now = time.monotonic()
            due = int((now - t0) / period) - firmware.n_substeps
            if firmware.dead:
                due = 0
            if due > MAX_CATCHUP_SUBSTEPS:  # cannot keep up: let robot time slip
                t0 += (due - MAX_CATCHUP_SUBSTEPS) * period
                due = MAX_CATCHUP_SUBSTEPS
            if due > 0:
                firmware.advance(due)
            wait = t0 + (firmware.n_substeps + 1) * period - time.monotonic()
            fds = line.poll_fds()
            ready, _, _ = select.select(fds, [], [], min(max(wait, 0.0), MAX_SELECT_WAIT_S))
            for fd in ready:
                data = line.on_readable(fd)
                if data:
                    # answer with the physics caught up to now
                    late = int((time.monotonic() - t0) / period) - firmware.n_substeps
                    if late > 0 and not firmware.dead:
                        firmware.advance(min(late, MAX_CATCHUP_SUBSTEPS))
                    for reply in firmware.receive(data):
                        line.write(reply)
    finally:
        line.close()
        firmware.close()
        record.close()
    return {"frames": firmware.frames_seen, "robot_time_s": firmware.n_substeps * firmware.dt}
