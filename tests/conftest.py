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


def assert_one_line_error(result, *needles):
    assert result.returncode == 2, (result.returncode, result.stderr)
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("modelac: error:"), lines[0]
    assert "Traceback" not in result.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]
    assert result.stdout == ""


@pytest.fixture(scope="session")
def random_log(tmp_path_factory):
    """A 2000-step random log of the crawler, seed 0, shared by the tests that only read it."""
    path = tmp_path_factory.mktemp("logs") / "random-s0.h5"
    result = run_modelac("collect", "--robot", "crawler", "--policy", "random", "--steps", 2000, "--seed", 0, "--out", path)
    assert result.returncode == 0, result.stderr
    return path
