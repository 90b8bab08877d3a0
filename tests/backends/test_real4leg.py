"""The real4leg driver against the emulated firmware on a pty, the pybullet crawler behind it.

Every test runs the real `modelac emulate` in a subprocess and asserts on what the emulator saw
(its --record file): the driver side can claim anything, the record is what went over the wire.
"""

from __future__ import annotations

import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import serial

from modelac_cli.backends import protocol as P
from modelac_cli.backends.base import REACHED, TIMEOUT
from modelac_cli.backends.real4leg import Real4LegRobot
from modelac_cli.backends.spec import load_robot
from modelac_cli.errors import RobotFault

REPO = Path(__file__).resolve().parents[2]
SLACK = 8.0
"""How many times longer than the real robot's the tests' wall-clock link deadlines are."""


def slack_robot_folder() -> Path:
    """robots/real4leg with its wall-clock deadlines (reply timeout, host state deadline, firmware
    watchdog) SLACK times longer, in a temporary folder also called real4leg.

    Over the wire the emulator is a process that competes for the CPU with everything else: on
    a loaded machine (two CPU hogs beside the test workers) it missed the real robot's 5 x 50 ms
    of retries now and then, and the driver, rightly for a real robot, stopped with a RobotFault
    (9 tests failed so at load average 6). These tests are about what crosses the wire, so they
    give the line room; the deadlines' timing itself is tested on a clock the tests own
    (test_serial_link_deadlines.py). Each process makes its own copy, removed at exit."""
    import atexit
    import re
    import shutil
    import tempfile

    root = Path(tempfile.mkdtemp(prefix="modelac-real4leg-slack-"))
    atexit.register(shutil.rmtree, root, ignore_errors=True)
    folder = root / "real4leg"
    shutil.copytree(REPO / "robots" / "real4leg", folder)
    toml = folder / "robot.toml"
    text = toml.read_text()
    for key in ("state_deadline_s", "firmware_watchdog_s", "reply_timeout_s"):
        text, n = re.subn(rf"^({key} = )([0-9.]+)", lambda m: f"{m.group(1)}{float(m.group(2)) * SLACK:g}", text, flags=re.M)
        assert n == 1, key
    toml.write_text(text)
    return folder


ROBOT = slack_robot_folder()
"""The robot folder every emulator test drives (and its emulator emulates): `--robot ROBOT`."""
SPEC = load_robot(str(ROBOT))
SETTINGS = SPEC.serial
CAL = P.Calibration.from_settings(SETTINGS.calibration, SETTINGS.safety)
TARGETS = SPEC.poses.targets_u
GAIT = (6, 7)  # the crawler's rowing gait (tests/backends/test_crawler.py)
SPEED = 2.0
"""Emulator robot seconds per wall second in the tests: 2, not 4, so that the pybullet robot behind
the wire needs half the CPU to keep up on a loaded machine (robot time slips when it cannot, and
the driver's polls then fall later in the gait)."""
_ids = itertools.count()


class Emulator:
    """`modelac emulate --port pty|socket://...` in a subprocess; `port` is what a driver opens."""

    def __init__(self, folder: Path, *args, port: str = "pty", speed: float = SPEED):
        n = next(_ids)
        self.record = folder / f"emulator-{n}.jsonl"
        self.stderr_path = folder / f"emulator-{n}.stderr"
        cmd = [sys.executable, "-m", "modelac_cli", "emulate", "--port", port, "--speed", str(speed),
               "--robot", str(ROBOT), "--record", str(self.record), *map(str, args)]
        env = {**os.environ, "PYTHONPATH": str(REPO)}
        with open(self.stderr_path, "w") as err:
            self.proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=err, text=True, env=env)
        self.port = self.proc.stdout.readline().strip()
        assert self.port, f"emulator did not start: {self.stderr_path.read_text()}"

    def events(self, kind: str | None = None) -> list[dict]:
        if not self.record.exists():
            return []
        rows = [json.loads(line) for line in self.record.read_text().splitlines() if line.strip()]
        return [r for r in rows if kind is None or r["event"] == kind]

    def commands(self, since: int = 0) -> list[dict]:
        """The `targets` events from the `since`-th on, each resend merged into the command it
        repeats. The number of SET_TARGETS frames on the wire depends on the machine's speed: a
        reply later than `reply_timeout_s` of wall time (a loaded machine) makes the link resend
        the request, under a new seq and with nothing sent between, and the emulator executes and
        records the copy too (issue 29: 204 targets for 201 commands). A resend is told by its
        frame number, the one after the previous event's, and equal counts; a new command always
        comes after at least one READ_STATE of the step before."""
        out = []
        for event in self.events("targets")[since:]:
            if out and event["frame"] == out[-1]["frame"] + 1 and event["counts"] == out[-1]["counts"]:
                out[-1] = {**event, "resends": out[-1]["resends"] + 1}
            else:
                out.append({**event, "resends": 0})
        return out

    def wait_for(self, kind: str, timeout_s: float = 5.0) -> list[dict]:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            found = self.events(kind)
            if found:
                return found
            time.sleep(0.02)
        return []

    def kill(self, sig=signal.SIGKILL) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
        self.proc.wait(timeout=10)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.kill(signal.SIGTERM)


