"""The Gymnasium env on the pybullet crawler: Gymnasium's own checker, registration, and the same
decision steps as `collect`, checked against the log collect writes (trust the wire)."""

import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import modelac_cli.envs  # noqa: F401  (registers the ids)
from modelac_cli.errors import InputError
from modelac_cli.pipeline.collect import CollectConfig, collect
from modelac_cli.pipeline.interop.gym_env import ModelacEnv
from modelac_cli.pipeline.interop.gym_registration import env_id
from modelac_cli.store.episode_log import read_log
from tests.conftest import REPO


def test_check_env_passes_without_warnings():
    env = gym.make("modelac/Crawler-v0", render_mode="rgb_array").unwrapped  # with its spec: render modes get checked
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            check_env(env, skip_render_check=False)
    finally:
        env.close()


@pytest.mark.parametrize("order", ["import gymnasium as gym; e = gym.make('modelac_cli.envs:modelac/Crawler-v0')",
                                   "import modelac_cli.envs, gymnasium as gym; e = gym.make('modelac/Crawler-v0')"])
def test_gymnasium_make_finds_the_ids_by_module_or_after_the_import(order):
    code = f"{order}; o, _ = e.reset(seed=0); print(o.shape, e.spec.max_episode_steps); e.close()"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["(12,)", "1000"]


def test_importing_modelac_does_not_load_gymnasium():
    code = "import modelac_cli, sys; print('gymnasium' in sys.modules, 'numpy' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, timeout=60)
    assert out.stdout.split() == ["False", "False"], out.stderr


def test_env_ids_follow_the_robot_folders():
    assert env_id("crawler") == "modelac/Crawler-v0"
    assert env_id("my_robot") == "modelac/MyRobot-v0"
    assert "modelac/Real4leg-v0" in gym.registry


def test_same_seed_and_actions_give_the_steps_collect_logged(tmp_path):
    """collect --seed 7 --episode-steps 15 (30 steps, two episodes) against the env driven with
    the logged actions: reset(seed=7), 15 steps, reset(), 15 steps."""
    log_path = tmp_path / "collect.h5"
    collect(CollectConfig(policy="random", steps=30, seed=7, episode_steps=15, out=str(log_path)))
    steps = read_log(log_path).steps
    env_log = tmp_path / "env.h5"
    env = ModelacEnv("crawler", log=str(env_log))
    try:
        got = {"obs": [], "next_obs": [], "reward": [], "duration_s": [], "robot_time_s": [], "end_reason": []}
        for i, action in enumerate(steps["action"]):
            if i % 15 == 0:
                obs, info = env.reset(seed=7) if i == 0 else env.reset()
                assert info["episode"] == i // 15
            got["obs"].append(obs)
            obs, reward, terminated, truncated, info = env.step(int(action))
            assert not terminated and not truncated
            for key, value in (("next_obs", obs), ("reward", reward), ("duration_s", info["duration_s"]), ("robot_time_s", info["robot_time_s"])):
                got[key].append(value)
            got["end_reason"].append(info["end_reason"])
    finally:
        env.close()
    for key, values in got.items():
        np.testing.assert_array_equal(np.array(values), steps[key], err_msg=key)
    written = read_log(env_log)
    assert written.attrs["policy"] == "gymnasium"
    for key in ("obs", "next_obs", "action", "reward", "duration_s", "end_reason", "episode", "substeps", "body_pose"):
        np.testing.assert_array_equal(written.steps[key], steps[key], err_msg=key)


def test_action_mask_leaves_out_the_held_pose_and_the_step_still_runs():
    env = ModelacEnv("crawler")
    try:
        env.reset(seed=0)
        for _ in range(6):  # all legs down and back: reached once the joints settle
            obs, _, _, _, info = env.step(0)
        mask = info["action_mask"]
        assert mask.dtype == bool and not mask[0] and mask[1:].all()
        assert np.array_equal(env.action_masks(), mask)
        _, reward, _, _, info = env.step(0)  # executed anyway, as collect would
        assert info["substeps"] >= 24 and abs(reward) < 1.0
    finally:
        env.close()
    allow = ModelacEnv("crawler", held_pose="allow")
    try:
        allow.reset(seed=0)
        for _ in range(6):
            allow.step(0)
        assert allow.action_masks().all()
    finally:
        allow.close()


def test_render_gives_an_rgb_frame_and_bad_arguments_are_refused():
    env = ModelacEnv("crawler", render_mode="rgb_array")
    try:
        env.reset(seed=0)
        frame = env.render()
        assert frame.shape == (240, 320, 3) and frame.dtype == np.uint8 and frame.std() > 0
        with pytest.raises(Exception, match="pose index"):
            env.step(8)
    finally:
        env.close()
    with pytest.raises(Exception, match="render_mode"):
        ModelacEnv("crawler", render_mode="human")


def test_the_real4leg_env_drives_the_emulated_robot_and_the_wire_carries_each_pose(tmp_path):
    """real4leg over `modelac emulate` on a pty: each env step sends exactly the commanded pose's
    calibrated, clamped servo counts (the emulator's record of the link), and close() stops the robot."""
    from tests.backends.test_real4leg import CAL, ROBOT, SPEC as REAL, Emulator

    actions = [6, 7, 6, 7, 0, 3]
    with Emulator(tmp_path) as emu:
        env = gym.make("modelac/Real4leg-v0", port=emu.port, robot=str(ROBOT))  # the registered id, the tests' deadlines
        try:
            obs, _ = env.reset(seed=0)
            assert env.observation_space.contains(obs)
            for a in actions:
                obs, reward, terminated, truncated, info = env.step(a)
                assert np.isfinite(reward) and info["duration_s"] > 0 and not terminated
        finally:
            env.close()
        sent = [e["counts"] for e in emu.commands()][1:]  # the first is the driver's reset to the start pose; resends merged
        assert emu.wait_for("stop")
    expected = [CAL.safe_counts(REAL.u_to_angle(REAL.poses.targets_u[a])).tolist() for a in actions]
    assert sent == expected


