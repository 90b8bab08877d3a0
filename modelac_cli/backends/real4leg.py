"""The real four-legged robot over a serial link (DESIGN 2), behind the `Robot` protocol.

`Real4LegRobot` speaks robots/real4leg/PROTOCOL.md through pyserial's `serial_for_url`, so a device
path (/dev/ttyUSB0), a pty path and `socket://host:port` all work. The firmware only executes
targets and reports state; the decision step is the driver's: it sets the targets once, then polls
the state every `poll_period_s` of robot time and ends the step on, in this order,
    0 REACHED  every joint within `tolerance_rad` of its (clamped) target, after `min_step_s`,
    1 TOUCH    the touch vector changed and held `debounce_polls` consecutive polls,
    2 STALL    not at target and every joint slower than `stall_velocity` for `stall_s`,
    3 TIMEOUT  `timeout_s` of robot time.
Durations are robot time from the firmware clock. Reward (DESIGN 1, real robot): with dL, dR the
travel of the left and right measuring wheels during the step in mm, r = (dL + dR) / 2 - |dL - dR|.
The body pose is unknown: NaN.

Safety:
- every target is clamped to the calibrated joint limits before it is encoded (`Calibration.safe_counts`);
- watchdog: no fresh state (the firmware clock advanced) within `state_deadline_s` of wall time
  ends the step, sends STOP and raises RobotFault; so does a lost link or a request that got no
  valid reply after `max_retries` resends (bad CRC, lost reply);
- STOP (`stop_mode`, relax by default) is sent on every error and interrupt inside a step
  (including KeyboardInterrupt and the SIGTERM exception of the CLI), on `close()` (idempotent,
  never raises) and at interpreter exit (atexit);
- a heartbeat thread keeps the firmware watchdog fed while the host thinks between steps.
"""

from __future__ import annotations

import atexit
import logging
import threading
import time
import weakref

import numpy as np
import serial

from modelac_cli.backends import protocol as P
from modelac_cli.backends.base import REACHED, STALL, TIMEOUT, TOUCH, RobotLifecycle, StepResult, debounce_touch
from modelac_cli.backends.spec import N_TOUCH, RobotSpec
from modelac_cli.errors import InputError, RobotFault

log = logging.getLogger("modelac.real4leg")

READ_CHUNK_TIMEOUT_S = 0.005
"""pyserial read timeout: the granularity at which the driver checks its deadlines."""
STOP_BUDGET_S = 0.5
"""Wall seconds a STOP may take to be acknowledged before the driver gives up on it."""


class _LinkFailure(Exception):
    """Internal: a request could not be completed; becomes a RobotFault after STOP is sent."""


def _close_at_exit(ref: weakref.ref) -> None:
    robot = ref()
    if robot is not None:
        robot.close()


