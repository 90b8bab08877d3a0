"""`inspect`'s forward speed from logged body poses, against poses placed by hand."""

import numpy as np

from modelac_cli.pipeline.inspect import _forward_speed


def _steps(xy, yaw, episode, dt=0.05):
    n = len(xy)
    pose = np.zeros((n, 7))
    pose[:, :2] = xy
    pose[:, 5], pose[:, 6] = np.sin(np.asarray(yaw) / 2), np.cos(np.asarray(yaw) / 2)
    return {"body_pose": pose, "episode": np.asarray(episode), "duration_s": np.full(n, dt)}


def test_speed_is_travel_along_each_episodes_first_heading_per_second():
    # episode 0 walks +x at 20 mm per 0.05 s step; episode 1 starts facing +y and walks +y
    xs = np.arange(5) * 0.02
    xy = np.r_[np.c_[xs, 0 * xs], np.c_[0 * xs + 3.0, xs]]
    yaw = np.r_[np.zeros(5), np.full(5, np.pi / 2)]
    steps = _steps(xy, yaw, [0] * 5 + [1] * 5)
    assert abs(_forward_speed(steps, reward=-1.0, robot_time=0.5) - 400.0) < 1e-9


def test_turning_in_place_makes_no_speed_and_unknown_poses_fall_back_to_reward():
    yaw = np.linspace(0, 6, 8)
    steps = _steps(np.zeros((8, 2)), yaw, [0] * 8)
    assert abs(_forward_speed(steps, reward=5.0, robot_time=1.0)) < 1e-9
    steps["body_pose"][:] = np.nan
    assert _forward_speed(steps, reward=5.0, robot_time=2.0) == 2.5
