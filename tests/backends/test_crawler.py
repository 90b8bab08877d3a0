"""The pybullet crawler against the bars it must meet (real physics, a few seconds in all).

Speeds are total progress (mm along the reset heading) over total robot time (s). The gait below was found by exhaustive search
over cycles of 2-4 poses (docs/decisions-crawler.md).
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np
import pytest

from modelac_cli.backends.base import REACHED, STALL, TIMEOUT, TOUCH
from modelac_cli.backends.pybullet_robot import PybulletRobot
from modelac_cli import tasks
from modelac_cli.backends.spec import load_robot

SPEC = load_robot("crawler")
TARGETS = SPEC.poses.targets_u
BEST_CYCLE = (6, 7)  # all-back-planted, all-forward-lifted: a rowing gait
N_STEPS = 300


@pytest.fixture(scope="module")
def robot():
    r = PybulletRobot(SPEC, seed=0)
    yield r
    r.close()


def run(robot: PybulletRobot, actions) -> tuple[float, collections.Counter, list]:
    """Speed in mm/s of robot time, end-reason counts, and the step results."""
    robot.reset(0)
    results = [robot.execute(TARGETS[a]) for a in actions]
    speed = sum(r.progress for r in results) / sum(r.duration_s for r in results)
    return speed, collections.Counter(r.end_reason for r in results), results


@pytest.fixture(scope="module")
def random_run(robot):
    rng = np.random.default_rng(0)
    return run(robot, [int(a) for a in rng.integers(0, SPEC.poses.n_actions, N_STEPS)])


def test_best_cycle_crawls_a_third_of_a_body_length_per_second_and_beats_random(robot, random_run):
    speed, _, results = run(robot, [BEST_CYCLE[i % len(BEST_CYCLE)] for i in range(N_STEPS)])
    body_mm = 1000.0 * SPEC.physics.body_length_m
    random_speed = random_run[0]
    assert speed >= body_mm / 3.0, f"gait {BEST_CYCLE} moves {speed:.0f} mm/s"
    assert speed >= 5.0 * abs(random_speed), f"gait {speed:.0f} mm/s vs random {random_speed:.0f} mm/s"
    assert results[-1].body_pose[2] > 0.0  # still on the ground plane, upright enough to report a pose
    for seed in (1, 2, 3):  # the bar holds against other random seeds too (they drift -30..+30 mm/s)
        rng = np.random.default_rng(seed)
        other = run(robot, [int(a) for a in rng.integers(0, SPEC.poses.n_actions, N_STEPS)])[0]
        assert speed >= 5.0 * abs(other), f"gait {speed:.0f} mm/s vs random seed {seed} {other:.0f} mm/s"


def _yaw(pose) -> float:
    x, y, z, w = pose[3:]
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def test_reward_is_travel_along_the_step_heading_minus_turning_and_progress_along_the_reset_heading(robot, random_run):
    """Recomputed from the body poses: a random run turns the body through large angles, so
    the two measures differ, and each step's numbers follow their definitions exactly."""
    robot.reset(0)
    before = robot.body_pose()
    x0, y0, yaw0 = before[0], before[1], _yaw(before)
    turned = 0.0
    for result in random_run[2]:
        after = result.body_pose
        dx, dy = after[0] - before[0], after[1] - before[1]
        yaw_a, yaw_b = _yaw(before), _yaw(after)
        turn = abs(np.angle(np.exp(1j * (yaw_b - yaw_a))))
        expected = 1000.0 * (dx * np.cos(yaw_a) + dy * np.sin(yaw_a)) - SPEC.reward.turn_penalty_mm_per_rad * turn
        assert result.reward == pytest.approx(expected, abs=1e-6)
        assert result.progress == pytest.approx(1000.0 * (dx * np.cos(yaw0) + dy * np.sin(yaw0)), abs=1e-6)
        turned += turn
        before = after
    assert SPEC.reward.frame == "step" and SPEC.reward.turn_penalty_mm_per_rad > 0
    assert turned > 1.0  # rad: the random run did turn, so the test could tell the frames apart
    reset_frame = dataclasses.replace(SPEC, reward=dataclasses.replace(SPEC.reward, frame="reset", turn_penalty_mm_per_rad=0.0))
    with PybulletRobot(reset_frame, seed=0) as other:
        steps = [other.execute(TARGETS[a]) for a in np.random.default_rng(0).integers(0, SPEC.poses.n_actions, 50)]
    assert all(r.reward == r.progress for r in steps)
    assert x0 == pytest.approx(0.0, abs=0.05) and y0 == pytest.approx(0.0, abs=0.05)


NET = dataclasses.replace(SPEC, reward=dataclasses.replace(
    SPEC.reward, turn_penalty_mm_per_rad=0.0, net_turn_penalty_mm_per_rad=700.0, net_turn_window_s=0.5))


