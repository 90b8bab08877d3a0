"""`collect --robot real4leg` through the real command line against `modelac emulate` on a pty."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from modelac_cli.store.episode_log import read_log
from tests.backends.test_real4leg import CAL, ROBOT, SETTINGS, SPEC, Emulator
from tests.conftest import REPO, run_modelac


NO_HANG_S = 20.0
"""Wall seconds within which a command facing a dead robot has stopped: a bound on hanging, not
on speed (the deadlines themselves are tested without the wall clock)."""


def start_collect(port, out, steps, *extra, debug_log=False):
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    if debug_log:
        env["MODELAC_LOG_LEVEL"] = "DEBUG"
    cmd = [sys.executable, "-m", "modelac_cli", "collect", "--robot", str(ROBOT), "--port", port, "--policy", "random",
           "--steps", str(steps), "--seed", "1", "--out", str(out), *map(str, extra)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.startswith("modelac: error:")]


def flushed_counts(stderr: str) -> list[int]:
    return [int(line.split()[2]) for line in stderr.splitlines() if line.startswith("modelac.store: flushed")]


def wait_for_flush(out, min_steps: int, proc, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and proc.poll() is None:
        if out.exists():
            try:
                if read_log(out).n_steps >= min_steps:
                    return
            except Exception:
                pass
        time.sleep(0.1)
    raise AssertionError(f"collect never flushed {min_steps} steps (exit {proc.poll()})")


def test_collect_200_steps_through_the_emulator_then_inspect(tmp_path):
    out = tmp_path / "real.h5"
    with Emulator(tmp_path) as emu:
        result = run_modelac("collect", "--robot", str(ROBOT), "--port", emu.port, "--policy", "random", "--steps", 200,
                             "--seed", 0, "--out", out, "--json", timeout=120)
        assert result.returncode == 0, result.stderr
        summary = json.loads(result.stdout)
        info = json.loads(run_modelac("inspect", out, "--json").stdout)
        assert info["n_steps"] == 200 and info["robot"] == "real4leg" and info["reward_unit"] == "mm"
        assert summary["n_steps"] == 200 and summary["robot_time_s"] > 0
        log = read_log(out)
        assert np.all(np.isnan(log.steps["body_pose"]))
        assert sum(info["end_reasons"].values()) == 200 and info["end_reasons"]["touch"] > 0
        # The commands on the wire: the reset to the start pose, then each step's pose, exactly the
        # log's. Resends of a request answered late (a loaded machine) are merged: how many
        # SET_TARGETS frames arrive depends on the machine's speed, what they command does not.
        commands = emu.commands()
        expected = [SPEC.step.start_u, *log.steps["target_u"]]
        assert [c["counts"] for c in commands] == [CAL.safe_counts(SPEC.u_to_angle(u)).tolist() for u in expected]
        assert all(e["in_range"] for e in emu.events("targets")) and not emu.events("out_of_range")
        assert emu.events()[-1]["event"] == "stop"  # the run ended by stopping the robot


def test_collect_survives_a_noisy_link(tmp_path):
    out = tmp_path / "noisy.h5"
    with Emulator(tmp_path, "--corrupt-rate", 0.05, "--drop-rate", 0.02, "--seed", 1) as emu:
        result = run_modelac("collect", "--robot", str(ROBOT), "--port", emu.port, "--steps", 100, "--out", out, timeout=120)
        assert result.returncode == 0, result.stderr
        assert emu.events("corrupted") and emu.events("dropped"), "no fault was injected; the test tested nothing"
        commands = emu.commands()  # a lost or damaged reply to SET_TARGETS makes the link resend it
    log = read_log(out)
    assert log.n_steps == 100
    expected = [SPEC.step.start_u, *log.steps["target_u"]]
    assert [c["counts"] for c in commands] == [CAL.safe_counts(SPEC.u_to_angle(u)).tolist() for u in expected]
    q = log.steps["next_obs"][:, :8]  # a corrupted state taken as good would show wild angles
    assert np.all(q >= CAL.limit_lo_rad - 0.3) and np.all(q <= CAL.limit_hi_rad + 0.3)


def test_a_link_too_noisy_to_use_is_a_robot_fault_in_one_line(tmp_path):
    out = tmp_path / "hopeless.h5"
    with Emulator(tmp_path, "--corrupt-rate", 0.9, "--seed", 2) as emu:
        result = run_modelac("collect", "--robot", str(ROBOT), "--port", emu.port, "--steps", 200, "--out", out, timeout=120)
    assert result.returncode == 3, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("modelac: error: robot fault:") and "corrupted frames" in line


@pytest.mark.parametrize("how", ["killed", "silent"])
def test_an_emulator_that_dies_mid_run_stops_the_driver_in_time_and_the_log_keeps_its_steps(tmp_path, how):
    out = tmp_path / f"{how}.h5"
    args = ("--die-after", 2.5) if how == "silent" else ()
    with Emulator(tmp_path, *args) as emu:
        proc = start_collect(emu.port, out, 5000, debug_log=True)
        if how == "killed":
            wait_for_flush(out, 20, proc)
            emu.kill(signal.SIGKILL)
            died = time.monotonic()
        else:
            assert emu.wait_for("dead", timeout_s=30), "the emulator never went silent"
            died = time.monotonic()
        _, stderr = proc.communicate(timeout=30)
        took = time.monotonic() - died
    assert proc.returncode == 3, stderr
    # no hang: collect stopped on its own. How soon the driver gives up is the link's deadline,
    # checked on a clock the test owns (tests/backends/test_serial_link_deadlines.py); here the
    # wall clock also counts the exit, which a loaded machine stretches (2.07 s once, at load 8)
    assert took < NO_HANG_S, f"collect took {took:.2f} s to stop after the robot died"
    (line,) = error_lines(stderr)
    assert line.startswith("modelac: error: robot fault:")
    assert ("serial link lost" if how == "killed" else "no valid reply") in line
    assert "Traceback" not in stderr and "WARNING" not in stderr
    info = run_modelac("inspect", out, "--json")
    assert info.returncode == 0, info.stderr
    flushed = flushed_counts(stderr)
    assert flushed and json.loads(info.stdout)["n_steps"] >= flushed[-1] > 0


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_to_collect_stops_the_robot_before_exit(tmp_path, sig, code):
    out = tmp_path / "interrupted.h5"
    with Emulator(tmp_path) as emu:
        proc = start_collect(emu.port, out, 5000)
        wait_for_flush(out, 10, proc)
        n_targets = len(emu.events("targets"))
        proc.send_signal(sig)
        _, stderr = proc.communicate(timeout=30)
        assert proc.returncode == code, stderr
        rows = emu.events()
        last_target = max(i for i, r in enumerate(rows) if r["event"] == "targets")
        assert n_targets > 10
        assert [r["event"] for r in rows[last_target + 1 :]][:1] == ["stop"], rows[-3:]
    assert read_log(out).n_steps > 0


def test_real4leg_without_a_port_is_a_usage_error_in_one_line(tmp_path):
    result = run_modelac("collect", "--robot", "real4leg", "--steps", 5, "--out", tmp_path / "x.h5")
    assert result.returncode == 2
    assert result.stderr.strip().count("\n") == 0 and "--port" in result.stderr
    assert not (tmp_path / "x.h5").exists()


def test_a_port_that_does_not_exist_is_a_usage_error_in_one_line(tmp_path):
    result = run_modelac("collect", "--robot", str(ROBOT), "--port", tmp_path / "no-such-tty", "--steps", 5, "--out", tmp_path / "x.h5")
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().count("\n") == 0 and "serial port" in result.stderr
