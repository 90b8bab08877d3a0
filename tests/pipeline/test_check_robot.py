"""`modelac check-robot` (issue 30) on temporary robot folders: copies of a shipped robot with one
setting changed. Each broken copy must get a fail on the check that covers it, with a one-line
cause and the setting named, while the unchanged robot passes that check. Budgets are tiny (the
checks' thresholds are shares and rates, not counts), so each check takes seconds."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import load_robot
from modelac_cli.pipeline.robot_check import probes as robot_probes
from modelac_cli.pipeline.robot_check.check import CHECKS, CheckConfig, check_robot, judge_directions, judge_gait, judge_stance
from modelac_cli.pipeline.robot_check.gait_search import CycleRun
from tests.conftest import REPO, run_modelac

QUICK = dict(random_steps=60, hold_s=0.5, max_length=2, screen_steps=8, finalists=1, final_steps=16)
"""Budgets of a check that takes a few seconds on the crawler."""


def variant(tmp_path: Path, robot: str, key: str, value: str) -> Path:
    """A copy of robots/ROBOT with one robot.toml key's value replaced (the rest of its line kept)."""
    folder = tmp_path / f"{robot}-{key}"
    shutil.copytree(REPO / "robots" / robot, folder)
    for name in ("best_gait.json", "ceiling.json"):
        (folder / name).unlink(missing_ok=True)
    toml = folder / "robot.toml"
    text, n = re.subn(rf"(?m)^{key} = [^#\n]*", f"{key} = {value}  ", toml.read_text())
    assert n == 1, key
    toml.write_text(text)
    return folder


def by_name(result: dict) -> dict:
    assert [f["check"] for f in result["checks"]] == list(CHECKS)
    return {f["check"]: f for f in result["checks"]}


def one_line(finding: dict) -> None:
    assert finding["cause"] and "\n" not in finding["cause"] and "\n" not in finding["setting"]


@pytest.fixture(scope="module")
def crawler_report():
    return by_name(check_robot(CheckConfig(robot="crawler", **QUICK)))


def test_the_crawler_passes(crawler_report):
    verdicts = {name: f["verdict"] for name, f in crawler_report.items()}
    assert "fail" not in verdicts.values(), crawler_report
    for name in ("directions", "start pose", "falls", "touch force", "step ends", "gait screen"):
        assert verdicts[name] == "ok", crawler_report[name]
    assert crawler_report["directions"]["details"]["swing_joints"] == ["fl_hip", "fr_hip", "bl_hip", "br_hip"]
    assert crawler_report["directions"]["details"]["lift_joints"] == ["fl_knee", "fr_knee", "bl_knee", "br_knee"]


def test_a_reversed_hip_sign_is_caught(tmp_path, crawler_report):
    folder = variant(tmp_path, "crawler", "u0", "[0.7, -0.2, 0.7, 0.2, -0.7, -0.2, 0.7, 0.2]")
    toml = folder / "robot.toml"  # u0 and u1 of fl_hip swapped: u = 1 now swings the FL foot forward
    toml.write_text(re.sub(r"(?m)^u1 = [^#\n]*", "u1 = [-0.7, 2.2, -0.7, -2.2, 0.7, 2.2, -0.7, -2.2]", toml.read_text()))
    spec = load_robot(str(folder))
    robot = open_robot(spec)
    try:
        travel = robot_probes.foot_travel(robot, spec, low=0.1, high=0.9, seed=0)
    finally:
        robot.close()
    found = judge_directions(spec, travel)
    assert found["verdict"] == "fail" and crawler_report["directions"]["verdict"] == "ok"
    one_line(found)
    assert "fl_hip" in found["cause"] and "forward" in found["cause"]
    assert found["setting"].startswith("[joints] u0/u1 of fl_hip: swap them")


