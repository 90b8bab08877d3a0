"""The real four-legged robot over a serial link (DESIGN 2), behind the `Robot` protocol.

`Real4LegRobot` speaks robots/real4leg/PROTOCOL.md through a `SerialLink` (backends/serial_link.py:
requests, retries, heartbeats), so a device path (/dev/ttyUSB0), a pty path and
`socket://host:port` all work. The firmware only executes targets and reports state; the decision
step is the driver's: it sets the targets once, then polls the state every `poll_period_s` of robot
time and ends the step by the rules of backends/step_end.py, in robot time of the firmware clock:
    0 REACHED  every joint within `tolerance_rad` of its (clamped) target, after `min_step_s`,
    1 TOUCH    the touch vector changed and held `debounce_polls` consecutive polls,
    2 STALL    not at target and every joint slower than `stall_velocity` for `stall_s`,
    3 TIMEOUT  `timeout_s` of robot time.
Reward (DESIGN 1, real robot): with dL, dR the travel of the left and right measuring wheels during
the step in mm, r = (dL + dR) / 2 - |dL - dR| (task forward; the other tasks from the same wheels:
tasks.wheel_score). The body pose is unknown: NaN.

Safety (backends/serial_safety.py):
- every target is clamped to the calibrated joint limits before it is encoded (`Calibration.safe_counts`);
- watchdog: no fresh state (the firmware clock advanced) within `state_deadline_s` of wall time
  ends the step, sends STOP and raises RobotFault; so does a lost link or a request that got no
  valid reply after `max_retries` resends (bad CRC, lost reply);
- STOP (`stop_mode`, relax by default) is sent on every error and interrupt inside a step
  (including KeyboardInterrupt and the SIGTERM exception of the CLI), on `close()` (idempotent,
  never raises) and at interpreter exit (atexit);
- the link's heartbeat thread keeps the firmware watchdog fed while the host thinks between steps.
"""

from __future__ import annotations

import atexit
import logging
import time

import numpy as np

from modelac_cli.backends import protocol as P
from modelac_cli.backends.base import RobotLifecycle, StepResult
from modelac_cli.backends.serial_link import LinkFailure, SerialLink
from modelac_cli.backends.serial_safety import StopOnError, stop_at_exit
from modelac_cli.backends.spec import N_TOUCH, RobotSpec
from modelac_cli.backends.step_end import StepEnd
from modelac_cli.errors import InputError, RobotFault
from modelac_cli.tasks import Rules, wheel_score

log = logging.getLogger("modelac.real4leg")

STOP_BUDGET_S = 0.5
"""Wall seconds a STOP may take to be acknowledged before the driver gives up on it."""


def build(spec: RobotSpec, *, seed: int = 0, gui: bool = False, port: str | None = None) -> Real4LegRobot:
    """The registry's way in (backends/registry.py): the robot on the serial port `port` (needed)."""
    if not port:
        raise InputError(f"robot {spec.name!r} is driven over a serial link: give --port DEVICE or a pyserial URL")
    return Real4LegRobot(spec, port=port, seed=seed)


