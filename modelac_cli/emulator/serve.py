"""The emulator's real-time loop: physics in step with wall time, frames answered as they come.

Physics advances in step with wall time times `speed` (1 = real time); when the machine cannot
keep up, robot time runs slower and the firmware clock in every STATE says so. With `lockstep`
the wall clock plays no part: each READ_STATE moves robot time on by one poll period
(emulator/firmware.py), so a run's robot-time trajectory is the same on a busy machine.
"""

from __future__ import annotations

import select
import time
from typing import Callable

from modelac_cli.backends.spec import RobotSpec
from modelac_cli.emulator.firmware import Faults, Firmware
from modelac_cli.emulator.lines import PtyLine, SocketLine
from modelac_cli.emulator.record import Recorder

MAX_CATCHUP_SUBSTEPS = 12
"""Substeps simulated at most between two looks at the line; beyond it robot time slips. Small, so
that a reply does not wait long behind physics: a frame can wait for two catch-ups, and at 48 a slow
or busy machine (2 cores shared with other work) took longer than the driver's 50 ms reply timeout
five times over and the driver stopped the robot (tests/cli/test_real4leg_*.py failed 2 in 11 under
two busy-loop processes; at 12, 21 of 21 of those and tests/backends/test_real4leg.py passed)."""
MAX_SELECT_WAIT_S = 0.02
"""Wall seconds the loop waits for bytes at most before it advances the physics again."""


def serve(real_spec: RobotSpec, sim_spec: RobotSpec, *, port: str = "pty", speed: float = 1.0, faults: Faults = Faults(),
          seed: int = 0, record_path: str | None = None, on_ready: Callable[[str], None] | None = None,
          should_stop: Callable[[], bool] | None = None, lockstep: bool = False) -> dict:
    """Emulate the serial robot `real_spec` with the pybullet robot `sim_spec` behind it until
    `should_stop()` or an exception (Ctrl-C, SIGTERM) ends it.

    port: "pty" or socket://HOST:PORT; speed: robot seconds per wall second; seed: of the fault
    draws; record_path: the JSON-lines record (record.py) or None. on_ready(url) is called once the
    line is open, with the path or URL a driver connects to; lockstep: robot time advances per
    READ_STATE, not with wall time (`speed` then plays no part). Returns counters of what happened."""
    record = Recorder(record_path)
    firmware = Firmware(real_spec, sim_spec, faults, record, seed=seed, lockstep=lockstep)
    line = PtyLine() if port == "pty" else SocketLine(port, record)
    record("ready", url=line.url, speed=speed, lockstep=lockstep)
    try:
        if on_ready is not None:
            on_ready(line.url)
        period = firmware.dt / speed  # wall seconds per substep
        t0 = time.monotonic()
        while should_stop is None or not should_stop():
            now = time.monotonic()
            due = int((now - t0) / period) - firmware.n_substeps
            if firmware.dead or lockstep:
                due = 0
            if due > MAX_CATCHUP_SUBSTEPS:  # cannot keep up: let robot time slip
                t0 += (due - MAX_CATCHUP_SUBSTEPS) * period
                due = MAX_CATCHUP_SUBSTEPS
            if due > 0:
                firmware.advance(due)
            wait = MAX_SELECT_WAIT_S if lockstep else t0 + (firmware.n_substeps + 1) * period - time.monotonic()
            fds = line.poll_fds()
            ready, _, _ = select.select(fds, [], [], min(max(wait, 0.0), MAX_SELECT_WAIT_S))
            for fd in ready:
                data = line.on_readable(fd)
                if data:
                    # answer with the physics caught up to now
                    late = int((time.monotonic() - t0) / period) - firmware.n_substeps
                    if late > 0 and not firmware.dead and not lockstep:
                        firmware.advance(min(late, MAX_CATCHUP_SUBSTEPS))
                    for reply in firmware.receive(data):
                        line.write(reply)
    finally:
        line.close()
        firmware.close()
        record.close()
    return {"frames": firmware.frames_seen, "robot_time_s": firmware.n_substeps * firmware.dt}
