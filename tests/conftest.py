import importlib.util
import os
import signal
import sys
import traceback
from dataclasses import dataclass
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def load_bench(name: str):
    """The module of bench/NAME.py (the benches are scripts, not a package)."""
    spec = importlib.util.spec_from_file_location(f"bench_{name}", REPO / "bench" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@dataclass
class CliResult:
    """What a command left behind: exit code, and stdout and stderr apart."""

    returncode: int
    stdout: str
    stderr: str


def _timed_out(signum, frame):
    raise TimeoutError("the command ran past its timeout")


def run_modelac(*args, cwd=None, env=None, timeout=300):
    """Run the command line in this process, as `modelac ARGS` would: `cli.main.main` (its own
    error lines and exit codes) inside Typer's CliRunner isolation, which captures stdout and
    stderr apart and sets `env` for the call; SIGALRM ends it after `timeout` seconds. Process
    state the command line sets (argv, signal handlers, --quiet, the working directory) is put
    back afterwards. An exception main lets through is a traceback on stderr and exit code 1, as
    in a real process. Signals, kills and a fresh interpreter need a subprocess of their own."""
    from typer.testing import CliRunner

    from modelac_cli.cli import main as cli_main, render

    signals = (signal.SIGINT, signal.SIGTERM, signal.SIGALRM)
    argv, cwd_before, handlers, progress = sys.argv[:], os.getcwd(), {s: signal.getsignal(s) for s in signals}, render.progress_enabled()
    with CliRunner().isolation(env=env) as (out, err, _):
        signal.signal(signal.SIGALRM, _timed_out)
        signal.alarm(int(timeout))
        try:
            if cwd is not None:
                os.chdir(cwd)
            cli_main.main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
        except Exception:  # noqa: BLE001  (what a real process prints before exit code 1)
            sys.stderr.write(traceback.format_exc())
            code = 1
        finally:
            signal.alarm(0)
            sys.argv = argv
            os.chdir(cwd_before)
            for signum, handler in handlers.items():
                signal.signal(signum, handler)
            render.set_quiet(not progress)
        sys.stdout.flush()
        sys.stderr.flush()
        return CliResult(code, out.getvalue().decode("utf-8", "replace"), err.getvalue().decode("utf-8", "replace"))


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


PACED_BY_THE_CLOCK = ("tests/backends/test_real4leg.py::", "tests/cli/test_real4leg_cli.py::", "tests/cli/test_real4leg_train.py::",
                      "tests/pipeline/test_gym_env.py::test_the_real4leg_env")
"""Tests (node id prefixes) that drive an emulator at a fixed speed against deadlines in seconds: under
pytest-xdist (make test) they share one worker, one at a time, so that no two of them compete for
the CPU with each other."""


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.nodeid.startswith(PACED_BY_THE_CLOCK):
            item.add_marker(pytest.mark.xdist_group("paced-by-the-clock"))