class Real4LegRobot(RobotLifecycle):
    """The serial robot. Observation (J + 4,): joint angles in rad from the servo counts, then the
    debounced touch bits FL, FR, BL, BR. Robot time: the firmware clock, seconds since reset."""

    def __init__(self, spec: RobotSpec, *, port: str, seed: int = 0):
        self.spec = spec
        self.seed = seed
        self.port = port
        if spec.serial is None:
            raise InputError(f"robot {spec.name!r} is not a serial robot")
        self.settings = spec.serial
        link = spec.serial.link
        if spec.n_joints != P.N_JOINTS:
            raise InputError(f"robot {spec.name!r}: the protocol carries {P.N_JOINTS} joints, the spec has {spec.n_joints}")
        self._cal = P.Calibration.from_settings(spec.serial.calibration, spec.serial.safety)
        self._lock = threading.RLock()
        self._parser = P.FrameParser()
        self._seq = 0
        self._closed = False
        self._link_lost = False
        self._faulted = False  # a fault was raised and its message already says whether STOP got through
        self._last_traffic = time.monotonic()
        self._ratio = 1.0  # robot seconds per wall second, estimated from the polls
        self.retries = 0
        """Requests resent so far (bad CRC, lost reply): a measure of link quality."""
        try:
            self._ser = serial.serial_for_url(
                port, baudrate=link.baud, bytesize=8, parity="N", stopbits=1, timeout=READ_CHUNK_TIMEOUT_S, write_timeout=0.5
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            raise InputError(f"cannot open the serial port {port!r}: {exc}") from None
        self._atexit = lambda ref=weakref.ref(self): _close_at_exit(ref)
        atexit.register(self._atexit)
        try:
            self._ser.reset_input_buffer()
            hello = self._call(P.HEARTBEAT, b"", P.HEARTBEAT_REPLY)
            info = P.decode_heartbeat_reply(hello.body)
            if info.version != P.PROTOCOL_VERSION or info.n_joints != spec.n_joints:
                raise _LinkFailure(
                    f"firmware speaks protocol {info.version} with {info.n_joints} joints; "
                    f"this driver needs protocol {P.PROTOCOL_VERSION} with {spec.n_joints}"
                )
            self._touch = 0
            self._q = np.zeros(spec.n_joints)
            self._state = self._read_state()
            self._time_s = 0.0
        except _LinkFailure as exc:
            self._faulted = True
            self.close()
            raise RobotFault(f"{port}: {exc}") from None
        except BaseException:
            self.close()
            raise
        self._heartbeat = threading.Thread(target=self._heartbeat_loop, name="real4leg-heartbeat", daemon=True)
        self._heartbeat.start()

    # ----------------------------------------------------------------- link

    def _write(self, frame: bytes) -> None:
        try:
            self._ser.write(frame)
        except (serial.SerialException, OSError) as exc:
            self._link_lost = True
            raise _LinkFailure(f"serial link lost: {exc}") from None

    def _await_reply(self, seq: int, until: float) -> P.Frame | None:
        """The first valid frame answering `seq` before the monotonic time `until`, else None."""
        ser, parser = self._ser, self._parser
        bad_before = parser.bad_frames
        while True:
            try:
                waiting = ser.in_waiting
                data = ser.read(waiting if waiting else 1)
            except (serial.SerialException, OSError) as exc:
                self._link_lost = True
                raise _LinkFailure(f"serial link lost: {exc}") from None
            if data:
                for frame in parser.feed(data):
                    if frame.seq == seq:
                        return frame
                    log.debug("discarded a stale %s (seq %d, waiting for %d)", frame.name, frame.seq, seq)
                if parser.bad_frames > bad_before and parser.pending == 0:
                    return None  # the one reply to this request arrived damaged: resend now
            if time.monotonic() >= until:
                return None

    def _call(self, msg_type: int, body: bytes, reply_type: int, *, deadline: float | None = None) -> P.Frame:
        """Send one request and return its reply, resending up to `max_retries` times.

        Raises _LinkFailure when every try failed (bad CRC, no reply), the firmware answered with
        an ERROR, or the monotonic `deadline` passed."""
        s = self.settings.link
        name = P.MESSAGE_NAMES[msg_type]
        corrupted = timeouts = malformed = 0
        with self._lock:
            for attempt in range(s.max_retries + 1):
                if attempt:
                    self.retries += 1
                self._seq = (self._seq + 1) & 0xFF
                seq = self._seq
                bad_before = self._parser.bad_frames
                self._write(P.encode_frame(seq, msg_type, body))
                until = time.monotonic() + s.reply_timeout_s
                if deadline is not None:
                    until = min(until, deadline)
                reply = self._await_reply(seq, until)
                corrupted += self._parser.bad_frames - bad_before
                self._last_traffic = time.monotonic()
                if reply is None:
                    timeouts += 1
                    self._parser.reset()
                    if deadline is not None and time.monotonic() >= deadline:
                        break
                    continue
                if reply.type == P.ERROR:
                    try:
                        what = P.describe_error(reply.body)
                    except P.ProtocolError:
                        what = "a malformed error reply"
                    raise _LinkFailure(f"the robot refused {name}: {what}")
                try:
                    if reply.type != reply_type:
                        raise P.ProtocolError(f"{name} answered by {reply.name}")
                    P.check_body(reply)
                except P.ProtocolError as exc:
                    malformed += 1
                    log.debug("bad reply: %s", exc)
                    continue
                if attempt:
                    log.debug("%s needed %d resends (%d corrupted frames, %d timeouts)", name, attempt, corrupted, timeouts)
                return reply
        tries = attempt + 1
        raise _LinkFailure(
            f"no valid reply to {name} after {tries} tries ({corrupted} corrupted frames, {timeouts} timeouts, "
            f"{malformed} malformed replies)"
        )

    def _read_state(self, *, deadline: float | None = None, targets: np.ndarray | None = None) -> P.State:
        if targets is None:
            frame = self._call(P.READ_STATE, b"", P.STATE, deadline=deadline)
        else:
            frame = self._call(P.SET_TARGETS, P.encode_targets(targets), P.STATE, deadline=deadline)
        return P.decode_state(frame.body)

    def _heartbeat_loop(self) -> None:
        idle = self.settings.link.heartbeat_idle_s
        while not self._closed:
            time.sleep(idle / 2)
            if self._closed or time.monotonic() - self._last_traffic < idle:
                continue
            if not self._lock.acquire(timeout=idle):
                continue
            try:
                if not self._closed and time.monotonic() - self._last_traffic >= idle:
                    self._call(P.HEARTBEAT, b"", P.HEARTBEAT_REPLY)
            except Exception as exc:  # the main thread meets the same fault at its next request
                log.debug("heartbeat failed: %s", exc)
            finally:
                self._lock.release()

    def send_stop(self, mode: int | None = None) -> str | None:
        """Send STOP (default: the configured stop_mode) and wait for its acknowledgement.

        Never raises (a stop must not mask the error that caused it); bounded by STOP_BUDGET_S.
        Returns None when the robot acknowledged, else why not."""
        mode = P.STOP_MODES[self.settings.safety.stop_mode] if mode is None else mode
        if self._link_lost:
            return "the link is lost"
        try:
            if self._ser is None or not self._ser.is_open:
                return "the port is closed"
            self._call(P.STOP, bytes((mode,)), P.STOPPED, deadline=time.monotonic() + STOP_BUDGET_S)
            return None
        except BaseException as exc:  # noqa: BLE001 - includes a second Ctrl-C during the stop
            log.debug("could not stop the robot on %s: %s", self.port, exc)
            return str(exc) or type(exc).__name__

    # -------------------------------------------------------------- protocol

    def _obs(self) -> np.ndarray:
        bits = [(self._touch >> k) & 1 for k in range(N_TOUCH)]
        return np.array([*self._q, *bits], dtype=np.float64)

    def _absorb(self, state: P.State) -> None:
        self._state = state
        self._q = self._cal.counts_to_angle(state.positions)

    def reset(self, seed: int | None = None) -> np.ndarray:
        """Drive to the start pose (`start_u`) until reached or `reset_timeout_s`; robot time restarts at 0.

        A real robot cannot be teleported: the world is not reset, only the pose and the clocks."""
        if seed is not None:
            self.seed = seed
        self._check_open()
        s = self.spec.step
        self._run(s.start_u, min_s=0.0, timeout_s=s.reset_timeout_s, use_touch=False)
        self._touch = self._state.touch
        self._time_s = 0.0
        return self._obs()

    def observe(self) -> np.ndarray:
        self._check_open()
        with self._guard():
            self._absorb(self._read_state(deadline=time.monotonic() + self.settings.safety.state_deadline_s))
        return self._obs()

    def body_pose(self) -> np.ndarray:
        return np.full(7, np.nan)

    def execute(self, target_u: np.ndarray) -> StepResult:
        """Drive the joints toward target_u (J,) until an event ends the step (module docstring).

        reward: mm, mean of the two wheel travels minus their absolute difference."""
        self._check_open()
        s = self.spec.step
        start, end, reason, polls = self._run(target_u, min_s=s.min_step_s, timeout_s=s.timeout_s, use_touch=True)
        cal = self._cal
        mm = cal.mm_per_wheel_count
        d_left = P.wrap_diff(end.wheel_left, start.wheel_left, 32) * mm
        d_right = P.wrap_diff(end.wheel_right, start.wheel_right, 32) * mm
        travel = 0.5 * (d_left + d_right)
        reward = travel - abs(d_left - d_right)
        duration = P.wrap_diff(end.time_us, start.time_us, 32) / 1e6
        self._time_s += duration
        return StepResult(
            obs=self._obs(),
            reward=float(reward),
            progress=float(travel),
            duration_s=duration,
            end_reason=reason,
            body_pose=self.body_pose(),
            robot_time_s=self._time_s,
            substeps=polls,
        )

    def _run(self, target_u, *, min_s: float, timeout_s: float, use_touch: bool):
        """Set the targets once, then poll until an end rule fires. Returns (first state, last state, reason, polls)."""
        s, deadline_s = self.spec.step, self.settings.safety.state_deadline_s
        cal = self._cal
        u = np.asarray(target_u, dtype=np.float64)
        counts = cal.safe_counts(self.spec.u_to_angle(u))
        q_target = cal.counts_to_angle(counts)
        with self._guard():
            wall = time.monotonic()
            start = self._read_state(deadline=wall + deadline_s, targets=counts)
            self._absorb(start)
            last_fresh_wall, prev, prev_q = time.monotonic(), start, self._q
            touch = self._touch
            candidate, held = touch, 0
            still_us = 0
            polls = 0
            while True:
                self._pace(prev, last_fresh_wall)
                state = self._read_state(deadline=last_fresh_wall + deadline_s)
                now = time.monotonic()
                dt_us = P.wrap_diff(state.time_us, prev.time_us, 32)
                if dt_us <= 0:
                    if now - last_fresh_wall > deadline_s:
                        raise _LinkFailure(f"watchdog: no fresh state for {deadline_s:.2f} s (firmware clock stopped)")
                    continue
                self._ratio = 0.7 * self._ratio + 0.3 * min(100.0, max(0.05, dt_us / 1e6 / max(now - last_fresh_wall, 1e-4)))
                last_fresh_wall = now
                polls += 1
                self._absorb(state)
                q = self._q
                elapsed = P.wrap_diff(state.time_us, start.time_us, 32) / 1e6
                raw = state.touch
                candidate, held = debounce_touch(raw, touch, candidate, held)
                at_target = bool(np.all(np.abs(q - q_target) <= s.tolerance_rad))
                speed = np.abs(q - prev_q) / (dt_us / 1e6)
                still_us = 0 if at_target or np.any(speed > s.stall_velocity) else still_us + dt_us
                prev, prev_q = state, q
                if at_target and elapsed >= min_s:
                    reason = REACHED
                    break
                if use_touch and held >= s.debounce_polls:
                    touch = candidate
                    reason = TOUCH
                    break
                if still_us >= s.stall_s * 1e6:
                    reason = STALL
                    break
                if elapsed >= timeout_s:
                    reason = TIMEOUT
                    break
            if use_touch:
                self._touch = touch
        return start, prev, reason, polls

    def _pace(self, prev: P.State, prev_wall: float) -> None:
        """Sleep so that polls come every `poll_period_s` of robot time (robot/wall ratio estimated)."""
        wait = self.settings.link.poll_period_s / self._ratio - (time.monotonic() - prev_wall)
        if wait > 0:
            time.sleep(wait)

    def _guard(self):
        return _StopOnError(self)

    # ---------------------------------------------------------------- close

    def close(self) -> None:
        """Send STOP (stop_mode), close the port (idempotent, never raises)."""
        if self._closed:
            return
        self._closed = True
        try:
            atexit.unregister(self._atexit)
        except Exception:
            pass
        ser = getattr(self, "_ser", None)
        if ser is None:
            return
        try:
            failed = self.send_stop()
            if failed and not self._faulted:
                log.warning("could not stop the robot on %s: %s; its firmware watchdog relaxes it within %.1f s",
                            self.port, failed, self.settings.safety.firmware_watchdog_s)
        finally:
            try:
                ser.close()
            except Exception:
                pass



class _StopOnError:
    """Context: any exception inside a step (fault, Ctrl-C, SIGTERM) sends STOP first; link
    failures become RobotFault."""

    def __init__(self, robot: Real4LegRobot):
        self.robot = robot

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            return False
        robot = self.robot
        failed = robot.send_stop()
        if issubclass(exc_type, _LinkFailure):
            robot._faulted = True
            why = "link lost" if robot._link_lost else "no reply"
            outcome = "robot stopped" if failed is None else (
                f"STOP not acknowledged ({why}): the firmware watchdog relaxes the robot within "
                f"{robot.settings.safety.firmware_watchdog_s:.1f} s"
            )
            raise RobotFault(f"{robot.port}: {exc}; {outcome}") from None
        return False
