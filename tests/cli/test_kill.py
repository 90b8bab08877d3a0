"""A killed writer never corrupts an experience log (DESIGN 3, 6)."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from modelac_cli.store.episode_log import read_log
from tests.conftest import REPO, run_modelac

STEPS = 4000
KILLS = 12


def start_collect(out):
    env = {**os.environ, "PYTHONPATH": str(REPO), "MODELAC_LOG_LEVEL": "DEBUG"}
    cmd = [sys.executable, "-m", "modelac_cli", "collect", "--policy", "random", "--steps", str(STEPS), "--seed", "5", "--out", str(out)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)


def flushed_counts(stderr_text):
    return [int(line.split()[2]) for line in stderr_text.splitlines() if line.startswith("modelac.store: flushed")]


@pytest.mark.slow  # 12 kills at random moments of a 4000-step run: make test-slow
def test_sigkill_at_random_moments_leaves_a_readable_log(tmp_path):
    reference = tmp_path / "reference.h5"
    assert run_modelac("collect", "--policy", "random", "--steps", 1500, "--seed", 5, "--out", reference).returncode == 0
    ref = read_log(reference)
    rng = np.random.default_rng(2024)
    seen = []
    for k in range(KILLS):
        out = tmp_path / f"killed-{k}.h5"
        proc = start_collect(out)
        deadline = time.monotonic() + 60
        while not out.exists() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert out.exists(), "collect never created its log"
        time.sleep(float(rng.uniform(0.0, 2.0)))
        proc.send_signal(signal.SIGKILL)
        _, stderr = proc.communicate(timeout=30)
        assert proc.returncode == -signal.SIGKILL
        flushed = flushed_counts(stderr)
        last_flush = flushed[-1] if flushed else 0
        result = run_modelac("inspect", out, "--json")
        assert result.returncode == 0, result.stderr
        n = json.loads(result.stdout)["n_steps"]
        # every step reported flushed is there; at most one more flush landed after the report
        assert n >= last_flush
        log = read_log(out)
        m = min(n, ref.n_steps)
        for name in ("obs", "next_obs", "action", "reward", "duration_s", "end_reason"):
            np.testing.assert_array_equal(log.steps[name][:m], ref.steps[name][:m], err_msg=name)
        seen.append(n)
    assert max(seen) > 0, "no kill happened after a flush; the test did not test anything"
    assert len(set(seen)) > 3, f"kills landed at too few distinct moments: {seen}"