@pytest.fixture(scope="module")
def emulator(tmp_path_factory):
    with Emulator(tmp_path_factory.mktemp("emu")) as emu:
        yield emu


@pytest.fixture
def robot(emulator):
    r = Real4LegRobot(SPEC, port=emulator.port, seed=0)
    yield r
    r.close()


def events_after_last(emu: Emulator, kind: str) -> list[dict]:
    rows = emu.events()
    last = max((i for i, r in enumerate(rows) if r["event"] == kind), default=-1)
    return rows[last + 1 :]


def test_a_gait_through_the_emulator_moves_forward_by_its_wheels(tmp_path):
    # In lockstep (each READ_STATE moves robot time on by one poll period) the gait's robot-time
    # trajectory does not depend on the machine's load: at 2x real time the same 150 steps gave
    # 290-497 mm/s on an idle or lightly loaded machine and -170 mm/s beside four CPU-bound
    # processes on 2 cores (polls fell late in the gait). 150 steps are about 5 s of robot time.
    # The driver's pacing (sleep until the next poll is due by a robot/wall ratio it estimates)
    # assumes a clock that runs on its own; on a lockstep clock every sleep only lowers the
    # estimate (to its floor: 72 s for this test), and a poll is due at once, so it is skipped.
    with Emulator(tmp_path, "--lockstep") as emulator:
        robot = Real4LegRobot(SPEC, port=emulator.port, seed=0)
        robot._pace = lambda *_: None
        robot.reset(0)
        n_before = len(emulator.events("targets"))
        results = [robot.execute(TARGETS[GAIT[i % 2]]) for i in range(150)]
        robot.close()
    assert emulator.events("ready")[0]["lockstep"] is True
    for r in results:
        assert r.obs.shape == (SPEC.obs_dim,)
        assert set(r.obs[-4:]) <= {0.0, 1.0}
        assert np.all(np.isnan(r.body_pose)) and r.body_pose.shape == (7,)
        assert 0 <= r.end_reason <= TIMEOUT and r.duration_s > 0 and r.substeps >= 1
        # robot time moves on by one poll period (to the physics' substep) per poll
        assert r.duration_s == pytest.approx(r.substeps * SETTINGS.link.poll_period_s, abs=1.5 / 240)
    times = [r.robot_time_s for r in results]
    np.testing.assert_allclose(times, np.cumsum([r.duration_s for r in results]), atol=1e-6)
    reward = sum(r.reward for r in results)
    speed = reward / times[-1]
    assert speed > 100.0, f"gait {GAIT} moved {speed:.0f} mm/s by the wheels"
    # wheel reward against the simulated body's true travel (the emulator records it)
    start = emulator.events("targets")[n_before]
    stop = emulator.events("stop")[-1]
    travel_mm = 1000.0 * np.hypot(stop["body_x"] - start["body_x"], stop["body_y"] - start["body_y"])
    assert 0.5 * travel_mm < reward <= 1.05 * travel_mm, (reward, travel_mm)


def test_targets_outside_the_limits_never_reach_the_wire(robot, emulator):
    robot.reset(0)
    wild = [np.full(8, -1.0), np.full(8, 2.0), np.zeros(8), np.ones(8), np.array([np.nan, 5, -5, 1e6, -1e6, 0.5, 1.01, -0.01])]
    n_before = len(emulator.events("targets"))
    for u in wild:
        robot.execute(u)
    sent = emulator.commands(n_before)
    assert len(sent) == len(wild)
    assert all(e["in_range"] for e in sent) and not emulator.events("out_of_range")
    lo, hi = CAL.count_limits()
    at_limit = np.array([e["counts"] for e in sent[:4]])
    assert np.all((at_limit == lo) | (at_limit == hi)), "clamped targets should sit on the calibrated limits"


def test_the_emulator_refuses_and_records_an_out_of_range_target(emulator):
    """The check the previous test relies on: an unclamped target is caught and refused."""
    lo, _ = CAL.count_limits()
    bad = lo.copy()
    bad[3] -= 50
    with serial.serial_for_url(emulator.port, timeout=0.5) as link:
        link.write(P.encode_frame(77, P.SET_TARGETS, P.encode_targets(bad)))
        parser, frames = P.FrameParser(), []
        deadline = time.monotonic() + 2.0
        while not frames and time.monotonic() < deadline:
            frames = parser.feed(link.read(link.in_waiting or 1))
    assert frames and frames[0].type == P.ERROR and frames[0].seq == 77
    assert P.decode_error(frames[0].body) == (P.ERR_TARGET_OUT_OF_RANGE, P.SET_TARGETS)
    (record,) = emulator.events("out_of_range")[-1:]
    assert record["counts"] == bad.tolist() and record["joints"] == [3]