def test_net_turn_penalty_follows_its_definition_step_by_step_and_restarts_at_reset():
    """Recomputed from the body poses: the fading sum of signed turns n <- exp(-d / T) n + turn,
    and a step pays 700 |n| (1 - exp(-d / T)) on top of its travel along its own heading. A
    second pass after a reset gives the same rewards: the sum starts at 0 again."""
    rng = np.random.default_rng(3)
    actions = [int(a) for a in rng.integers(0, SPEC.poses.n_actions, 120)]
    passes = []
    with PybulletRobot(NET, seed=0) as robot:
        for _ in range(2):
            robot.reset(0)
            before, n, rewards, charged = robot.body_pose(), 0.0, [], 0.0
            for a in actions:
                result = robot.execute(TARGETS[a])
                after = result.body_pose
                dx, dy, yaw_a = after[0] - before[0], after[1] - before[1], _yaw(before)
                turn = float(np.angle(np.exp(1j * (_yaw(after) - yaw_a))))
                keep = np.exp(-result.duration_s / 0.5)
                n = keep * n + turn
                cost = 700.0 * abs(n) * (1.0 - keep)
                assert result.reward == pytest.approx(1000.0 * (dx * np.cos(yaw_a) + dy * np.sin(yaw_a)) - cost, abs=1e-6)
                charged += cost
                rewards.append(result.reward)
                before = after
            passes.append(rewards)
    assert passes[0] == passes[1]
    assert charged > 50.0  # mm: the random run turned, so the penalty was there to be checked


def test_net_turn_penalty_charges_a_turn_once_per_radian_and_lets_wobble_cancel():
    """On the cost rule alone (no physics, tasks.score on poses turned in place): one 0.5 rad turn
    followed by straight steps pays 700 x 0.5 mm in all; a wobble of +-0.2 rad per 0.05 s step,
    which a per-step penalty of the same 700 mm/rad would charge 2 x 0.2 x 700 mm per cycle, pays
    well under a tenth of that as net turn (its sum swings between +-0.2 / (1 + exp(-0.1)), about
    0.1 rad: 14 mm a cycle)."""
    rules = tasks.Rules.of(NET.reward)

    def costs(turns):
        heading, yaw, paid = tasks.Heading(0.0, 0.0), 0.0, []
        for turn in turns:
            start, end = pose_at(yaw), pose_at(yaw + turn)
            reward, _, heading = tasks.score("forward", rules, start, end, 0.05, False, heading)
            paid.append(-reward)
            yaw += turn
        return paid

    assert sum(costs([0.5] + [0.0] * 400)) == pytest.approx(700.0 * 0.5, rel=1e-9)
    wobble = costs([0.2 if k % 2 == 0 else -0.2 for k in range(400)])
    assert sum(wobble[200:]) / 100 < 0.1 * 2 * 0.2 * 700.0


def pose_at(yaw: float, x: float = 0.0, y: float = 0.0) -> tuple:
    """A body pose (7,) at (x, y, 0.05 m) heading `yaw` rad, upright."""
    return (x, y, 0.05, 0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))


def test_start_yaw_turns_the_reset_heading_and_progress_follows_it():
    """start_yaw_deg 90: the robot settles facing the world's +y axis, and progress is the travel
    along that settled heading (the reset heading), not along +x."""
    facing_y = dataclasses.replace(SPEC, physics=dataclasses.replace(SPEC.physics, start_yaw_deg=90.0))
    with PybulletRobot(facing_y, seed=0) as robot:
        start = robot.body_pose()
        assert _yaw(start) == pytest.approx(np.pi / 2, abs=0.02)
        results = [robot.execute(TARGETS[BEST_CYCLE[i % 2]]) for i in range(60)]
    travel, heading = results[-1].body_pose[:2] - start[:2], _yaw(start)  # the settled heading, 90 +- 1 degree
    along = travel[0] * np.cos(heading) + travel[1] * np.sin(heading)
    assert sum(r.progress for r in results) == pytest.approx(1000.0 * along, abs=1e-6)
    assert abs(travel[1]) > 2.0 * abs(travel[0])  # it walked off along +y, so the test tells the axes apart


def test_random_steps_end_by_touch_and_reaching_not_by_timeouts(random_run):
    _, reasons, results = random_run
    assert reasons[TIMEOUT] < 0.2 * N_STEPS
    assert reasons[TOUCH] > 0 and reasons[REACHED] > 0
    assert all(r.substeps >= 1 and r.duration_s == pytest.approx(r.substeps * SPEC.physics.time_step_s)
               for r in results)
    times = [r.robot_time_s for r in results]
    assert times == pytest.approx(np.cumsum([r.duration_s for r in results]).tolist())


def settle(robot: PybulletRobot, pose: int, max_steps: int = 30):
    """Command one pose until a step ends by reaching it; returns that step."""
    for _ in range(max_steps):
        result = robot.execute(TARGETS[pose])
        if result.end_reason == REACHED:
            return result
    raise AssertionError(f"pose {pose} never reached in {max_steps} steps")


