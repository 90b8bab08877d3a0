"""`--robot PATH`: a robot folder anywhere on disk runs the pipeline, and a bad one is one line (issue 10).

The folder here is the crawler with every joint and foot link renamed, in a temporary directory:
the pipeline finds it by path, the files it writes record where it is, and a snapshot refuses the
robot once its robot.toml changed.
"""

from __future__ import annotations

import json
import re
import shutil

import h5py
import pytest

from modelac_cli.backends.spec import robots_root
from tests.conftest import assert_one_line_error, run_modelac

RENAMES = {f"{leg}_{part}": f"leg_{leg}_{part}" for leg in ("fl", "fr", "bl", "br") for part in ("hip", "knee", "foot")}


def own_robot(where, name="myrobot"):
    """The crawler's folder copied to `where/name`, its joints and foot links renamed in the URDF and robot.toml."""
    folder = where / name
    shutil.copytree(robots_root() / "crawler", folder)
    for file in ("crawler.urdf", "robot.toml"):
        text = (folder / file).read_text()
        # joint and foot-link names stand in quotes in both files (name="...", link="...", lists)
        text = re.sub(r'"(fl|fr|bl|br)_(hip|knee|foot)"', lambda m: f'"{RENAMES[m.group(1) + "_" + m.group(2)]}"', text)
        (folder / file).write_text(text)
    (folder / "best_gait.json").unlink()
    (folder / "ceiling.json").unlink()
    return folder


def test_own_urdf_folder_is_renamed_everywhere(tmp_path):
    folder = own_robot(tmp_path)
    toml, urdf = (folder / "robot.toml").read_text(), (folder / "crawler.urdf").read_text()
    assert '"leg_fl_hip"' in toml and '"leg_br_foot"' in toml and '"fl_hip"' not in toml
    assert 'joint name="leg_fl_hip"' in urdf and 'link name="leg_br_foot"' in urdf


def test_collect_fit_plan_evaluate_on_a_robot_folder_given_by_path(tmp_path):
    folder = own_robot(tmp_path)
    log, model, plan = tmp_path / "log.h5", tmp_path / "model.h5", tmp_path / "plan.h5"
    collected = run_modelac("collect", "--robot", folder, "--steps", 150, "--out", log, "--json")
    assert collected.returncode == 0, collected.stderr
    assert json.loads(collected.stdout)["n_steps"] == 150
    with h5py.File(log) as f:
        assert f.attrs["robot"] == "myrobot" and f.attrs["robot_folder"] == str(folder.resolve())
        assert "leg_fl_hip" in f.attrs["joint_names"]
    fitted = run_modelac("fit-model", log, "--states", 8, "--out", model, "--json")  # finds the folder from the log
    assert fitted.returncode == 0, fitted.stderr
    planned = run_modelac("plan", model, "--out", plan)
    assert planned.returncode == 0, planned.stderr
    evaluated = run_modelac("evaluate", plan, "--robot", folder, "--steps", 40, "--trials", 1, "--json")
    assert evaluated.returncode == 0, evaluated.stderr
    result = json.loads(evaluated.stdout)
    assert result["robot"] == "myrobot" and result["results"][0]["n_steps"] == 40
    by_record = run_modelac("evaluate", plan, "--steps", 20, "--trials", 1, "--json")  # the snapshot's own record
    assert by_record.returncode == 0, by_record.stderr
    # the crawler is another robot; a changed robot.toml is another version of this one
    assert_one_line_error(run_modelac("evaluate", plan, "--robot", "crawler", "--steps", 5), "snapshot is of robot 'myrobot', not 'crawler'")
    toml = folder / "robot.toml"
    toml.write_text(toml.read_text().replace("settle_s = 0.5 ", "settle_s = 0.6 "))
    assert_one_line_error(run_modelac("evaluate", plan, "--robot", folder, "--steps", 5), str(plan), "robot 'myrobot' changed")


