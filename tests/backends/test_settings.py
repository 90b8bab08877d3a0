"""Robot settings are typed, carry their units, and are checked once at load (issue 13).

Every robot folder under robots/ loads; every key of its robot.toml is a field of a frozen settings
dataclass whose metadata names a known unit; an unknown, a missing or a mistyped key is refused
with one line naming the file, the table and the key (exit 2 through the CLI).
"""

from __future__ import annotations

import dataclasses
import shutil
import tomllib

import pytest

import modelac_cli.cli.main  # noqa: F401  (the CLI reads its --robot choices at import: before a test patches robots_root)
from modelac_cli.backends import settings as S
from modelac_cli.backends import spec as spec_module
from modelac_cli.backends.spec import available_robots, load_robot, robots_root
from modelac_cli.errors import InputError

ROBOTS = available_robots()
COMMON = {"joints": S.JointSettings, "reward": S.RewardSettings}


def test_there_are_robots_of_both_backends():
    backends = {load_robot(name).backend for name in ROBOTS}
    assert {"pybullet", "serial"} <= backends


@pytest.mark.parametrize("name", ROBOTS)
def test_every_setting_of_every_robot_is_a_typed_field_with_a_unit(name):
    spec = load_robot(name)
    doc = tomllib.loads((robots_root() / name / "robot.toml").read_text())
    classes = {**COMMON, **S.BACKEND_TABLES[spec.backend]}
    assert set(doc) - {"backend"} <= set(classes), f"{name}: tables without a settings class"
    for table, cls in classes.items():
        assert dataclasses.is_dataclass(cls) and cls.__dataclass_params__.frozen, cls
        fields = {f.name: f for f in dataclasses.fields(cls)}
        for key in doc.get(table, {}):
            assert key in fields, f"{name}: [{table}] {key} has no typed field"
        for f in fields.values():
            assert f.metadata.get("unit") in S.UNITS, f"{cls.__name__}.{f.name} names no known unit"
            assert f.type in ("float", "int", "str", "tuple[float, ...]", "tuple[str, ...]"), f"{cls.__name__}.{f.name}: {f.type}"
    # the parsed values are the typed ones: per-joint settings have one number per joint
    serial = [getattr(spec.serial, f.name) for f in dataclasses.fields(spec.serial)] if spec.serial else []
    for settings in filter(None, [spec.step, spec.reward, spec.physics, *serial]):
        for f in dataclasses.fields(settings):
            value = getattr(settings, f.name)
            if f.metadata["per_joint"]:
                assert isinstance(value, tuple) and len(value) == spec.n_joints and all(isinstance(v, float) for v in value)


def test_a_step_tolerance_has_one_place_and_it_is_the_robot_file():
    """No code default: both backends' [step] require tolerance_rad (it was 0.03 in one place, 0.035 in another)."""
    for cls in (S.PybulletStepRules, S.SerialStepRules):
        (tol,) = [f for f in dataclasses.fields(cls) if f.name == "tolerance_rad"]
        assert tol.default is dataclasses.MISSING and tol.metadata["unit"] == "rad"
    assert load_robot("crawler").step.tolerance_rad == 0.03 and load_robot("real4leg").step.tolerance_rad == 0.035


def _copy_robot(tmp_path, monkeypatch, name: str, edit) -> str:
    """robots/<name> copied to a robots folder of its own, robot.toml edited; the copy keeps the name."""
    shutil.copytree(robots_root() / name, tmp_path / name)
    toml = tmp_path / name / "robot.toml"
    toml.write_text(edit(toml.read_text()))
    monkeypatch.setattr(spec_module, "robots_root", lambda: tmp_path)
    return str(toml)


