"""The Unitree A1 (robots/a1, pybullet_data's model) against the bars of issue 10 (real physics).

Random poses: steps end by touch or by reaching the pose (not by timeouts) and the robot stays on
its feet; the best open-loop cycle (bench/best_gait.py --robot a1, robots/a1/best_gait.json) moves
forward at least 5 times faster than random's absolute speed. A robot that does fall is detected:
upside down, or its trunk on the ground.
"""

from __future__ import annotations

import collections
import dataclasses
import json

import numpy as np
import pytest

from modelac_cli.backends.base import FALLEN, REACHED, TIMEOUT, TOUCH
from modelac_cli.backends.pybullet_robot import PybulletRobot
from modelac_cli.backends.spec import load_robot

SPEC = load_robot("a1")
TARGETS = SPEC.poses.targets_u
N_CYCLE = 300
EPISODE_STEPS = 200  # the random run is cut into episodes of this many steps, as `collect --episode-steps 200`


@pytest.fixture(scope="module")
def robot():
    r = PybulletRobot(SPEC, seed=0)
    yield r
    r.close()


def run(robot, actions, episode_steps=0) -> tuple[float, collections.Counter, list[int]]:
    """Speed (mm/s of robot time), end-reason counts, and the index of every step that fell. A fall
    resets the robot, as the decision loop does; so does every `episode_steps`-th step."""
    robot.reset(0)
    progress = duration = 0.0
    reasons, falls = collections.Counter(), []
    for i, a in enumerate(actions):
        if episode_steps and i and i % episode_steps == 0:
            robot.reset(0)
        result = robot.execute(TARGETS[a])
        progress += result.progress
        duration += result.duration_s
        reasons[result.end_reason] += 1
        if result.end_reason == FALLEN:
            falls.append(i)
            robot.reset(0)
    return progress / duration, reasons, falls


def test_the_a1_has_twelve_joints_toe_touch_and_the_pose_set_holds_the_abduction():
    assert SPEC.n_joints == 12 and SPEC.obs_dim == 16 and SPEC.poses.n_actions == 8
    assert SPEC.physics.urdf == "pybullet_data:a1/a1.urdf" and SPEC.physics.foot_links == ("FL_toe", "FR_toe", "RL_toe", "RR_toe")
    assert SPEC.lift_joints == [2, 5, 8, 11]  # the calves
    assert not SPEC.poses.bits[:, 0::3].any()  # every pose holds every abduction at bit 0


def test_the_a1_stands_on_four_toes_after_reset(robot):
    obs = robot.reset(0)
    np.testing.assert_array_equal(obs[-4:], [1, 1, 1, 1])
    height = robot.body_pose()[2]
    assert 0.25 < height < 0.33, height


@pytest.mark.parametrize("n_random", [1000, pytest.param(2000, marks=pytest.mark.slow)])  # 2000: the bar, 20 s
def test_random_poses_end_by_touch_or_reach_and_the_a1_stays_up(n_random):
    r = PybulletRobot(SPEC, seed=0)
    try:
        rng = np.random.default_rng(0)
        speed, reasons, falls = run(r, [int(a) for a in rng.integers(0, SPEC.poses.n_actions, n_random)], EPISODE_STEPS)
    finally:
        r.close()
    assert reasons[TOUCH] + reasons[REACHED] >= 0.9 * n_random, reasons
    assert reasons[TIMEOUT] <= 0.05 * n_random, reasons
    fell_in = {i // EPISODE_STEPS for i in falls}
    assert len(fell_in) < 0.5 * (n_random // EPISODE_STEPS), falls  # most episodes without a fall


def test_the_best_gait_beats_random_five_times_over(robot):
    best = json.loads((SPEC.folder / "best_gait.json").read_text())
    cycle = [int(i) for i in best["cycle"].split(",")]
    speed, reasons, falls = run(robot, [cycle[i % len(cycle)] for i in range(N_CYCLE)])
    assert not falls and speed >= 1000.0 * SPEC.physics.body_length_m, (speed, falls)  # a body length per second
    for seed in (0, 1, 2):
        rng = np.random.default_rng(seed)
        random_speed = run(robot, [int(a) for a in rng.integers(0, SPEC.poses.n_actions, N_CYCLE)])[0]
        assert speed >= 5.0 * abs(random_speed), f"gait {cycle} {speed:.0f} mm/s vs random seed {seed} {random_speed:.0f} mm/s"


def test_a_fallen_a1_is_detected_upside_down_and_on_its_trunk(robot):
    """Upside down: turned on its back. Trunk on the ground: motors too weak to hold 12 kg, so the
    robot sinks onto its belly upright (base above fallen_below_m: the contact rule counts it)."""
    import pybullet as pb

    robot.reset(0)
    world = robot.world
    pb.resetBasePositionAndOrientation(world.body, [0, 0, 0.3], pb.getQuaternionFromEuler([np.pi, 0, 0]), physicsClientId=world.client)
    assert robot.execute(TARGETS[1]).end_reason == FALLEN
    weak = dataclasses.replace(SPEC, physics=dataclasses.replace(SPEC.physics, motor_force_n=(0.5,) * SPEC.n_joints))
    with PybulletRobot(weak, seed=0) as limp:
        result = limp.execute(TARGETS[1])
        assert result.end_reason == FALLEN and result.body_pose[2] > SPEC.step.fallen_below_m, result
        assert limp.world.base_contact_force() > SPEC.step.fallen_base_contact_n
    upright = robot.reset(0)
    assert robot.execute(TARGETS[1]).end_reason != FALLEN and upright[-4:].all()


def test_the_a1_repeats_itself_bit_for_bit_and_a_resumed_train_run_equals_a_straight_one(tmp_path):
    """What `train --resume` rests on (PybulletRobot.deterministic): the same reset and commands give
    the same observations; and a run stopped at 60 steps and resumed to 120 is the 120-step run."""
    from tests.cli.test_conventions import same_run
    from tests.conftest import run_modelac

    actions = [int(a) for a in np.random.default_rng(3).integers(0, SPEC.poses.n_actions, 40)]
    runs = []
    for _ in range(2):
        with PybulletRobot(SPEC, seed=0) as r:
            runs.append(np.array([r.execute(TARGETS[a]).obs for a in actions]))
    np.testing.assert_array_equal(runs[0], runs[1])
    straight, resumed = tmp_path / "straight", tmp_path / "resumed"
    # constant temperature: a cooling schedule spans the budget, which the extension changes
    assert run_modelac("--quiet", "train", "--robot", "a1", "--steps", 120, "--seed", 2, "--temperature-end", 0, "--out", straight).returncode == 0
    assert run_modelac("--quiet", "train", "--robot", "a1", "--steps", 60, "--seed", 2, "--temperature-end", 0, "--out", resumed).returncode == 0
    more = run_modelac("--quiet", "train", "--resume", "--out", resumed, "--steps", 120)
    assert more.returncode == 0, more.stderr
    same_run(resumed, straight)
