"""Each task's reward against body motions computed by hand (modelac_cli/tasks.py): a pure
translation backward, a pure rotation in place either way, the drift penalty, a fall, the
net-turn state across a reset, and the two wheels of the real robot. No simulator."""

from __future__ import annotations

import math

import pytest

from modelac_cli import tasks
from modelac_cli.tasks import Heading, Rules, score, wheel_score

CRAWLER = Rules(frame="step", turn_penalty_mm_per_rad=160.0, drift_penalty_mrad_per_mm=1.0)
"""The crawler's [reward]: each step's own heading, 160 mm per radian turned, 1 mrad per mm of drift."""
START = Heading(0.0, 0.0)


def pose(x: float, y: float, yaw: float) -> tuple:
    """(7,) an upright body at (x, y, 0.05) m heading yaw rad (quaternion about z)."""
    return (x, y, 0.05, 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def rewards(start, end, rules=CRAWLER, heading=START, duration=0.1, fell=False) -> dict:
    return {task: score(task, rules, start, end, duration, fell, heading) for task in tasks.TASK_NAMES}


def test_a_pure_translation_backward_pays_backward_and_costs_forward_and_the_turns_their_drift():
    """50 mm straight back along -x, heading +x: forward -50 mm, backward +50 mm (no turn, no
    penalty); the turn tasks 0 mrad turned minus 1 mrad/mm x 50 mm = -50 mrad."""
    out = rewards(pose(0.2, 0.1, 0.0), pose(0.15, 0.1, 0.0))
    assert out["forward"].reward == pytest.approx(-50.0, abs=1e-9)
    assert out["backward"].reward == pytest.approx(50.0, abs=1e-9)
    assert out["forward"].progress == pytest.approx(-50.0, abs=1e-9) and out["backward"].progress == pytest.approx(50.0, abs=1e-9)
    for task in ("turn-left", "turn-right"):
        assert out[task].reward == pytest.approx(-50.0, abs=1e-9)
        assert out[task].progress == pytest.approx(0.0, abs=1e-9)


def test_backward_is_measured_against_the_steps_own_heading():
    """Heading +y (yaw pi/2), 30 mm toward -y: backward +30 mm; the same motion with the body
    facing -y is 30 mm forward."""
    facing_y = rewards(pose(0.0, 0.0, math.pi / 2), pose(0.0, -0.03, math.pi / 2))
    assert facing_y["backward"].reward == pytest.approx(30.0, abs=1e-9)
    facing_minus_y = rewards(pose(0.0, 0.0, -math.pi / 2), pose(0.0, -0.03, -math.pi / 2))
    assert facing_minus_y["forward"].reward == pytest.approx(30.0, abs=1e-9)
    assert facing_minus_y["backward"].reward == pytest.approx(-30.0, abs=1e-9)


@pytest.mark.parametrize("turn", [0.1, -0.1])
def test_a_rotation_in_place_pays_the_turn_tasks_in_milliradians_with_their_signs(turn):
    """0.1 rad counter-clockwise in place: turn-left +100 mrad, turn-right -100 mrad; forward and
    backward both pay the turn penalty, 160 mm/rad x 0.1 rad = 16 mm. Clockwise: the signs swap."""
    out = rewards(pose(0.1, 0.2, 0.3), pose(0.1, 0.2, 0.3 + turn))
    assert out["turn-left"].reward == pytest.approx(1000.0 * turn, abs=1e-9)
    assert out["turn-right"].reward == pytest.approx(-1000.0 * turn, abs=1e-9)
    assert out["turn-left"].progress == pytest.approx(1000.0 * turn, abs=1e-9)
    assert out["forward"].reward == pytest.approx(-16.0, abs=1e-9)
    assert out["backward"].reward == pytest.approx(-16.0, abs=1e-9)


def test_a_turn_across_the_half_turn_counts_the_short_way_round():
    """From yaw 3.1 to -3.1 rad the body turned 2 pi - 6.2 = 0.0832 rad counter-clockwise, not 6.2 clockwise."""
    out = rewards(pose(0.0, 0.0, 3.1), pose(0.0, 0.0, -3.1))
    assert out["turn-left"].reward == pytest.approx(1000.0 * (2 * math.pi - 6.2), abs=1e-6)


def test_the_drift_penalty_charges_the_horizontal_translation_at_its_rate():
    """0.2 rad left while the body moves 3 mm along x and 4 mm along y (5 mm, and 1 m up, which
    does not count): turn-left 200 - r x 5 mrad for the rate r of [reward] drift_penalty_mrad_per_mm."""
    start, end = pose(0.0, 0.0, 0.0), (0.003, 0.004, 1.05, *pose(0, 0, 0.2)[3:])
    for rate in (0.0, 1.0, 7.5):
        rules = Rules(drift_penalty_mrad_per_mm=rate)
        assert score("turn-left", rules, start, end, 0.1, False, START).reward == pytest.approx(200.0 - 5.0 * rate, abs=1e-9)
        assert score("turn-right", rules, start, end, 0.1, False, START).reward == pytest.approx(-200.0 - 5.0 * rate, abs=1e-9)


def test_a_fall_pays_nothing_in_every_task_but_the_heading_state_still_follows_the_body():
    rules = Rules(net_turn_penalty_mm_per_rad=100.0, net_turn_window_s=0.5)
    out = rewards(pose(0.0, 0.0, 0.0), pose(0.05, 0.02, 0.4), rules=rules, fell=True)
    for task, outcome in out.items():
        assert (outcome.reward, outcome.progress) == (0.0, 0.0), task
        assert outcome.heading.net_turn == pytest.approx(0.4, abs=1e-12)


def test_frame_reset_measures_travel_along_the_heading_at_reset():
    """Reset heading +x, body now facing +y: 20 mm along +x is 20 mm forward with frame "reset",
    0 mm with frame "step" (sideways to the body)."""
    start, end = pose(0.0, 0.0, math.pi / 2), pose(0.02, 0.0, math.pi / 2)
    assert score("forward", Rules(frame="reset"), start, end, 0.1, False, START).reward == pytest.approx(20.0, abs=1e-9)
    assert score("backward", Rules(frame="reset"), start, end, 0.1, False, START).reward == pytest.approx(-20.0, abs=1e-9)
    assert score("forward", Rules(frame="step"), start, end, 0.1, False, START).reward == pytest.approx(0.0, abs=1e-9)


def test_the_net_turn_state_fades_step_by_step_and_restarts_at_reset():
    """Window 0.5 s, steps of 0.1 s (keep = exp(-0.2)), 700 mm/rad of net turn: a 0.2 rad turn pays
    700 x 0.2 x (1 - keep); the straight step after it pays 700 x 0.2 keep x (1 - keep); after a
    reset (Heading(yaw, 0)) the same straight step pays nothing, for backward as for forward."""
    rules = Rules(net_turn_penalty_mm_per_rad=700.0, net_turn_window_s=0.5)
    keep = math.exp(-0.2)
    for task in ("forward", "backward"):
        first = score(task, rules, pose(0, 0, 0), pose(0, 0, 0.2), 0.1, False, START)
        assert first.reward == pytest.approx(-700.0 * 0.2 * (1 - keep), abs=1e-9)
        second = score(task, rules, pose(0, 0, 0.2), pose(0, 0, 0.2), 0.1, False, first.heading)
        assert second.heading.net_turn == pytest.approx(0.2 * keep, abs=1e-12)
        assert second.reward == pytest.approx(-700.0 * 0.2 * keep * (1 - keep), abs=1e-9)
        after_reset = score(task, rules, pose(0, 0, 0.2), pose(0, 0, 0.2), 0.1, False, Heading(0.2, 0.0))
        assert after_reset.reward == 0.0 and after_reset.heading.net_turn == 0.0


def test_the_wheels_measure_every_task_and_forward_is_the_papers_reward():
    """Wheels 0.1 m apart: left 10 mm, right 30 mm. Travel 20 mm, turn (30 - 10) / 0.1 = 200 mrad
    counter-clockwise. forward 20 - 20 = 0 (the paper's mean minus difference), backward -40, turn-left
    200 - 1 x 20, turn-right -200 - 20."""
    rules = Rules(drift_penalty_mrad_per_mm=1.0)
    assert wheel_score("forward", rules, 10.0, 30.0, 0.1) == pytest.approx((0.0, 20.0))
    assert wheel_score("backward", rules, 10.0, 30.0, 0.1) == pytest.approx((-40.0, -20.0))
    assert wheel_score("turn-left", rules, 10.0, 30.0, 0.1) == pytest.approx((180.0, 200.0))
    assert wheel_score("turn-right", rules, 10.0, 30.0, 0.1) == pytest.approx((-220.0, -200.0))


def test_every_task_names_its_speed_and_only_forward_calls_it_forward():
    keys = {name: info.speed_key for name, info in tasks.TASKS.items()}
    assert keys["forward"] == "forward_speed_mm_s"
    assert [k for k in keys.values() if "forward" in k] == ["forward_speed_mm_s"]
    assert tasks.TASKS["turn-left"].speed_unit == "deg/s" and tasks.TASKS["turn-left"].reward_unit == "mrad"
    assert tasks.task_of({}) == "forward" and tasks.task_of({"task": b"turn-left"}) == "turn-left"