def test_a_start_pose_that_falls_is_caught(tmp_path):
    """The A1 with its front legs folded and its hind legs stretched leans 20 deg at reset, beyond
    a fall limit of 10 deg: the start pose counts as fallen; its own start pose stands. (start_u
    stays in [0, 1], as robot.toml's check requires: no pose inside the joints' ranges topples the
    A1 at its own 60 deg limit.)"""
    folder = variant(tmp_path, "a1", "start_u", "[0.1, 1.0, 1.0, 0.1, 1.0, 1.0, 0.1, 0.0, 0.0, 0.1, 0.0, 0.0]")
    toml = folder / "robot.toml"
    text, n = re.subn(r"(?m)^fallen_tilt_deg = [^#\n]*", "fallen_tilt_deg = 10.0  ", toml.read_text())
    assert n == 1
    toml.write_text(text)
    result = check_robot(CheckConfig(robot=str(folder), **QUICK))
    found = by_name(result)
    assert result["verdict"] == "fail"
    start = found["start pose"]
    assert start["verdict"] == "fail" and "fallen" in start["cause"] and "start_u" in start["setting"]
    one_line(start)
    assert all(found[name]["verdict"] == "skip" for name in ("falls", "step ends", "gait screen", "turning"))
    spec = load_robot("a1")
    with open_robot(spec) as robot:
        assert judge_stance(spec, robot_probes.stance(robot, spec, hold_s=0.5, seed=0))["verdict"] == "ok"


def test_a_touch_threshold_above_the_standing_force_is_caught(tmp_path, crawler_report):
    folder = variant(tmp_path, "crawler", "touch_force_threshold_n", "5.0")
    found = by_name(check_robot(CheckConfig(robot=str(folder), **QUICK)))["touch force"]
    assert found["verdict"] == "fail" and crawler_report["touch force"]["verdict"] == "ok"
    one_line(found)
    standing = min(crawler_report["touch force"]["details"]["standing_force_n"])
    assert standing < 5.0 and "never reads as touching" in found["cause"]
    assert found["setting"].startswith("[physics] touch_force_threshold_n")


@pytest.mark.parametrize("key,value,reason,setting", [
    pytest.param("max_velocity", "0.06", "time out", "max_velocity", marks=pytest.mark.slow),  # joints crawl: steps run into timeout_s
    ("position_gain", "0.00015", "stop short", "motor_force_n"),  # joints barely pushed: they stall
])
def test_gains_that_keep_the_joints_from_their_targets_are_caught(tmp_path, crawler_report, key, value, reason, setting):
    folder = variant(tmp_path, "crawler", key, value)  # every step lasts timeout_s here: the smallest gait screen
    budgets = dict(QUICK, random_steps=40, screen_steps=1, final_steps=1)
    found = by_name(check_robot(CheckConfig(robot=str(folder), **budgets)))["step ends"]
    assert found["verdict"] == "fail" and crawler_report["step ends"]["verdict"] == "ok"
    one_line(found)
    assert reason in found["cause"] and setting in found["setting"]


def test_touch_runs_count_flickers_against_the_debounce_window():
    foot0 = [0, 0, 1, 0, 0, 0, 1, 1, 1, 1, 0, 0, 1, 1, 1, 1, 1, 1, 1, 1]  # runs between changes: 1, 3, 4, 2, then the last
    raw = foot0[:10] + [-1] + foot0[10:]  # a reset in the middle cuts the runs there
    changes, filtered, escaped = robot_probes.touch_runs(raw, debounce=3)
    assert changes.tolist() == [4, 0, 0, 0]  # 0>1, 1>0, 0>1 before the reset; 0>1 after it
    assert filtered.tolist() == [1, 0, 0, 0]  # the run of 1
    assert escaped.tolist() == [1, 0, 0, 0]  # the run of 3 (the run of 4 after it ends at the reset)
    changes, filtered, escaped = robot_probes.touch_runs(foot0, debounce=3)
    assert changes.tolist()[0] == 5 and filtered.tolist()[0] == 2 and escaped.tolist()[0] == 2


def test_directions_on_a_hand_made_leg():
    spec = load_robot("crawler")
    travel = np.zeros((8, 3))
    travel[0::2, 0] = -80.0  # hips: foot backward
    travel[1::2, 2] = 80.0  # knees: foot up
    assert judge_directions(spec, travel)["verdict"] == "ok"
    travel[7, 2] = -80.0
    found = judge_directions(spec, travel)
    assert found["verdict"] == "fail" and "br_knee" in found["cause"] and "lowers" in found["cause"]


