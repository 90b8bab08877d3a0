"""The installed wheel, outside the checkout (issue 29: the wheel had no modelac_cli.emulator, and
`--help` working hid it): build the wheel, install it into a fresh venv, and from a folder far
from the checkout run the emulator with collect over it, a robot folder only the wheel holds
(a1), a short train, and the SB3 line a wheel user gets."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from tests.conftest import REPO

INSTALL_TIMEOUT_S = 1800
"""Generous: pip's cache makes the install quick, a loaded machine makes it slow."""
RUN_TIMEOUT_S = 600

pytestmark = pytest.mark.slow  # builds and installs a wheel: make test-slow


def _env() -> dict:
    """The environment without anything that points into the checkout."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
    env["PYTHONWARNINGS"] = "ignore:Editable installation"  # not an editable install; harmless either way
    return env


def _run(cmd, cwd, timeout=RUN_TIMEOUT_S):
    return subprocess.run([str(c) for c in cmd], cwd=cwd, env=_env(), capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(bin folder of a fresh venv holding the wheel and its serial extra, a work folder outside the checkout)."""
    base = tmp_path_factory.mktemp("wheel")
    built = _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--quiet", "-w", base / "dist", REPO], cwd=base, timeout=INSTALL_TIMEOUT_S)
    assert built.returncode == 0, built.stderr
    assert "warning" not in built.stderr.lower(), built.stderr  # issue 29: ~225 lines of setuptools warnings
    (wheel,) = (base / "dist").glob("modelac-*.whl")
    venv = base / "venv"
    assert _run([sys.executable, "-m", "venv", venv], cwd=base).returncode == 0
    pip = _run([venv / "bin" / "python", "-m", "pip", "install", "--quiet", f"{wheel}[serial]"], cwd=base, timeout=INSTALL_TIMEOUT_S)
    assert pip.returncode == 0, pip.stderr
    work = base / "work"
    work.mkdir()
    return venv / "bin", work


def test_the_wheel_is_what_runs_and_finds_its_robots(installed):
    bin_, work = installed
    code = "import modelac_cli; from modelac_cli.backends.spec import robots_root, available_robots; print(modelac_cli.__file__); print(robots_root()); print(available_robots())"
    out = _run([bin_ / "python", "-c", code], cwd=work)
    assert out.returncode == 0, out.stderr
    package, robots, names = out.stdout.splitlines()
    assert "site-packages" in package and not package.startswith(str(REPO))
    assert robots.endswith("modelac_cli/robots_data")
    assert {"crawler", "real4leg", "a1"} <= set(eval(names))


def test_emulate_and_collect_real4leg_over_it(installed):
    bin_, work = installed
    emulator = subprocess.Popen([str(bin_ / "modelac"), "emulate", "--port", "pty", "--record", str(work / "emu.jsonl")],
                                cwd=work, env=_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        port = emulator.stdout.readline().strip()
        assert port, emulator.stderr.read() if emulator.poll() is not None else "the emulator printed no port"
        out = _run([bin_ / "modelac", "collect", "--robot", "real4leg", "--port", port, "--steps", 20, "--seed", 0, "--out", work / "real.h5", "--json"], cwd=work)
        assert out.returncode == 0, out.stderr
        assert json.loads(out.stdout)["n_steps"] == 20
    finally:
        emulator.send_signal(signal.SIGTERM)
        emulator.communicate(timeout=60)
    events = [json.loads(line)["event"] for line in (work / "emu.jsonl").read_text().splitlines() if line.strip()]
    assert events.count("targets") >= 21 and "stop" in events  # the driver's commands reached the wheel's emulator


def test_collect_a1_and_a_short_train(installed):
    bin_, work = installed
    a1 = _run([bin_ / "modelac", "collect", "--robot", "a1", "--steps", 20, "--seed", 0, "--out", work / "a1.h5", "--json"], cwd=work)
    assert a1.returncode == 0, a1.stderr
    assert json.loads(a1.stdout)["robot"] == "a1"
    train = _run([bin_ / "modelac", "train", "--robot", "crawler", "--steps", 60, "--seed", 0, "--out", work / "run", "--json"], cwd=work)
    assert train.returncode == 0, train.stderr
    assert (work / "run" / "snapshot.h5").is_file()
    evaluate = _run([bin_ / "modelac", "evaluate", work / "run" / "snapshot.h5", "--robot", "crawler", "--steps", 20, "--json"], cwd=work)
    assert evaluate.returncode == 0, evaluate.stderr


def test_the_sb3_line_names_the_extra_for_pip(installed):
    bin_, work = installed
    out = _run([bin_ / "modelac", "train", "--method", "ppo", "--steps", 10, "--out", work / "ppo"], cwd=work)
    assert out.returncode == 2, out.stderr
    assert out.stderr.strip().splitlines() == ["modelac: error: the SB3 baselines need the baselines extra: pip install 'modelac[baselines]'"]
    assert not (work / "ppo").exists()
