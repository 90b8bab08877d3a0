"""Gait videos: frame count, size and motion of a recorded GIF, numbers unchanged by recording, no
half-written file after a kill, and the ground painter against a ray it can compute by hand."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pybullet as pb
import pytest
from PIL import Image

from modelac_cli.backends.camera import FADE_LEVELS, PALETTE, TILE_M, GroundPainter
from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate
from modelac_cli.pipeline.pictures.video import Glyphs, VideoSettings
from modelac_cli.store.episode_log import read_log
from tests.conftest import REPO, assert_one_line_error, run_modelac


def gif_frames(path):
    with Image.open(path) as im:
        frames, durations = [], []
        for k in range(im.n_frames):
            im.seek(k)
            frames.append(np.asarray(im.convert("RGB")))
            durations.append(im.info["duration"])
    return np.stack(frames), durations


def test_collect_records_a_50_step_gif(tmp_path):
    log, video = tmp_path / "log.h5", tmp_path / "gait.gif"
    result = run_modelac("collect", "--policy", "random", "--steps", 50, "--seed", 3, "--out", log,
                         "--video", video, "--video-size", "160x120", "--video-every", 12, "--json")
    assert result.returncode == 0, result.stderr
    substeps = int(read_log(log).steps["substeps"].sum())
    expected = 1 + substeps // 12  # the starting posture, then every 12th physics substep
    assert f'"video_frames": {expected}' in result.stdout
    frames, durations = gif_frames(video)
    assert frames.shape[1:] == (120, 160, 3)
    # Pillow merges a frame identical to the one before into it (durations add): playback time is kept
    assert len(frames) > expected // 2 and sum(durations) == pytest.approx(expected * 100, abs=expected)
    below = frames[:, 40:]  # under the caption: the robot and the ground it walks on
    changed = [not np.array_equal(below[k + 1], below[k]) for k in range(len(frames) - 1)]
    assert np.mean(changed) > 0.5 and not np.array_equal(below[0], below[-1])
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_recording_changes_no_number(tmp_path):
    base = EvaluateConfig(snapshot="random", steps=40, trials=2, seed=7)
    plain = evaluate(base)
    filmed = evaluate(EvaluateConfig(**{**base.__dict__, "video": VideoSettings(str(tmp_path / "e.gif"), 64, 48)}))
    assert filmed["per_trial_mm_s"] == plain["per_trial_mm_s"]
    assert filmed["video_frames"] > 10 and (tmp_path / "e.gif").is_file()


def test_bad_video_requests_are_refused_before_the_robot_moves(tmp_path):
    log = tmp_path / "log.h5"
    assert_one_line_error(run_modelac("collect", "--steps", 5, "--out", log, "--video", tmp_path / "v.avi"), ".gif or .mp4")
    assert_one_line_error(run_modelac("evaluate", "random", "--steps", 5, "--video", tmp_path / "v.gif", "--video-size", "big"), "WIDTHxHEIGHT")
    (tmp_path / "old.gif").write_bytes(b"x")
    assert_one_line_error(run_modelac("evaluate", "random", "--steps", 5, "--video", tmp_path / "old.gif"), "already exists")
    real = run_modelac("collect", "--robot", "real4leg", "--port", "socket://127.0.0.1:9", "--steps", 5, "--out", log, "--video", tmp_path / "r.gif")
    assert_one_line_error(real, "--video needs a simulated robot")
    assert not log.exists()


def test_killed_recording_leaves_no_video_under_its_name(tmp_path):
    video = tmp_path / "v.gif"
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    cmd = [sys.executable, "-m", "modelac_cli", "collect", "--steps", "100000", "--out", str(tmp_path / "l.h5"), "--video", str(video)]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 60
    while not (tmp_path / "l.h5").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    assert not video.exists()


def test_ground_painter_meets_the_ground_where_a_hand_computed_ray_does():
    client = pb.connect(pb.DIRECT)
    try:
        eye_h, target = 1.0, (0.3 * TILE_M, 0.4 * TILE_M, 0.0)  # looking straight down from 1 m
        view = pb.computeViewMatrix([target[0], target[1], eye_h], target, [0, 1, 0], physicsClientId=client)
        proj = pb.computeProjectionMatrixFOV(fov=90.0, aspect=1.0, nearVal=0.01, farVal=10.0, physicsClientId=client)
    finally:
        pb.disconnect(client)
    image = GroundPainter(view, proj, 41, 41).paint(view)
    # centre pixel: tile (0, 0), even; with a 90 degree field the edge pixels reach ~1 m to either side
    assert tuple(image[20, 20]) == tuple(PALETTE[0])
    x_right = target[0] + eye_h * (1 - 1 / 41)  # centre of the rightmost pixel column, metres
    odd = (int(np.floor(x_right / TILE_M)) + int(np.floor(target[1] / TILE_M))) & 1
    assert tuple(image[20, 40]) == tuple(PALETTE[odd * FADE_LEVELS])


def test_caption_glyphs_write_white_on_black_in_the_corner():
    frame = np.full((60, 120, 3), 128, np.uint8)
    Glyphs().stamp(frame, "pose 6\nspeed +1.0")
    corner = frame[:30, :60]
    assert corner.max() > 200 and corner.min() == 0  # antialiased white text on black
    assert (frame[50:, 100:] == 128).all()


def test_the_caption_names_the_tasks_speed_in_its_unit():
    """The caption's running speed is the robot's task's, named and in the unit its summaries use:
    100 mrad of left turn over 2 s of robot time is 2.86 deg/s ("left"), 100 mm forward 50 mm/s."""
    from types import SimpleNamespace

    from modelac_cli.pipeline.pictures.video import CaptionedController

    class Inner:
        def act(self, obs, step):
            return 1

        def observe(self, obs, action, result):
            pass

    shown = {}
    for task in ("turn-left", "forward"):
        recorder = SimpleNamespace(caption="")
        captioned = CaptionedController(Inner(), recorder, ["p0", "p1"], task)
        captioned.act(None, 0)
        captioned.observe(None, 1, SimpleNamespace(progress=100.0, duration_s=2.0))
        captioned.act(None, 1)
        shown[task] = recorder.caption.splitlines()[-1]
    assert shown["turn-left"] == "left    +2.9 deg/s"  # 50 mrad/s x 0.0573 deg/mrad
    assert shown["forward"] == "fwd   +50.0 mm/s"