def test_a_fall_terminates_the_episode_as_collect_resets_it(tmp_path, monkeypatch):
    """With a tilt limit below the resting tilt every step is a fall: the env says terminated, and
    reset() after each gives the observations collect logs when its loop resets the fallen robot."""
    import dataclasses

    from modelac_cli.backends.base import FALLEN
    from modelac_cli.backends.spec import load_robot
    from modelac_cli.pipeline import collect as collect_module
    from modelac_cli.pipeline.interop import gym_env

    spec = load_robot("crawler")
    touchy = dataclasses.replace(spec, step=dataclasses.replace(spec.step, fallen_tilt_deg=1e-6))
    monkeypatch.setattr(collect_module, "load_robot", lambda name, *a, **k: touchy)
    monkeypatch.setattr(gym_env, "load_robot", lambda name, *a, **k: touchy)
    log_path = tmp_path / "falls.h5"
    collect(CollectConfig(policy="cycle:6,7", steps=4, seed=2, out=str(log_path)))
    steps = read_log(log_path).steps
    assert (steps["end_reason"] == FALLEN).all() and steps["episode"].tolist() == [0, 1, 2, 3]
    env = ModelacEnv("crawler")
    try:
        obs, _ = env.reset(seed=2)
        for i, action in enumerate(steps["action"]):
            np.testing.assert_array_equal(obs, steps["obs"][i])
            obs, reward, terminated, truncated, info = env.step(int(action))
            assert terminated and not truncated and reward == 0.0 and info["end_reason"] == FALLEN
            np.testing.assert_array_equal(obs, steps["next_obs"][i])
            obs, _ = env.reset()
    finally:
        env.close()


BAD_ACTIONS = [
    # (action, why it is refused): Discrete(8).contains decides, as in Gymnasium's own envs (issue 29)
    (2.7, "a float was rounded down into pose 2"),
    (3.0, "a whole float is still no integer"),
    ("3", "a string was parsed into pose 3"),
    (np.float64(1.0), "a NumPy float"),
    (np.array([1]), "a 1-element array was taken as pose 1"),
    (np.array([[2]]), "a 1x1 array"),
    (None, "None"),
    (-1, "below the range"),
    (8, "past the last pose"),
    (np.int64(2**40), "a huge NumPy integer"),
    (2**70, "an integer no int64 holds"),
    ([1], "a list"),
]


@pytest.fixture(scope="module")
def crawler_env():
    env = ModelacEnv("crawler")
    env.reset(seed=0)
    yield env
    env.close()


@pytest.mark.parametrize("action,why", BAD_ACTIONS, ids=[why for _, why in BAD_ACTIONS])
def test_bad_actions_are_refused_before_the_robot_moves(crawler_env, action, why):
    before = crawler_env.robot.observe()
    with pytest.raises(InputError, match="is not a pose index: an integer in 0..7"):
        crawler_env.step(action)
    np.testing.assert_array_equal(crawler_env.robot.observe(), before)


def test_integer_actions_of_every_kind_are_taken(crawler_env):
    for action in (1, np.int64(2), np.int32(3), np.array(4), True):
        obs, *_ = crawler_env.step(action)
        assert crawler_env.observation_space.contains(obs)


BAD_ENVS = [
    # (gymnasium.make arguments, the line expected)
    (("modelac/Real4leg-v0",), {}, "give port= a device path"),
    (("modelac/Crawler-v0",), {"port": "/dev/ttyUSB0"}, "port= is for serial robots"),
    (("modelac/Crawler-v0",), {"robot": "no_such_robot"}, "no_such_robot"),
    (("modelac/Crawler-v0",), {"held_pose": "sometimes"}, "held_pose must be one of"),
]


@pytest.mark.parametrize("args,kwargs,needle", BAD_ENVS, ids=[n for _, _, n in BAD_ENVS])
def test_bad_env_arguments_are_one_line_in_python_words(args, kwargs, needle):
    with pytest.raises(InputError, match=needle) as info:
        gym.make(*args, **kwargs)
    assert "--" not in str(info.value)  # a Python user gives keywords, not command-line options


def test_a_step_after_termination_without_reset_raises(monkeypatch):
    """Every step a fall (tilt limit below the resting tilt): terminated, then step() must not go on."""
    import dataclasses

    from modelac_cli.backends.spec import load_robot
    from modelac_cli.pipeline.interop import gym_env

    spec = load_robot("crawler")
    touchy = dataclasses.replace(spec, step=dataclasses.replace(spec.step, fallen_tilt_deg=1e-6))
    monkeypatch.setattr(gym_env, "load_robot", lambda name, *a, **k: touchy)
    env = ModelacEnv("crawler")
    try:
        env.reset(seed=0)
        assert env.step(6)[2]
        with pytest.raises(RuntimeError, match="terminated.*reset"):
            env.step(7)
        env.reset()
        assert env.step(7)[2]  # a reset starts a new episode
    finally:
        env.close()
