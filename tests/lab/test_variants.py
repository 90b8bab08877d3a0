"""Every lab variant runs through its own route, `modelac lab train`, for a few steps on the real
pybullet crawler, and owns its settings: off at their defaults, recorded in config.json when on,
refused by `train` (whose options are the product's), and read as off from runs stored before them."""

import json
from dataclasses import fields

import numpy as np
import pytest

from modelac_cli.lab import ORDER, lab_fields, variants
from modelac_cli.pipeline.train.config import TrainConfig, check_config, config_from_dict, flag_of, train_config
from tests.conftest import assert_one_line_error, run_modelac


def _args(settings: dict) -> list[str]:
    args = []
    for name, value in settings.items():
        flag = flag_of(name)
        args += [flag] if value is True else [flag, str(value)]
    return args


def test_every_variant_is_registered_once_in_order_and_owns_distinct_fields():
    assert tuple(v.name for v in variants()) == ORDER
    owned = [f.name for v in variants() for f in fields(v.settings)]
    assert len(owned) == len(set(owned)) == len(lab_fields())
    assert set(owned) <= {f.name for f in fields(TrainConfig)}


@pytest.mark.parametrize("variant", variants(), ids=lambda v: v.name)
def test_a_variant_is_off_at_its_defaults_and_on_with_its_demo(variant):
    assert not variant.active(train_config("default"))
    assert not variant.active(train_config("paper"))
    on = train_config("default", **variant.demo)
    check_config(on)
    assert variant.active(on)


@pytest.mark.parametrize("variant", variants(), ids=lambda v: v.name)
def test_each_variant_runs_a_few_steps_through_lab_train(variant, tmp_path):
    steps = {"steps": 400} if "minutes" in variant.demo else {"steps": 30}
    out = tmp_path / "run"
    result = run_modelac("lab", "train", *_args({**steps, **variant.demo}), "--checkpoint-every", 10, "--out", out, "--json")
    assert result.returncode == 0, result.stderr[-2000:]
    summary = json.loads(result.stdout)
    assert summary["steps"] > 0
    stored = json.loads((out / "config.json").read_text())
    config = config_from_dict(stored.get("config", stored))
    assert variant.active(config)
    for name, value in variant.demo.items():
        assert getattr(config, name) == value
    # what the variant made of the learner, read back from the stored snapshot by the lab's hooks
    # (the route resume and replay take), and by an independent one: the lab's learner keywords
    from modelac_cli.pipeline import snapshots
    from modelac_cli.pipeline.train.learner_setup import learner_kwargs

    snap = snapshots.read(out / "snapshot.h5")
    learner = snapshots.load_learner(snap)
    stored = {k: v for k, v in snap.groups["learner"].items()}
    again = learner.state_dict()
    assert set(again) == set(stored)
    for key, value in again.items():
        assert np.array_equal(np.asarray(value), np.asarray(stored[key]), equal_nan=np.asarray(value).dtype.kind == "f"), key
    made = learner_kwargs(config)
    if variant.composite(config) is not None:
        assert "composite" in made and type(learner).__name__ in ("ModelACPopulation", "Draws")
    elif variant.extension(config) is not None:
        kinds = [type(e) for e in made["extensions"]]
        assert type(variant.extension(config)) in kinds and [type(e) for e in learner.extensions] == kinds
    else:
        assert variant.pose_states(config) and int(snap.groups["representation"]["prev_pose"]) == 1


@pytest.mark.parametrize("variant", variants(), ids=lambda v: v.name)
def test_train_does_not_take_a_lab_option(variant, tmp_path):
    first = fields(variant.settings)[0].name
    value = variant.demo[first]
    args = [flag_of(first)] if value is True else [flag_of(first), str(value)]
    result = run_modelac("train", *args, "--out", tmp_path / "run")
    assert_one_line_error(result, flag_of(first))
    assert not (tmp_path / "run").exists()


def test_a_run_stored_before_the_lab_variants_reads_them_as_off():
    old = {"preset": "default", "method": "ac", "steps": 100}
    config = config_from_dict(old)
    assert not any(v.active(config) for v in variants())
    for variant in variants():
        for name, value in variant.later.items():
            assert getattr(config, name) == value
