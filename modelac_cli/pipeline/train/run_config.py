"""Train settings from files, and extending a finished run: `train --config FILE` and
`train --resume --steps N --minutes M`.

`--config` reads a run's config.json (`{"config": {...}, "command_line": ...}`) or a TOML file
(TrainConfig's fields as top-level keys, or in a [train] table). It is generic over
`TrainConfig`'s fields: every field a later version adds is read without a change here; a key
that is no field, or a value of the wrong type, is refused with one line.
"""

from __future__ import annotations

import json
import re
import tomllib
import types
import typing
from dataclasses import asdict, fields, replace
from pathlib import Path

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.pipeline.train.config import PRESETS, TrainConfig, check_config, config_from_dict, config_from_table, flag_of, train_config, with_options
from modelac_cli.store.atomic import write_text_atomic

RUN_SPECIFIC = ("out", "gui", "port")
"""Fields a rerun never takes from the file: where it writes and how it reaches the robot."""


def _accepts(value, hint) -> bool:
    """Whether a JSON/TOML value fits a field's type (int for float; bool only for bool)."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        return any(_accepts(value, h) for h in typing.get_args(hint))
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool)
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    if hint is str:
        return isinstance(value, str)
    origin = typing.get_origin(hint) or hint
    return isinstance(value, origin)


def expected(hint) -> str:
    """A field's type in a user's words: what a TOML or JSON value of it must be."""
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        kinds = [h for h in typing.get_args(hint) if h is not type(None)]
        words = " or ".join(expected(h) for h in kinds)
        return f"{words} (or left out)" if type(None) in typing.get_args(hint) else words
    return {bool: "true or false", float: "a number", int: "a whole number", str: "a text in quotes"}.get(hint, f"a {getattr(hint, '__name__', hint)}")


def in_keys_words(message: str, keys) -> str | None:
    """A message of train's option checks in the words of a settings file: each option of one of
    `keys` (settings the file gave) named by its key; None when it names none of them."""
    named = False
    for key in keys:
        pattern = rf"(?<![\w-]){re.escape(flag_of(key))}(?![\w-])"
        if re.search(pattern, message):
            message, named = re.sub(pattern, key, message), True
    return message if named else None


def check_stored(data, path: Path) -> None:
    """Refuse a run's stored settings (config.json's "config") that are no table, or hold a value
    of the wrong type for its field: `PATH: damaged run config (KEY must be ..., got ...)`."""
    if not isinstance(data, dict):
        raise InputError(f"{path}: damaged run config (\"config\" must be a table of train settings, got {data!r})")
    hints = typing.get_type_hints(TrainConfig)
    for key, value in data.items():
        if key in hints and not _accepts(value, hints[key]):
            raise InputError(f"{path}: damaged run config ({key} must be {expected(hints[key])}, got {value!r})")


def _read(path: Path) -> tuple[dict, bool]:
    """The file's settings, and whether it is a run's stored config (not a user's file)."""
    if not path.is_file():
        raise InputError(f"{path}: no such config file")
    try:
        if path.suffix.lower() == ".toml":
            data = tomllib.loads(path.read_text(encoding="utf-8"))
            if "train" in data:
                if not isinstance(data["train"], dict):
                    raise InputError(f"{path}: [train] must be a table of train settings, got train = {data['train']!r}")
                if len(data) > 1:
                    raise InputError(f"{path}: give the train settings either in a [train] table or as top-level keys, not both")
                data = data["train"]
            return data, False
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read the config ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a JSON or TOML config ({' '.join(str(exc).split())})") from None
    if isinstance(data, dict) and isinstance(data.get("config"), dict):
        return data["config"], True
    if not isinstance(data, dict):
        raise InputError(f"{path}: a config must be a table of train settings")
    return data, False


def load_train_config(path: str | Path, *, preset: str | None = None, **given) -> TrainConfig:
    """TrainConfig from a file, then `preset` (when given: its settings replace the file's), then
    `given` (the command line's options and out, gui, port). A run's config.json comes back as that
    run had it (one stored before presets as the paper's settings, like --resume reads it); a
    TOML file's settings apply over its `preset` key, or over the default preset."""
    path = Path(path)
    data, stored_run = _read(path)
    data = {k: v for k, v in data.items() if k not in RUN_SPECIFIC}
    hints = typing.get_type_hints(TrainConfig)
    known = {f.name for f in fields(TrainConfig)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise InputError(f"{path}: no train setting named {', '.join(unknown)} (the keys are TrainConfig's fields, e.g. alpha, gamma, lam, steps)")
    for key, value in data.items():
        if not _accepts(value, hints[key]):
            raise InputError(f"{path}: {key} must be {expected(hints[key])}, got {value!r}")
    if stored_run:
        base = config_from_dict(data)
    else:
        file_preset = data.get("preset", "default")
        if file_preset not in PRESETS:
            raise InputError(f"{path}: preset must be one of {', '.join(PRESETS)}, got {file_preset!r}")
        base = config_from_table(data)
    if preset is not None:  # every field a preset sets, from the one named
        fresh = train_config(preset)
        base = replace(base, preset=preset, **{k: getattr(fresh, k) for k in set().union(*PRESETS.values())})
    config = with_options(base, given, asked=given if stored_run else {**data, **given})  # a stored run's settings were not asked for
    if stored_run:  # checked by train as every config, in the options' words (the run's own values)
        return config
    try:
        check_config(config)
    except InputError as exc:  # a bad value of the user's file: say so in its words
        words = in_keys_words(str(exc), set(data) - set(given))
        if words is None:
            raise
        raise InputError(f"{path}: {words}") from None
    return config


def budget_left(config: TrainConfig, done: int, robot_time_s: float) -> bool:
    """Whether a run that has taken `done` steps over `robot_time_s` of robot time would take
    another under `config`'s budgets (the loop's own rule: below `steps`, and below `minutes`)."""
    return done < config.steps and (config.minutes is None or robot_time_s < config.minutes * 60.0)


def extended_config(folder: Path, stored: TrainConfig, done: int, robot_time_s: float, *, steps: int | None = None,
                    minutes: float | None = None) -> TrainConfig:
    """The config a resumed run continues with: the stored one, its step budget set to `steps`
    and its robot-time budget to `minutes` when given. Refuses a budget below what the run has
    used, a --minutes budget added to a run that had none (it would change the run's temperature
    schedule from steps to robot time), and a new budget that would run nothing because the
    other one ended the run. The first `done` steps of a run whose budget is raised are those an
    uninterrupted run with the raised budget takes (with a constant temperature: a
    --temperature-end schedule spans the budget)."""
    config = stored
    if steps is not None and steps != stored.steps:
        checks.integer("--steps", steps, low=1)
        if steps < done:
            raise InputError(f"{folder}: the run already has {done} steps; --steps {steps} cannot shrink it (give at least {done})")
        config = replace(config, steps=steps)
    if minutes is not None and minutes != stored.minutes:
        checks.number("--minutes", minutes, above=0)
        if stored.minutes is None:
            raise InputError(f"{folder}: the run has no --minutes budget (only --steps {stored.steps} limits it); --resume can raise a budget the run has, not add one")
        if minutes * 60.0 < robot_time_s:
            raise InputError(f"{folder}: the run already used {robot_time_s / 60.0:.4g} robot-minutes; --minutes {minutes:g} cannot shrink it "
                             f"(give at least {robot_time_s / 60.0:.4g})")
        config = replace(config, minutes=minutes)
    if config != stored and not budget_left(config, done, robot_time_s):
        asked = " ".join(f"--{name} {value:g}" for name, value in (("steps", steps), ("minutes", minutes)) if value is not None)
        if config.minutes is not None and robot_time_s >= config.minutes * 60.0:
            raise InputError(f"{folder}: the run stopped at its --minutes {config.minutes:g} budget of robot time; {asked} would run none "
                             f"(give --minutes above {config.minutes:g})")
        raise InputError(f"{folder}: the run has taken its --steps {config.steps} budget of steps; {asked} would run none (give --steps above {config.steps})")
    return config


def record_extension(folder: Path, config: TrainConfig, command_line: str) -> None:
    """Rewrite the run's config.json with the raised step budget, keeping how the run began."""
    path = folder / "config.json"
    data = json.loads(path.read_text())
    data["config"] = asdict(config)
    data.setdefault("extended_by", []).append(command_line)
    write_text_atomic(path, json.dumps(data, indent=2) + "\n")