def _bad(tmp_path, what):
    """A robot folder damaged in one way; returns (the --robot argument, the words its error names)."""
    if what == "missing folder":
        return tmp_path / "nowhere", [str(tmp_path / "nowhere"), "no such robot folder"]
    if what == "no robot.toml":
        (tmp_path / "empty").mkdir()
        return tmp_path / "empty", [str(tmp_path / "empty"), "robot.toml"]
    folder = own_robot(tmp_path)
    toml, poses = folder / "robot.toml", folder / "poses.toml"
    text = toml.read_text()
    if what == "key missing":
        toml.write_text(text.replace("touch_force_threshold_n = 0.2 ", "# "))
        return folder, [str(toml), "[physics]", "'touch_force_threshold_n'"]
    if what == "joint not in URDF":
        toml.write_text(text.replace('"leg_fr_knee"', '"leg_fr_elbow"'))
        return folder, [str(toml), "[joints] names", "'leg_fr_elbow'", "crawler.urdf"]
    if what == "foot link not in URDF":
        toml.write_text(text.replace('"leg_bl_foot"', '"leg_bl_paw"'))
        return folder, [str(toml), "[physics] foot_links", "'leg_bl_paw'", "crawler.urdf"]
    if what == "u0 wrong length":
        toml.write_text(text.replace("u0 = [-0.7, -0.2, ", "u0 = [-0.7, "))
        return folder, [str(toml), "[joints] u0", "8 numbers"]
    if what == "u1 wrong length":
        toml.write_text(text.replace("u1 = [0.7, 2.2, ", "u1 = [0.7, 2.2, 0.7, "))
        return folder, [str(toml), "[joints] u1", "8 numbers"]
    if what == "pose bits":
        poses.write_text(poses.read_text().replace('bits = "11110000"', 'bits = "1111000"'))
        return folder, [str(poses), "pose 2 bits", "'1111000'", "8 digits"]
    if what == "pybullet_data model":
        toml.write_text(text.replace('urdf = "crawler.urdf"', 'urdf = "pybullet_data:no_such/robot.urdf"'))
        return folder, [str(toml), "[physics] urdf", "'pybullet_data:no_such/robot.urdf'", "no such file"]
    raise AssertionError(what)


BAD = ["missing folder", "no robot.toml", "key missing", "joint not in URDF", "foot link not in URDF",
       "u0 wrong length", "u1 wrong length", "pose bits", "pybullet_data model"]


@pytest.mark.parametrize("what", BAD)
def test_a_bad_robot_folder_is_one_line_naming_the_file_and_the_key(tmp_path, what):
    robot, words = _bad(tmp_path, what)
    out = tmp_path / "log.h5"
    assert_one_line_error(run_modelac("collect", "--robot", robot, "--steps", 5, "--out", out), *words)
    assert not out.exists()


def test_an_unknown_robot_name_is_one_line_naming_the_known_ones(tmp_path):
    assert_one_line_error(run_modelac("collect", "--out", "l.h5", "--robot", "hexapod", cwd=tmp_path),
                          "unknown robot 'hexapod'", "a1, crawler, laikago, mini_cheetah, real4leg", "path of a robot folder")
    assert list(tmp_path.iterdir()) == []
    help_text = run_modelac("collect", "--help", env={"COLUMNS": "200"}).stdout
    assert "a1, crawler, laikago, mini_cheetah, real4leg" in help_text


def test_a_poses_file_given_to_collect_is_recorded_and_used_again_by_fit_model(tmp_path):
    poses = tmp_path / "two.toml"
    poses.write_text('margin = 0.1\n[[pose]]\nname = "back"\nbits = "10101010"\n[[pose]]\nname = "forward"\nbits = "01010101"\n')
    log, model = tmp_path / "log.h5", tmp_path / "model.h5"
    assert run_modelac("collect", "--robot", "crawler", "--poses", poses, "--steps", 40, "--out", log).returncode == 0
    with h5py.File(log) as f:
        assert f.attrs["poses"] == "10101010,01010101" and f.attrs["poses_file"] == str(poses.resolve()) and f.attrs["robot_folder"] == ""
    fitted = run_modelac("fit-model", log, "--out", model, "--json")
    assert fitted.returncode == 0, fitted.stderr
    with h5py.File(model) as f:
        assert f["representation/poses_u"].shape == (2, 8)
