"""Every numeric setting of every command is checked (issue 14): a float field refuses NaN and
infinity, an integer field refuses -1, each with one InputError line naming the option. A new
field added to a config without a check in its command's check function fails here."""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import fields, replace

import pytest

from modelac_cli import checks
from modelac_cli.pipeline.emulate import EmulatorConfig
from modelac_cli.errors import InputError
from modelac_cli.pipeline import collect, evaluate, fit_model, plan, split
from modelac_cli.pipeline.experiment import grid as experiment
from modelac_cli.pipeline.pictures import video
from modelac_cli.pipeline.train import loop as train

CONFIGS = [
    (train.TrainConfig(), train.check_config),
    (fit_model.FitConfig(), fit_model.check_config),
    (split.SplitConfig(), split.check_config),
    (plan.PlanConfig(), plan.check_config),
    (collect.CollectConfig(), collect.check_config),
    (evaluate.EvaluateConfig(), evaluate.check_config),
    (EmulatorConfig(), EmulatorConfig.check),
    (experiment.Grid(), experiment.check_grid),
    (video.VideoSettings(path=os.path.join(tempfile.gettempdir(), f"modelac-option-check-{os.getpid()}.gif")), video.check_settings),
]


def numeric_fields(config):
    for f in fields(config):
        kind = str(f.type).replace(" ", "")
        if kind in ("float", "float|None"):
            yield f.name, [math.nan, math.inf, -math.inf]
        elif kind in ("int", "int|None"):
            yield f.name, [-1]


CASES = [(config, check, name, bad) for config, check in CONFIGS for name, values in numeric_fields(config) for bad in values]


@pytest.mark.parametrize("config,check,name,bad", CASES, ids=[f"{type(c).__name__}.{n}={b}" for c, _, n, b in CASES])
def test_every_numeric_setting_is_checked(config, check, name, bad):
    with pytest.raises(InputError) as err:
        check(replace(config, **{name: bad}))
    assert "\n" not in str(err.value)


@pytest.mark.parametrize("config,check", CONFIGS, ids=[type(c).__name__ for c, _ in CONFIGS])
def test_the_defaults_pass(config, check):
    check(config)


def test_the_shared_checks_name_the_option_and_the_rule():
    with pytest.raises(InputError, match=r"--gamma must be in \[0, 1\), got 1"):
        checks.number("--gamma", 1.0, low=0, below=1)
    with pytest.raises(InputError, match="--alpha must be a finite number"):
        checks.number("--alpha", math.inf, above=0)
    with pytest.raises(InputError, match="--alpha must be a number, got '5'"):
        checks.number("--alpha", "5", above=0)
    with pytest.raises(InputError, match="--trials must be a whole number"):
        checks.integer("--trials", 2.0, low=1)
    with pytest.raises(InputError, match="--trials must be a whole number"):
        checks.integer("--trials", True, low=1)
    with pytest.raises(InputError, match=r"--seed must be in \[0, 4294967295\]"):
        checks.seed(2**64)
    with pytest.raises(InputError, match="--score must be one of heldout, bic"):
        checks.choice("--score", "x", ("heldout", "bic"))
    assert checks.number("--p", 0.5, above=0, below=1) == 0.5