def test_close_sends_one_stop_and_is_idempotent(emulator):
    robot = Real4LegRobot(SPEC, port=emulator.port)
    robot.execute(TARGETS[0])
    robot.close()
    robot.close()
    tail = events_after_last(emulator, "targets")
    assert [e["event"] for e in tail] == ["stop"] and tail[0]["mode"] == "relax"
    with pytest.raises(RuntimeError):
        robot.execute(TARGETS[1])


def test_an_interrupt_inside_a_step_sends_stop_before_it_propagates(emulator, monkeypatch):
    robot = Real4LegRobot(SPEC, port=emulator.port)
    calls = {"n": 0}
    real_pace = robot._pace

    def pace_then_interrupt(*args):
        calls["n"] += 1
        if calls["n"] == 2:
            raise KeyboardInterrupt
        real_pace(*args)

    monkeypatch.setattr(robot, "_pace", pace_then_interrupt)
    with pytest.raises(KeyboardInterrupt):
        robot.execute(TARGETS[1])
    tail = events_after_last(emulator, "targets")  # before close(): the step itself stopped the robot
    assert [e["event"] for e in tail] == ["stop"]
    robot.close()


def test_heartbeats_keep_the_firmware_watchdog_quiet_while_the_host_thinks(emulator):
    robot = Real4LegRobot(SPEC, port=emulator.port)
    robot.execute(TARGETS[0])
    n_watchdog = len(emulator.events("watchdog"))
    time.sleep(3 * SETTINGS.safety.firmware_watchdog_s)  # the host thinks; the heartbeat thread talks
    robot.execute(TARGETS[1])
    assert len(emulator.events("watchdog")) == n_watchdog
    # a host that vanishes without a word: the firmware relaxes on its own
    robot._closed = True  # no STOP from close() ...
    robot.link.close()  # ... and no more heartbeats
    time.sleep(SETTINGS.safety.firmware_watchdog_s + 0.5)
    assert len(emulator.events("watchdog")) == n_watchdog + 1
    assert [e["event"] for e in events_after_last(emulator, "targets")] == ["watchdog"]


def test_a_firmware_that_goes_silent_trips_the_watchdog_within_its_deadline(tmp_path):
    with Emulator(tmp_path, "--die-after-frames", 40) as emu:
        robot = Real4LegRobot(SPEC, port=emu.port)
        started = time.monotonic()
        with pytest.raises(RobotFault) as info:
            for _ in range(100):
                t0 = time.monotonic()
                robot.execute(TARGETS[GAIT[0]])
        failed_after = time.monotonic() - t0
        robot.close()
        assert emu.events("dead"), "the emulator never went dead; the test did not test anything"
        # no hang: the failing step ends on its own. The deadline's timing is checked on a clock the
        # test owns (test_serial_link_deadlines.py); a loaded machine stretches the wall clock here
        assert time.monotonic() - started < 60
        assert failed_after < 20, failed_after
        assert "no valid reply" in str(info.value) and "timeouts" in str(info.value)


def test_corrupted_and_lost_replies_are_detected_and_retried(tmp_path):
    with Emulator(tmp_path, "--corrupt-rate", 0.15, "--drop-rate", 0.05, "--seed", 3) as emu:
        robot = Real4LegRobot(SPEC, port=emu.port)
        results = [robot.execute(TARGETS[GAIT[i % 2]]) for i in range(30)]
        robot.close()
        assert len(emu.events("corrupted")) > 5 and len(emu.events("dropped")) > 0
        assert robot.retries >= len(emu.events("corrupted")) // 2
        q = np.array([r.obs[:8] for r in results])  # a corrupted frame taken as good shows wild angles
        assert np.all(q >= CAL.limit_lo_rad - 0.3) and np.all(q <= CAL.limit_hi_rad + 0.3)
        assert all(set(r.obs[-4:]) <= {0.0, 1.0} and 0.0 < r.duration_s <= SPEC.step.timeout_s + 0.1 for r in results)


def test_a_socket_url_works_like_a_pty(tmp_path):
    with Emulator(tmp_path, port="socket://127.0.0.1:0") as emu:
        assert emu.port.startswith("socket://127.0.0.1:")
        robot = Real4LegRobot(SPEC, port=emu.port)
        robot.reset(0)
        results = [robot.execute(TARGETS[GAIT[i % 2]]) for i in range(10)]
        robot.close()
        assert len(results) == 10 and any(r.end_reason != REACHED or r.duration_s >= SPEC.step.min_step_s for r in results)
        assert emu.events("client") and emu.events("stop")


def test_a_program_that_exits_without_close_still_stops_the_robot(emulator):
    script = (
        "import sys\n"
        "from modelac_cli.backends.spec import load_robot\n"
        "from modelac_cli.backends.real4leg import Real4LegRobot\n"
        "spec = load_robot(sys.argv[2])\n"
        "robot = Real4LegRobot(spec, port=sys.argv[1])\n"
        "robot.execute(spec.poses.targets_u[2])\n"
        "sys.exit(0)  # no close(): atexit must stop the robot\n"
    )
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    done = subprocess.run([sys.executable, "-c", script, emulator.port, str(ROBOT)], env=env, capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert [e["event"] for e in events_after_last(emulator, "targets")] == ["stop"]
