"""What keeps a serial robot safe when the host fails: STOP on every way out of a step or a program.

`StopOnError` wraps every exchange of a step: any exception inside (a link failure, Ctrl-C, the
CLI's SIGTERM exception) sends STOP first; a link failure then becomes a `RobotFault` whose one line
says whether the robot acknowledged the STOP or its firmware watchdog will relax it. `stop_at_exit`
registers a robot's `close()` (which sends STOP) with atexit, holding only a weak reference.
The third guard, targets clamped to the calibrated limits, is `protocol.Calibration.safe_counts`.
"""

from __future__ import annotations

import atexit
import weakref
from typing import Callable

from modelac_cli.backends.serial_link import LinkFailure
from modelac_cli.errors import RobotFault


class StopOnError:
    """Context of one step of `robot` (a Real4LegRobot): any exception inside sends STOP first;
    a LinkFailure becomes a RobotFault."""

    def __init__(self, robot):
        self.robot = robot

    def __enter__(self):
        return self

    def __exit__(self, exc_type, exc, tb):
        if exc_type is None:
            return False
        robot = self.robot
        failed = robot.send_stop()
        if issubclass(exc_type, LinkFailure):
            robot.faulted = True
            why = "link lost" if robot.link.lost else "no reply"
            outcome = "robot stopped" if failed is None else (
                f"STOP not acknowledged ({why}): the firmware watchdog relaxes the robot within "
                f"{robot.spec.serial.safety.firmware_watchdog_s:.1f} s"
            )
            raise RobotFault(f"{robot.port}: {exc}; {outcome}") from None
        return False


def _close_if_alive(ref: weakref.ref) -> None:
    robot = ref()
    if robot is not None:
        robot.close()


def stop_at_exit(robot) -> Callable[[], None]:
    """Register robot.close() to run at interpreter exit; returns what to `atexit.unregister`."""
    hook = lambda ref=weakref.ref(robot): _close_if_alive(ref)  # noqa: E731
    atexit.register(hook)
    return hook
