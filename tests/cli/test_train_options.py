"""`train`'s options are TrainConfig's fields (one place per option): every field is an option of
`lab train`, every option a field or one of the command's own; `train` shows at most 25, in panels,
in a help a person reads at 80 columns, with defaults quoted from the code."""

import re
from dataclasses import fields

import pytest

from modelac_cli.cli.train_command import COMMAND_ONLY, PRODUCT, default_text, lab_panels
from modelac_cli.lab import lab_fields
from modelac_cli.pipeline.train.config import TrainConfig, flag_of
from tests.conftest import run_modelac


def _options_of(command):
    from modelac_cli.cli.main import app
    from typer.main import get_command

    click_command = get_command(app)
    for part in command:
        click_command = click_command.commands[part]
    return {p.name: p for p in click_command.params if p.name != "help"}


def test_every_field_is_an_option_of_lab_train_and_every_option_a_field():
    names = {f.name for f in fields(TrainConfig)}
    lab = set(_options_of(["lab", "train"]))
    assert lab - set(COMMAND_ONLY) == names, (lab - set(COMMAND_ONLY)) ^ names
    train = set(_options_of(["train"]))
    assert train - set(COMMAND_ONLY) <= names
    assert len(train) <= 25


def test_train_shows_no_lab_setting_and_lab_train_every_one():
    train = _options_of(["train"])
    assert not set(train) & set(lab_fields())
    lab = _options_of(["lab", "train"])
    for name in lab_fields():
        assert flag_of(name) in lab[name].opts


def test_options_carry_the_fields_flags_and_panels():
    for panel, names in PRODUCT.items():
        for name in names:
            assert name in _options_of(["train"])
    assert set(lab_panels()) >= set(PRODUCT)


def _help(*command):
    result = run_modelac(*command, "--help", env={"COLUMNS": "80"})
    assert result.returncode == 0
    return result.stdout


def test_train_help_is_short_unsqueezed_and_without_bool_placeholders():
    text = _help("train")
    lines = text.splitlines()
    assert len(lines) <= 120, len(lines)
    assert "<bool>" not in text
    # the description column of every option row starts early enough to leave >= 40 characters
    for line in lines:
        row = re.match(r"│ (?:\*  |   )?(--[\w-]+)\s+(<\w+>|[A-Z-]+)?\s+(\S.*?)\s*│$", line)
        if row:
            start = line.index(row.group(3))
            assert 80 - start - 2 >= 40, line


def test_defaults_in_help_come_from_the_code():
    text = " ".join(_help("train").replace("│", " ").split())
    for name in ("alpha", "steps", "temperature_end", "episode_steps", "checkpoint_every"):
        assert " ".join(default_text(name).split()) in text, name
    default = next(f.default for f in fields(TrainConfig) if f.name == "alpha")
    assert f"[default: {default:g};" in text


def test_commands_are_listed_in_pipeline_order():
    text = _help()
    order = [m.group(1) for m in re.finditer(r"│ ([a-z-]+)\s{2,}\S", text)]
    pipeline = ["collect", "fit-model", "split", "plan", "train", "evaluate"]
    assert [c for c in order if c in pipeline] == pipeline, order


@pytest.mark.parametrize("command", [("plot",), ("experiment",), ("train",), ("lab", "train")])
def test_examples_stand_one_per_line(command):
    text = _help(*command)
    commands = "collect|fit-model|split|plan|train|evaluate|inspect|show|plot|experiment|emulate|export|import|lab"
    example = re.compile(rf"\bmodelac (?:{commands})\b")
    example_lines = [line for line in text.splitlines() if example.search(line)]
    assert example_lines, text
    for line in example_lines:
        assert len(example.findall(line)) == 1, line


def test_minutes_alone_are_the_budget(tmp_path):
    """`train --minutes M` without --steps runs the minutes, not the default 3000 steps."""
    import json

    from modelac_cli.cli.learning import STEPS_UNDER_MINUTES

    out = tmp_path / "run"
    result = run_modelac("train", "--minutes", "0.05", "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    stored = json.loads((out / "config.json").read_text())["config"]
    assert stored["steps"] == STEPS_UNDER_MINUTES and stored["minutes"] == 0.05
    summary = json.loads(result.stdout)
    assert summary["robot_time_s"] >= 0.05 * 60 - 1.0
