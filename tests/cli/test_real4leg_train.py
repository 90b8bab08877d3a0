"""`train --robot real4leg` through the real command line against `modelac emulate` on a pty:
a short run, and a session whose robot dies mid-run and is continued by `train --resume` on a
fresh emulator (DESIGN 2: "train --resume continues where the last flushed step left off")."""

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
from tests.backends.test_real4leg import ROBOT, Emulator
from tests.cli.test_real4leg_cli import error_lines
from tests.conftest import REPO, run_modelac
from tests.h5data import assert_same_datasets

SPEED = 8.0  # robot seconds per wall second: the driver paces itself by the firmware clock
CHECKPOINT_EVERY = 50
COMPARED = ("obs", "next_obs", "action", "reward", "duration_s", "end_reason", "episode")


def train_args(port: str, out, steps: int) -> list[str]:
    return ["train", "--robot", str(ROBOT), "--port", port, "--method", "modelac", "--steps", str(steps), "--seed", "0",
            "--out", str(out), "--checkpoint-every", str(CHECKPOINT_EVERY)]


def inspect_json(path) -> dict:
    result = run_modelac("inspect", path, "--json")
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


def checkpoint_steps(out) -> list[int]:
    return sorted(int(p.stem.split("-")[1]) for p in (out / "checkpoints").glob("step-*.h5"))


def flushed_steps(log_path) -> int:
    """Steps the log holds on disk now (the writer may be mid-flush: then 0)."""
    try:
        return read_log(log_path).n_steps
    except Exception:
        return 0


def test_a_short_train_run_through_the_emulator_writes_the_whole_run_folder(tmp_path):
    out = tmp_path / "run"
    with Emulator(tmp_path, speed=SPEED) as emu:
        result = run_modelac(*train_args(emu.port, out, 150), timeout=120)
        assert result.returncode == 0, result.stderr
        assert emu.events("targets") and not emu.events("out_of_range")
        assert emu.events()[-1]["event"] == "stop"
    log = inspect_json(out / "log.h5")
    assert log["n_steps"] == 150 and log["robot"] == "real4leg" and log["policy"] == "train:modelac"
    snap = inspect_json(out / "snapshot.h5")
    assert snap["kind"] == "snapshot" and snap["has_policy"] and snap["train_step"] == 150
    assert snap["robot"] == "real4leg" and snap["n_states"] > 0 and snap["n_transitions"] == 150
    assert (out / "curve.csv").read_text().strip()
    assert checkpoint_steps(out) == [50, 100, 150]


@pytest.mark.slow  # two emulated runs, a kill and a resume: make test-slow
def test_a_run_whose_robot_dies_resumes_on_a_fresh_robot_to_the_full_budget(tmp_path):
    out, steps = tmp_path / "run", 1000
    log_path = out / "log.h5"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    with Emulator(tmp_path, speed=SPEED) as emu:
        proc = subprocess.Popen([sys.executable, "-m", "modelac_cli", *train_args(emu.port, out, steps)],
                                stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
        # kill between checkpoints, so the resume must replay logged steps after the checkpoint
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and proc.poll() is None:
            saved = checkpoint_steps(out) if (out / "checkpoints").is_dir() else []
            n = flushed_steps(log_path) if saved else 0
            if saved and n > saved[-1]:
                break
            time.sleep(0.02)
        assert proc.poll() is None, f"train ended before the robot could be killed: {proc.stderr.read()}"
        emu.kill(signal.SIGKILL)
        _, stderr = proc.communicate(timeout=30)
    assert proc.returncode == 3, stderr
    (line,) = error_lines(stderr)  # besides it, stderr holds only the progress bar's last frame
    assert "Traceback" not in stderr and "WARNING" not in stderr
    assert line.startswith("modelac: error: robot fault:") and "serial link lost" in line
    broken = read_log(log_path)
    saved = checkpoint_steps(out)
    assert saved and saved[-1] <= broken.n_steps < steps, (saved, broken.n_steps)
    assert broken.n_steps > saved[-1], "the log ends on a checkpoint: the test did not exercise the replay"
    assert len(broken.runs) == 1

    with Emulator(tmp_path, speed=SPEED) as emu:
        result = run_modelac("train", "--resume", "--out", out, "--port", emu.port, timeout=120)
        assert result.returncode == 0, result.stderr
        assert emu.events("targets") and not emu.events("out_of_range")
        assert emu.events()[-1]["event"] == "stop"
    log = inspect_json(log_path)
    assert log["n_steps"] == steps and log["n_runs"] == 2 and log["robot"] == "real4leg"
    snap = inspect_json(out / "snapshot.h5")
    assert snap["train_step"] == steps and snap["has_policy"] and snap["n_transitions"] == steps
    resumed = read_log(log_path)
    assert resumed.runs[1]["start_step"] == broken.n_steps
    n = broken.n_steps
    for name in COMPARED:
        np.testing.assert_array_equal(resumed.steps[name][:n], broken.steps[name], err_msg=name)
    assert checkpoint_steps(out)[-1] == steps
    # the resumed learner is the one that saw all the steps in one go: replaying the log offline
    # (every drawn action checked against the logged one) gives the same snapshot
    again = tmp_path / "replayed"
    result = run_modelac("train", "--replay", log_path, "--out", again, "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["same_run"] is True
    assert_same_datasets(out / "snapshot.h5", again / "snapshot.h5")