def test_touch_reads_planted_feet_1_and_lifted_feet_0(robot):
    obs = robot.reset(0)
    assert obs.shape == (SPEC.obs_dim,)
    assert obs[8:].tolist() == [1, 1, 1, 1]  # standing start pose
    for pose in range(SPEC.poses.n_actions):
        robot.reset(0)
        result = settle(robot, pose)
        knees_lifted = SPEC.poses.bits[pose, 1::2]
        assert result.obs[8:].tolist() == (1 - knees_lifted).tolist(), SPEC.poses.patterns()[pose]
        assert np.allclose(result.obs[:8], SPEC.u_to_angle(TARGETS[pose]), atol=SPEC.step.tolerance_rad)


def test_commanding_the_held_pose_costs_the_minimum_step_time(robot):
    robot.reset(0)
    settle(robot, 1)
    again = robot.execute(TARGETS[1])
    assert again.end_reason == REACHED
    assert again.substeps == SPEC.step.min_substeps
    assert abs(again.reward) < 2.0  # mm: standing still earns nothing


def test_stall_and_timeout_end_steps():
    weak = dataclasses.replace(SPEC, physics=dataclasses.replace(SPEC.physics, motor_force_n=(0.01,) * SPEC.n_joints))
    with PybulletRobot(weak) as robot:
        reasons = [robot.execute(TARGETS[0]).end_reason for _ in range(4)]
    assert STALL in reasons
    hasty = dataclasses.replace(SPEC, step=dataclasses.replace(SPEC.step, timeout_s=0.02))
    with PybulletRobot(hasty) as robot:
        result = robot.execute(TARGETS[3])
    assert result.end_reason == TIMEOUT and result.substeps == 5


def test_same_seed_same_actions_give_identical_observations_and_rewards():
    actions = [int(a) for a in np.random.default_rng(3).integers(0, 8, 80)]

    def trace(robot):
        return [(r.obs.tobytes(), r.reward, r.substeps, r.end_reason, r.body_pose.tobytes())
                for r in (robot.execute(TARGETS[a]) for a in actions)]

    with PybulletRobot(SPEC, seed=5) as a, PybulletRobot(SPEC, seed=5) as b:
        first = trace(a)
        assert trace(b) == first
        a.reset(5)
        assert trace(a) == first  # reset gives a fresh robot too


def test_two_instances_in_one_process_do_not_interfere():
    rng = np.random.default_rng(4)
    xs, ys = rng.integers(0, 8, 40), rng.integers(0, 8, 40)
    with PybulletRobot(SPEC) as solo:
        alone = [solo.execute(TARGETS[x]).obs.tobytes() for x in xs]
    a, b = PybulletRobot(SPEC), PybulletRobot(SPEC)
    together = []
    for x, y in zip(xs, ys):
        together.append(a.execute(TARGETS[x]).obs.tobytes())
        b.execute(TARGETS[y])
        b.frame(16, 12)
    b.close()
    together.append(a.observe().tobytes())  # a still works once b is gone
    a.close()
    assert together[:-1] == alone and together[-1] == alone[-1]


def test_headless_frame_has_the_right_shape_and_shows_something(robot):
    robot.reset(0)
    image = robot.frame(64, 48)
    assert image.shape == (48, 64, 3) and image.dtype == np.uint8
    assert image.std() > 5.0


def test_close_is_idempotent_and_pose_is_reported():
    robot = PybulletRobot(SPEC)
    pose = robot.body_pose()
    assert pose.shape == (7,) and abs(pose[0]) < 0.01 and abs(pose[1]) < 0.01
    assert np.linalg.norm(pose[3:]) == pytest.approx(1.0)
    robot.close()
    robot.close()
    with pytest.raises(RuntimeError):
        robot.observe()


def test_a_fallen_body_ends_the_step_and_the_loop_resets_the_robot():
    """With a tilt limit below the resting tilt every step counts as a fall: reward and progress
    are 0, and the decision loop starts a new episode (a reset) after each."""
    from modelac_cli.backends.base import FALLEN
    from modelac_cli.pipeline.rollout import rollout

    touchy = dataclasses.replace(SPEC, step=dataclasses.replace(SPEC.step, fallen_tilt_deg=1e-6))

    class Counting:
        episodes = 0

        def act(self, obs, step):
            return 6

        def observe(self, obs, action, result):
            assert result.end_reason == FALLEN and result.reward == 0.0 and result.progress == 0.0

        def end_episode(self):
            self.episodes += 1

    ctrl = Counting()
    with PybulletRobot(touchy) as robot:
        stats = rollout(robot, ctrl, 4)
    assert ctrl.episodes == 4 and stats.end_reasons["fallen"] == 4
    with PybulletRobot(SPEC) as robot:  # the real limit: the best gait does not count as falling
        assert all(robot.execute(TARGETS[BEST_CYCLE[i % 2]]).end_reason != FALLEN for i in range(100))
