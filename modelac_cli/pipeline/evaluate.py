"""`modelac evaluate`: the speed of a stored policy at its task (forward speed by default) on a robot, over several trials."""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import RobotSpec
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.controllers import HELD_POSE_RULES, RandomPolicy, make_snapshot_policy, policy_of
from modelac_cli.pipeline.rollout import ProgressFn, rollout
from modelac_cli.pipeline.pictures.video import VideoSettings, check_robot, check_settings, recorded_rollout
from modelac_cli.store.outputs import check_outputs
from modelac_cli.tasks import BACKWARD, DEFAULT_TASK, FORWARD, TURN_LEFT, TURN_RIGHT, check_task, task_info, task_of


@dataclass(frozen=True)
class EvaluateConfig:
    """Resolved settings of one `evaluate` run."""

    snapshot: str = "snapshot.h5"
    """Snapshot holding a policy (from plan or train), or `random` for the uniform random policy."""
    robot: str | None = None
    """Robot to run on (default: the snapshot's robot)."""
    steps: int = 500
    """Decision steps per trial."""
    trials: int = 5
    """Independent trials, each from a fresh robot."""
    seed: int = 0
    """Trial k uses seed + k for its action draws and warm-up."""
    greedy: bool | None = None
    """Take the most probable action; None: the snapshot's default (greedy for plan and rnd-dp)."""
    held_pose: str = "exclude"
    """exclude: never command the pose the robot already holds; allow: the policy as stored."""
    warmup_steps: int = 5
    """Random poses before each trial's measured steps, so trials start from different postures."""
    port: str | None = None
    """Serial link of a real robot."""
    video: VideoSettings | None = None
    """Record the first trial's measured steps (after the warm-up) to a GIF or MP4."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""
    task: str | None = None
    """Task whose speed is measured (tasks.py): None, the snapshot's (robot.toml's for random).
    Another task than the snapshot's measures how its policy does at that task (nothing is learned)."""


def run_trials(spec: RobotSpec, make_controller, config: EvaluateConfig, on_progress: ProgressFn | None = None) -> list[dict]:
    """Run `config.trials` trials; make_controller(rng) builds the policy of one trial."""
    check_robot(config.video, spec)
    results = []
    for k in range(config.trials):
        seed = config.seed + k
        rng = np.random.default_rng(seed)
        robot = open_robot(spec, seed=seed, port=config.port)
        try:
            obs = robot.reset(seed)
            if config.warmup_steps:
                rollout(robot, RandomPolicy(spec.poses.n_actions, rng), config.warmup_steps, obs=obs)
                obs = robot.observe()
            controller = make_controller(rng)

            def progress(info, k=k):
                if on_progress is not None:
                    on_progress({**info, "done": k * config.steps + info["done"], "total": config.trials * config.steps, "extra": f"trial {k + 1}/{config.trials}"})

            if k == 0 and config.video is not None:
                stats, video = recorded_rollout(config.video, robot, controller, config.steps, obs=obs, on_progress=progress)
            else:
                stats, video = rollout(robot, controller, config.steps, obs=obs, on_progress=progress), {}
        finally:
            robot.close()
        results.append({"trial": k, "seed": seed, **stats.summary(), **video})
    return results


def summarise(results: list[dict], task: str = DEFAULT_TASK) -> dict:
    """Mean, spread and per-trial values of the task's speed (forward: forward_speed_mm_s)."""
    info = task_info(task)
    speeds = np.array([r[info.speed_key] for r in results])
    return {
        info.speed_key: float(speeds.mean()),
        "min": float(speeds.min()),
        "max": float(speeds.max()),
        "std": float(speeds.std()),
        "trials": len(results),
        f"per_trial_{info.speed_unit.replace('/', '_')}": speeds.tolist(),
    }


def speed_words(task: str) -> str:
    """What a task's speed figure is, in words with its unit."""
    return {FORWARD: "forward speed (mm/s along the reset heading)", BACKWARD: "backward speed (mm/s against the reset heading)",
            TURN_LEFT: "left turn rate (deg/s of heading change, counter-clockwise)",
            TURN_RIGHT: "right turn rate (deg/s of heading change, clockwise)"}[task]


def check_config(config: EvaluateConfig) -> None:
    checks.integer("--steps", config.steps, low=1)
    checks.integer("--trials", config.trials, low=1)
    checks.integer("--warmup-steps", config.warmup_steps, low=0)
    checks.choice("--held-pose", config.held_pose, HELD_POSE_RULES)
    checks.seed(config.seed)
    checks.seed(config.seed + config.trials - 1, "--seed plus --trials")
    if config.task is not None:
        check_task(config.task)
    if config.video is not None:
        check_settings(config.video)
    check_outputs({"--video": config.video.path if config.video is not None else None}, force=config.force,
                  inputs=() if config.snapshot == "random" else (config.snapshot,))


def evaluate(config: EvaluateConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    check_config(config)
    started = time.perf_counter()
    if config.snapshot == "random":
        from modelac_cli.backends.spec import load_robot

        spec = load_robot(config.robot or "crawler").with_task(config.task)
        results = run_trials(spec, lambda rng: RandomPolicy(spec.poses.n_actions, rng), config, on_progress)
        info, snap_task = {"policy": "random", "n_states": 0, "greedy": False}, None
    else:
        snap = snapshots.read(config.snapshot)
        snap_task = task_of(snap.attrs)
        spec = snapshots.robot_of(snap, config.robot).with_task(config.task)
        _, _, use_greedy = policy_of(snap, config.greedy)
        results = run_trials(spec, lambda rng: make_snapshot_policy(snap, rng, config.greedy, spec, config.held_pose)[0], config, on_progress)
        info = {"policy": str(Path(config.snapshot)), "n_states": snap.n_states, "greedy": use_greedy, "stage": snap.attrs.get("stage")}
    video = {k: v for k, v in results[0].items() if k.startswith("video")}
    measured = (f"{speed_words(spec.task)} of the {'greedy' if info['greedy'] else 'sampled'} policy, mean over "
                f"{config.trials} trials of {config.steps} steps, each after {config.warmup_steps} random warm-up poses, "
                + ("every pose offered (random policy)" if config.snapshot == "random" else f"held pose {config.held_pose}"))
    if snap_task is not None and snap_task != spec.task:
        measured += f"; the policy was learned for the task {snap_task}"
    return {**info, "robot": spec.name, "task": spec.task, **summarise(results, spec.task), "speeds_measured": measured, **video, "steps": config.steps, "results": results, "wall_time_s": round(time.perf_counter() - started, 3)}