class Real4LegRobot(RobotLifecycle):
    """The serial robot. Observation (J + 4,): joint angles in rad from the servo counts, then the
    debounced touch bits FL, FR, BL, BR. Robot time: the firmware clock, seconds since reset."""

    def __init__(self, spec: RobotSpec, *, port: str, seed: int = 0):
        if spec.serial is None:
            raise InputError(f"robot {spec.name!r} is not a serial robot")
        if spec.n_joints != P.N_JOINTS:
            raise InputError(f"robot {spec.name!r}: the protocol carries {P.N_JOINTS} joints, the spec has {spec.n_joints}")
        self.spec = spec
        self._rules = Rules.of(spec.reward)
        self.seed = seed
        self.port = port
        self._cal = P.Calibration.from_settings(spec.serial.calibration, spec.serial.safety)
        self.faulted = False
        """A fault was raised and its message already says whether STOP got through."""
        self._ratio = 1.0  # robot seconds per wall second, estimated from the polls
        self.link = SerialLink(port, spec.serial.link)
        self._closed = False
        self._atexit = stop_at_exit(self)
        try:
            hello = self.link.call(P.HEARTBEAT, b"", P.HEARTBEAT_REPLY)
            info = P.decode_heartbeat_reply(hello.body)
            if info.version != P.PROTOCOL_VERSION or info.n_joints != spec.n_joints:
                raise LinkFailure(
                    f"firmware speaks protocol {info.version} with {info.n_joints} joints; "
                    f"this driver needs protocol {P.PROTOCOL_VERSION} with {spec.n_joints}"
                )
            self._touch = 0
            self._q = np.zeros(spec.n_joints)
            self._state = self.link.read_state()
            self._time_s = 0.0
        except LinkFailure as exc:
            self.faulted = True
            self.close()
            raise RobotFault(f"{port}: {exc}") from None
        except BaseException:
            self.close()
            raise
        self.link.start_heartbeat()

    @property
    def retries(self) -> int:
        """Requests resent so far (bad CRC, lost reply): a measure of link quality."""
        return self.link.retries

    def send_stop(self, mode: int | None = None) -> str | None:
        """Send STOP (default: the configured stop_mode) and wait for its acknowledgement.

        Never raises (a stop must not mask the error that caused it); bounded by STOP_BUDGET_S.
        Returns None when the robot acknowledged, else why not."""
        mode = P.STOP_MODES[self.spec.serial.safety.stop_mode] if mode is None else mode
        if self.link.lost:
            return "the link is lost"
        try:
            if not self.link.is_open:
                return "the port is closed"
            self.link.call(P.STOP, bytes((mode,)), P.STOPPED, deadline=time.monotonic() + STOP_BUDGET_S)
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
        with StopOnError(self):
            self._absorb(self.link.read_state(deadline=time.monotonic() + self.spec.serial.safety.state_deadline_s))
        return self._obs()

    def body_pose(self) -> np.ndarray:
        return np.full(7, np.nan)

    def execute(self, target_u: np.ndarray) -> StepResult:
        """Drive the joints toward target_u (J,) until an event ends the step (module docstring).

        reward: the robot's task measured by the wheels (tasks.wheel_score); forward: mm, mean of
        the two wheel travels minus their absolute difference."""
        self._check_open()
        s = self.spec.step
        start, end, reason, polls = self._run(target_u, min_s=s.min_step_s, timeout_s=s.timeout_s, use_touch=True)
        mm = self._cal.mm_per_wheel_count
        d_left = P.wrap_diff(end.wheel_left, start.wheel_left, 32) * mm
        d_right = P.wrap_diff(end.wheel_right, start.wheel_right, 32) * mm
        reward, progress = wheel_score(self.spec.task, self._rules, d_left, d_right, self.spec.serial.calibration.track_width_m)
        duration = P.wrap_diff(end.time_us, start.time_us, 32) / 1e6
        self._time_s += duration
        return StepResult(
            obs=self._obs(),
            reward=float(reward),
            progress=float(progress),
            duration_s=duration,
            end_reason=reason,
            body_pose=self.body_pose(),
            robot_time_s=self._time_s,
            substeps=polls,
        )

    def _run(self, target_u, *, min_s: float, timeout_s: float, use_touch: bool):
        """Set the targets once, then poll until an end rule fires. Returns (first state, last state, reason, polls)."""
        s, deadline_s = self.spec.step, self.spec.serial.safety.state_deadline_s
        cal, link = self._cal, self.link
        counts = cal.safe_counts(self.spec.u_to_angle(np.asarray(target_u, dtype=np.float64)))
        q_target = cal.counts_to_angle(counts)
        with StopOnError(self):
            wall = time.monotonic()
            start = link.read_state(deadline=wall + deadline_s, targets=counts)
            self._absorb(start)
            last_fresh_wall, prev, prev_q = time.monotonic(), start, self._q
            end = StepEnd(self._touch, min_elapsed=min_s * 1e6, debounce=s.debounce_polls, stall_after=s.stall_s * 1e6,
                          timeout_after=timeout_s * 1e6, use_touch=use_touch)
            polls = 0
            while True:
                self._pace(prev, last_fresh_wall)
                state = link.read_state(deadline=last_fresh_wall + deadline_s)
                now = time.monotonic()
                dt_us = P.wrap_diff(state.time_us, prev.time_us, 32)
                if dt_us <= 0:
                    if now - last_fresh_wall > deadline_s:
                        raise LinkFailure(f"watchdog: no fresh state for {deadline_s:.2f} s (firmware clock stopped)")
                    continue
                self._ratio = 0.7 * self._ratio + 0.3 * min(100.0, max(0.05, dt_us / 1e6 / max(now - last_fresh_wall, 1e-4)))
                last_fresh_wall = now
                polls += 1
                self._absorb(state)
                q = self._q
                at_target = bool(np.all(np.abs(q - q_target) <= s.tolerance_rad))
                moving = bool(np.any(np.abs(q - prev_q) / (dt_us / 1e6) > s.stall_velocity))
                prev, prev_q = state, q
                reason = end.update(P.wrap_diff(state.time_us, start.time_us, 32), dt_us, at_target, moving, state.touch)
                if reason is not None:
                    break
            if use_touch:
                self._touch = end.touch
        return start, prev, reason, polls

    def _pace(self, prev: P.State, prev_wall: float) -> None:
        """Sleep so that polls come every `poll_period_s` of robot time (robot/wall ratio estimated)."""
        wait = self.spec.serial.link.poll_period_s / self._ratio - (time.monotonic() - prev_wall)
        if wait > 0:
            time.sleep(wait)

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
        link = getattr(self, "link", None)
        if link is None:
            return
        link.stop_heartbeat()
        try:
            failed = self.send_stop()
            if failed and not self.faulted:
                log.warning("could not stop the robot on %s: %s; its firmware watchdog relaxes it within %.1f s",
                            self.port, failed, self.spec.serial.safety.firmware_watchdog_s)
        finally:
            link.close()