def test_an_abduction_of_another_meaning_on_the_right_legs_is_named():
    """Laikago's first folder: u = 1 of every abduction moved the foot to +y, outward on the left
    legs and inward on the right ones; the right legs are the ones to change."""
    spec = load_robot("a1")
    travel = np.zeros((12, 3))
    travel[1::3, 0], travel[2::3, 2] = -80.0, 80.0
    travel[0::3, 1] = 80.0  # +y on every leg
    found = judge_directions(spec, travel)
    assert found["verdict"] == "fail" and "FR_hip_joint, RR_hip_joint moves the foot inward" in found["cause"]
    assert "FR_hip_joint" in found["setting"] and "FL_hip_joint" not in found["setting"]
    travel[3::6, 1] = -80.0  # the right legs mirrored: outward everywhere
    assert judge_directions(spec, travel)["verdict"] == "ok"


def test_a_best_cycle_that_walks_by_falling_is_named_with_the_fastest_that_does_not():
    """The laikago's screen (session 18): its fastest cycle fell 22 times in 200 steps (110 per
    1000, above the 50 of a failing random run); the fastest finalist that falls less than 5 per
    1000 is named beside it. 9 falls in 200 (45 per 1000) is a gait, not a warning."""
    spec = load_robot("crawler")
    run = lambda cycle, speed, falls: CycleRun(cycle, 200, speed, 12.0, 0.0, 3.0, falls)  # noqa: E731
    config = CheckConfig(robot="crawler")
    found = judge_gait(spec, [run((0, 6, 1), 341.5, 22), run((1, 6, 4), 302.6, 16), run((0, 7, 6), 158.3, 0)], 49.0, 140, config)
    assert found["verdict"] == "warn" and "22 falls in its 200 steps" in found["cause"]
    assert "the fastest that does not: cycle:0,7,6 158 mm/s" in found["cause"] and "poses.toml" in found["setting"]
    one_line(found)
    assert "every finalist falls" in judge_gait(spec, [run((0, 6, 1), 341.5, 22), run((1, 6, 4), 302.6, 16)], 49.0, 140, config)["cause"]
    assert judge_gait(spec, [run((0, 6, 1), 341.5, 9)], 49.0, 140, config)["verdict"] == "ok"


def _tree(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


QUICK_ARGS = ["--random-steps", "60", "--hold", "0.5", "--max-length", "2", "--screen-steps", "8", "--finalists", "1", "--final-steps", "16"]


def test_the_command_exits_1_on_a_fail_writes_nothing_and_repeats_itself(tmp_path):
    folder = variant(tmp_path, "crawler", "touch_force_threshold_n", "5.0")
    before = _tree(folder)
    runs = [run_modelac("check-robot", folder, "--json", "--quiet", *QUICK_ARGS) for _ in range(2)]
    assert [r.returncode for r in runs] == [1, 1], runs[0].stderr
    assert _tree(folder) == before
    first, second = (json.loads(r.stdout) for r in runs)
    for r in (first, second):
        r.pop("wall_time_s")
    assert first == second
    assert by_name(first)["touch force"]["verdict"] == "fail"


def test_write_stores_the_best_cycle_and_exit_0_when_nothing_fails(tmp_path):
    folder = variant(tmp_path, "crawler", "settle_s", "0.5")  # an unchanged crawler, in a folder of its own
    result = run_modelac("check-robot", folder, "--write", "--quiet", *QUICK_ARGS)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "gait screen" in result.stdout and "wrote" in result.stdout
    record = json.loads((folder / "best_gait.json").read_text())
    assert record["robot"] == folder.name and record["steps"] == 16 and record["max_length"] == 2
    assert f"cycle:{record['cycle']}" in result.stdout and record["speed_mm_s"] > 0


def test_the_screen_searches_the_cycles_best_gait_searched():
    from modelac_cli.pipeline.robot_check.gait_search import cycles

    assert len(cycles(8, 4)) == 728 and len(cycles(8, 3)) == 140 and len(cycles(8, 2)) == 28


def test_the_gait_screen_gives_the_same_numbers_in_two_processes():
    from modelac_cli.pipeline.robot_check.check import _run_cycles

    spec = load_robot("crawler")
    jobs = [(c, 6, 0) for c in [(6, 7), (0, 1), (2, 3, 4), (6, 7)]]
    with open_robot(spec) as robot:
        alone = _run_cycles(robot, spec, jobs, 1, lambda run: None)
        seen = []
        pooled = _run_cycles(robot, spec, jobs, 2, seen.append)
    assert alone == pooled and seen == pooled
    assert alone[0] == alone[3]  # a reused robot walks a cycle as a fresh one does
