"""bench/mirror_hold.py: the left-right mirror of observations and poses, and when the heading
hold switches to the mirror image (docs/lab/notebook.md#27-the-heading-the-toss-and-the-pose-before)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import load_robot
from tests.conftest import load_bench

BENCH = load_bench("mirror_hold")


@pytest.mark.parametrize("robot", ["crawler", "a1"])
def test_the_mirror_swaps_the_one_sided_poses_and_undoes_itself(robot):
    spec = load_robot(robot)
    mirror = BENCH.Mirror(spec)
    assert mirror.poses.tolist() == [0, 1, 2, 3, 5, 4, 6, 7]  # left and right (crawler) or the two diagonals (A1) swap
    obs = np.concatenate([spec.u_to_angle(np.random.default_rng(0).random(spec.n_joints)), [1.0, 0.0, 0.0, 1.0]])
    np.testing.assert_allclose(mirror.obs(mirror.obs(obs)), obs, atol=1e-12)
    assert mirror.obs(obs)[spec.n_joints:].tolist() == [0.0, 1.0, 1.0, 0.0]


def test_the_crawlers_symmetric_reset_posture_is_its_own_mirror_image():
    spec = load_robot("crawler")
    robot = open_robot(spec, seed=0)
    try:
        obs = robot.reset(0)
    finally:
        robot.close()
    # symmetric to within 1e-5 rad after settling: the simulation's asymmetry starts this small
    np.testing.assert_allclose(BENCH.Mirror(spec).obs(obs), obs, atol=1e-5)


def yaw_result(degrees):
    half = math.radians(degrees) / 2
    return SimpleNamespace(body_pose=np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.sin(half), math.cos(half)]))


class Fixed:
    def act(self, obs, step):
        return 4


def test_the_hold_switches_once_the_heading_strays_past_the_limit_and_keeps_straying():
    """Turning 1 degree a step: the first switch comes at 21 degrees (past 20, with 5 steps since
    the start); the mirror image commands pose 5 for the policy's 4; a heading that keeps going
    the same way switches back after the dwell; one that turns back does not switch."""
    spec = load_robot("crawler")
    hold = BENCH.HeadingHold(Fixed(), BENCH.Mirror(spec), degrees=20, dwell=5)
    obs = np.zeros(spec.obs_dim)
    for deg in range(1, 22):
        assert hold.act(obs, deg) == 4
        hold.observe(obs, 4, yaw_result(deg))
    assert hold.switches == 1 and hold.act(obs, 22) == 5
    for deg in range(22, 27):
        hold.observe(obs, 5, yaw_result(deg))
    assert hold.switches == 2 and not hold.mirrored
    turning_back = BENCH.HeadingHold(Fixed(), BENCH.Mirror(spec), degrees=20, dwell=5)
    for deg in [*range(1, 22), *range(21, 5, -1)]:
        turning_back.observe(obs, 4, yaw_result(deg))
    assert turning_back.switches == 1 and turning_back.mirrored