@pytest.mark.parametrize(
    "name, edit, words",
    [
        ("crawler", lambda t: t.replace("tolerance_rad = 0.03 ", "tolerance_radians = 0.03 "), ["unknown key", "'tolerance_radians'", "[step]"]),
        ("crawler", lambda t: t.replace("settle_s = 0.5 ", "#"), ["[physics]", "lacks", "'settle_s'"]),
        ("crawler", lambda t: t.replace("min_substeps = 24 ", "min_substeps = 2.5 "), ["[step] min_substeps", "whole number"]),
        ("crawler", lambda t: t.replace('foot_links = ["fl_foot", ', "foot_links = ["), ["[physics] foot_links", "4"]),
        ("crawler", lambda t: t.replace("max_velocity = [8.0, ", "max_velocity = ["), ["[physics] max_velocity", "8 numbers"]),
        ("crawler", lambda t: t + "\n[camera]\nfov_deg = 60\n", ["unknown table or key 'camera'"]),
        ("real4leg", lambda t: t.replace('stop_mode = "relax"', 'stop_mode = "brake"'), ["[safety] stop_mode", "hold, relax"]),
        ("real4leg", lambda t: t.replace("max_retries = 4 ", "retries = 4 "), ["unknown key 'retries'", "[link]"]),
        ("real4leg", lambda t: t.replace("reset_timeout_s = 2.0 ", "#"), ["[step]", "lacks", "'reset_timeout_s'"]),
    ],
)
def test_an_unknown_missing_or_bad_key_is_one_line_naming_the_file_and_the_key(tmp_path, monkeypatch, name, edit, words):
    path = _copy_robot(tmp_path, monkeypatch, name, edit)
    with pytest.raises(InputError) as info:
        load_robot(name)
    message = str(info.value)
    assert "\n" not in message and message.startswith(path), message
    for word in words:
        assert word in message, message


def test_the_cli_refuses_a_bad_robot_file_with_exit_2_and_one_line(tmp_path, monkeypatch):
    from tests.conftest import assert_one_line_error, run_modelac

    path = _copy_robot(tmp_path, monkeypatch, "crawler", lambda t: t.replace("settle_s = 0.5 ", "settle_seconds = 0.5 "))
    result = run_modelac("collect", "--robot", "crawler", "--steps", "1", "--out", tmp_path / "log.h5")
    assert_one_line_error(result, path, "[physics]", "'settle_seconds'")


SETTINGS_CLASSES = [S.JointSettings, S.RewardSettings, *dict.fromkeys(cls for tables in S.BACKEND_TABLES.values() for cls in tables.values())]


@pytest.mark.parametrize("cls", SETTINGS_CLASSES, ids=lambda c: c.__name__)
def test_every_setting_has_a_range_or_a_set_of_allowed_values(cls):
    """Issue 29: a number without an upper bound let `solver_iterations = 1000000000000` through to
    pybullet (OverflowError) and `start_u = [5.0, ...]` drive the robot beyond its range."""
    for f in dataclasses.fields(cls):
        meta = f.metadata
        if f.type in ("float", "int", "tuple[float, ...]"):
            assert meta.get("low") is not None or meta.get("above") is not None, f"{cls.__name__}.{f.name}: no lower bound"
            assert meta.get("high") is not None or meta.get("below") is not None, f"{cls.__name__}.{f.name}: no upper bound"
        if meta["unit"] == "u":
            assert (meta["low"], meta["high"]) == (0.0, 1.0), f"{cls.__name__}.{f.name}: u is in [0, 1]"
    unit = {f.name: f for f in dataclasses.fields(S.RewardSettings)}["unit"]
    assert unit.metadata["choices"] == ("mm",)


@pytest.mark.parametrize("name", ROBOTS)
def test_the_robots_values_sit_inside_their_ranges(name):
    """The bounds refuse no robot of the package (their values load, untouched)."""
    spec = load_robot(name)
    assert spec.n_joints % 4 == 0 and spec.poses.n_actions >= 2


@pytest.mark.parametrize(
    "edit, words",
    [
        (lambda t: t.replace("solver_iterations = 50 ", "solver_iterations = 1000000000000 "), ["[physics] solver_iterations", "[1, 10000]"]),
        (lambda t: t.replace("start_u = [0.5, ", "start_u = [5.0, "), ["[physics] start_u", "[0, 1]", "got 5"]),
        (lambda t: t.replace('unit = "mm"', 'unit = "furlong"'), ["[reward] unit", "one of mm", "'furlong'"]),
        (lambda t: t.replace('names = ["fl_hip", "fl_knee"', 'names = ["fl_hip", ""'), ["[joints] names", "non-empty"]),
        (lambda t: t.replace("gravity_mps2 = 9.81 ", "gravity_mps2 = true "), ["[physics] gravity_mps2", "must be a number"]),
    ],
)
def test_an_out_of_range_value_is_one_line_naming_the_file_the_key_and_the_range(tmp_path, monkeypatch, edit, words):
    path = _copy_robot(tmp_path, monkeypatch, "crawler", edit)
    with pytest.raises(InputError) as info:
        load_robot("crawler")
    message = str(info.value)
    assert "\n" not in message and message.startswith(path), message
    for word in words:
        assert word in message, message
