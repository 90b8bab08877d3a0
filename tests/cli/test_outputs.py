"""One rule for every output file (issue 29, docs/guide/outputs.md): an existing output is refused
unless --force, which every command writing files has; with it the file is replaced. All outputs of
a command are checked before work starts, and two outputs may not be one file."""

from __future__ import annotations

import json
import re
from pathlib import Path

import h5py
import typer

from modelac_cli.cli.main import app
from tests.conftest import assert_one_line_error, run_modelac

REPO = Path(__file__).resolve().parents[2]
FOLDER_OUTPUTS = {"train", "lab train", "experiment"}
"""Commands whose --out is a run folder: continued (--resume, running again), never replaced."""
FILE_OPTIONS = ("--out", "--video", "--record")


def _commands(group, prefix=""):
    for name, command in group.commands.items():
        if hasattr(command, "commands"):
            yield from _commands(command, f"{prefix}{name} ")
        else:
            yield f"{prefix}{name}", command


def test_every_command_writing_a_file_has_force():
    writers = []
    for name, command in _commands(typer.main.get_command(app)):
        options = {opt for p in command.params for opt in p.opts}
        if name in FOLDER_OUTPUTS or not options & set(FILE_OPTIONS):
            continue
        writers.append(name)
        assert "--force" in options, f"{name} writes a file but has no --force"
    assert {"collect", "fit-model", "split", "plan", "evaluate", "show", "plot", "import minari", "emulate"} <= set(writers)


def test_force_replaces_an_output_and_without_it_the_file_is_left_as_it_was(tmp_path):
    log, model = tmp_path / "log.h5", tmp_path / "model.h5"
    assert run_modelac("--quiet", "collect", "--steps", 30, "--out", log).returncode == 0
    before = log.read_bytes()
    assert_one_line_error(run_modelac("collect", "--steps", 40, "--out", log), str(log), "already exists", "--force")
    assert log.read_bytes() == before
    replaced = run_modelac("--quiet", "collect", "--steps", 40, "--seed", 1, "--out", log, "--force", "--json")
    assert replaced.returncode == 0, replaced.stderr
    with h5py.File(log) as f:
        assert int(f["meta/n_committed"][0]) == 40 and f.attrs["seed"] == 1  # a new log, not one appended to
    fitted = run_modelac("--quiet", "fit-model", log, "--threshold", 2.0, "--out", model, "--json")
    assert fitted.returncode == 0, fitted.stderr
    first = model.read_bytes()
    assert_one_line_error(run_modelac("fit-model", log, "--threshold", 0.5, "--out", model), "already exists")
    assert model.read_bytes() == first
    again = run_modelac("--quiet", "fit-model", log, "--threshold", 0.5, "--out", model, "--force", "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads(again.stdout)["threshold"] == 0.5 != json.loads(fitted.stdout)["threshold"] and model.read_bytes() != first


def test_two_outputs_of_one_command_are_refused_before_the_robot_moves(tmp_path):
    result = run_modelac("collect", "--steps", 5, "--out", "o.gif", "--video", "./o.gif", cwd=tmp_path)
    assert_one_line_error(result, "--out o.gif and --video o.gif are the same file")
    assert list(tmp_path.iterdir()) == []


def test_the_makefile_demo_rebuilds_its_snapshots_with_force():
    """A changed input reruns fit-model and plan over their old outputs: they need --force (or rm -f)."""
    text = (REPO / "Makefile").read_text()
    for command in ("fit-model", "plan"):
        (line,) = [line for line in text.splitlines() if re.search(rf"\$\(MODELAC\) {command} ", line)]
        assert "--force" in line, line
