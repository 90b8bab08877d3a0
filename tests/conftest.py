import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def run_modelac(*args, cwd=None, timeout=300, env=None):
    """Run the real command line in a subprocess; returns CompletedProcess with text output."""
    full_env = {**os.environ, "PYTHONPATH": str(REPO), **(env or {})}
    return subprocess.run(
        [sys.executable, "-m", "modelac_cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env=full_env,
    )


@pytest.fixture(scope="session")
def random_log(tmp_path_factory):
    """A 2000-step random log of the crawler, seed 0, shared by the tests that only read it."""
    path = tmp_path_factory.mktemp("logs") / "random-s0.h5"
    result = run_modelac("collect", "--robot", "crawler", "--policy", "random", "--steps", 2000, "--seed", 0, "--out", path)
    assert result.returncode == 0, result.stderr
    return path
