"""`modelac train` and `modelac lab train`, made from TrainConfig's fields.

Every setting is written once, as a field of TrainConfig (pipeline/train/config.py, and the lab
variants' settings in modelac_cli/lab) with a docstring under it: its option's name, type, choices,
help (the docstring's first paragraph) and default (the field's, and what each preset sets) come
from there. `train` shows the product's settings, grouped in panels (PRODUCT); `lab train` shows
every field. A field in neither is caught by tests/cli/test_train_options.py.
"""

from __future__ import annotations

import inspect
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

from modelac_cli.cli.options import complete_robot

PRODUCT = {
    "Run": ("robot", "task", "method", "preset", "steps", "minutes", "seed", "out", "config", "resume", "replay"),
    "Robot and model": ("poses", "model", "init_policy", "freeze_states", "port", "gui"),
    "Learning": ("alpha", "gamma", "temperature", "temperature_end", "speed_reward", "episode_steps"),
    "Output": ("checkpoint_every", "json"),
}
"""train's options by panel, in the order shown: the settings a user reaches for. Every other
setting is an option of `lab train` and a key of a --config file."""

REQUIRED = ("out",)
"""The settings the command line must give."""

LAB_PANEL_MORE = "More settings"
"""lab train's panel of the product's settings train does not show."""

COMMAND_ONLY = {
    "config": (Optional[Path], "--config", "Settings from a run's config.json or a TOML file (any setting, the lab's too); options given win."),
    "resume": (bool, "--resume", "Continue the run in --out from its last checkpoint, with its stored settings; --steps and --minutes raise its budgets."),
    "replay": (Optional[Path], "--replay", "Offline: feed this log's steps through the learner, no robot."),
    "json": (bool, "--json", "Print the result as JSON on stdout."),
}
"""The options of the command that are not settings of the run: (type, flag, help)."""


def _settings():
    from modelac_cli.pipeline.train import config

    return config


def _first_paragraph(doc: str) -> str:
    return " ".join(doc.split("\n\n")[0].split())


def _shown(value) -> str:
    return "on" if value is True else "off" if value is False else f"{value:g}" if isinstance(value, float) else str(value)


def default_text(name: str) -> str:
    """The default of a setting as help shows it: TrainConfig's, and what each preset sets instead."""
    config = _settings()
    default = next(f.default for f in fields(config.TrainConfig) if f.name == name)
    if default is MISSING or default is None:
        return ""
    by_value: dict[str, list[str]] = {}
    for preset, settings in config.PRESETS.items():
        if name in settings and settings[name] != default and name != "method":
            by_value.setdefault(_shown(settings[name]), []).append(preset)
    others = "".join(f"; {value} with --preset {' or '.join(presets)}" for value, presets in by_value.items())
    return f"[default: {_shown(default)}{others}]"


def _option(name: str, panel: str):
    """The inspect.Parameter of one option (a setting's or the command's own)."""
    config = _settings()
    if name in COMMAND_ONLY:
        kind, flag, help_text = COMMAND_ONLY[name]
        default = False if kind is bool else None
        extra = {"metavar": ""} if kind is bool else {}
        option = typer.Option(flag, help=help_text, rich_help_panel=panel, **extra)
        return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=Annotated[kind, option])
    field = next(f for f in fields(config.TrainConfig) if f.name == name)
    doc = _first_paragraph(config.field_docs()[name])
    choices = config.field_choices().get(name)
    flag = config.flag_of(name)
    kw = {"rich_help_panel": panel}
    if field.type == "bool":
        if field.default:  # on by default: both spellings, None = not given
            flag = f"{flag}/--no-{flag[2:]}"
            kind, default = Optional[bool], None
        else:
            kind, default = bool, False
        kw["metavar"] = ""
        help_text = doc + ("" if default is False else " " + default_text(name))
    else:
        if choices:
            kind = Optional[Literal[choices]]
            kw["metavar"] = name.upper().replace("_", "-")
            doc += f" One of {'|'.join(choices)}."
        elif name in config.PATH_FIELDS:
            kind = Optional[Path]
        else:
            kind = Optional[{"int": int, "float": float, "float | None": float, "str": str, "str | None": str}[field.type]]
        if name == "robot":
            kw["autocompletion"] = complete_robot
        default = inspect.Parameter.empty if name in REQUIRED else None
        help_text = doc if name in REQUIRED else f"{doc} {default_text(name)}".strip()
    option = typer.Option(flag, help=help_text, **kw)
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=Annotated[kind, option])


def product_options() -> list[str]:
    return [name for names in PRODUCT.values() for name in names]


def lab_panels() -> dict[str, tuple[str, ...]]:
    """lab train's panels: train's, the product settings train does not show, then one per variant."""
    from modelac_cli.lab import lab_fields, variants

    config = _settings()
    lab_owned = lab_fields()
    shown = set(product_options())
    more = tuple(f.name for f in fields(config.TrainConfig) if f.name not in shown and f.name not in lab_owned)
    panels = {**PRODUCT, LAB_PANEL_MORE: more}
    for variant in variants():
        panels[f"Lab: {variant.name}"] = tuple(f.name for f in fields(variant.settings))
    return panels


def make_command(run, panels: dict[str, tuple[str, ...]]):
    """A function typer can register: keyword-only options of `panels`, calling run(**options)."""
    def command(**options):
        run(**options)

    command.__signature__ = inspect.Signature([_option(name, panel) for panel, names in panels.items() for name in names])
    return command


def given_settings(options: dict) -> dict:
    """The settings a user gave: options that are not the command's own, left unset (None) or off
    (a flag at False) excluded; paths as strings."""
    config = _settings()
    on_by_default = {f.name for f in fields(config.TrainConfig) if f.type == "bool" and f.default}
    given = {}
    for name, value in options.items():
        if name in COMMAND_ONLY or value is None or value is False and name not in on_by_default:
            continue
        given[name] = str(value) if isinstance(value, Path) else value
    return given
