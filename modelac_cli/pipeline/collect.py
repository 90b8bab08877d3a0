"""`modelac collect`: run a fixed behaviour policy on a robot and store every step in a log."""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import load_robot
from modelac_cli.errors import InputError
from modelac_cli.pipeline.controllers import make_policy
from modelac_cli.pipeline.rollout import ProgressFn, open_log, rollout
from modelac_cli.pipeline.pictures.video import VideoSettings, check_robot, check_settings, recorded_rollout
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.outputs import check_outputs, remove_replaced
from modelac_cli.tasks import check_task, task_of


@dataclass(frozen=True)
class CollectConfig:
    """Resolved settings of one `collect` run; stored in the log it writes."""

    robot: str = "crawler"
    """Robot: a name under robots/ or the path of a robot folder (docs/guide/robots.md)."""
    poses: str | None = None
    """Poses file in place of the robot folder's poses.toml; None: the folder's."""
    policy: str = "random"
    """Behaviour: `random` (uniform poses) or `cycle:I,J,K,...` (repeat pose indices)."""
    steps: int = 1000
    """Decision steps to run."""
    seed: int = 0
    """Seed of the policy's random draws and of the robot."""
    out: str = "data/log.h5"
    """Experience log to write."""
    append: bool = False
    """Add to an existing log of the same robot and pose set instead of refusing it."""
    episode_steps: int = 0
    """Reset the robot every this many steps (a new episode); 0 keeps one episode."""
    gui: bool = False
    """Open the pybullet GUI (needs a screen)."""
    port: str | None = None
    """Serial link of a real robot (device path or pyserial URL); None for simulated robots."""
    flush_interval_s: float = 0.5
    """Wall-time seconds between flushes of the log; a killed run loses at most this much."""
    video: VideoSettings | None = None
    """Record the whole run to a GIF or MP4 (simulated robots)."""
    force: bool = False
    """Replace an existing log (and video) instead of refusing it (docs/guide/outputs.md)."""
    task: str | None = None
    """Task the rewards are paid for (modelac_cli/tasks.py); None: robot.toml's [reward] task.
    Recorded in the log (attribute task); --append adds only to a log of the same task."""


def check_config(config: CollectConfig) -> None:
    checks.integer("--steps", config.steps, low=1)
    checks.integer("--episode-steps", config.episode_steps, low=0)
    checks.seed(config.seed)
    checks.number("flush interval", config.flush_interval_s, above=0)
    if config.task is not None:
        check_task(config.task)
    if config.video is not None:
        check_settings(config.video)
    if config.append and config.force:
        raise InputError("--append and --force do not go together: --append adds to the log and --force replaces it")


def collect_measure(config: CollectConfig) -> str:
    """What collect's speed (its task's: forward speed by default) and reward per second measured:
    this run's steps as they came."""
    resets = f"a reset every {config.episode_steps} steps" if config.episode_steps else "one episode"
    return (f"over all {config.steps} steps of this run of policy {config.policy} from the robot's reset ({resets}, no warm-up poses, "
            "every pose offered); evaluate measures trials after random warm-up poses, so its figures differ")


def collect(config: CollectConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    """Run the policy for `config.steps` decision steps and write (or append to) the log.

    Every input is checked before the robot moves or a file is created. Returns a summary.
    """
    check_config(config)
    out = Path(config.out)
    video_path = config.video.path if config.video is not None else None
    if config.append:
        if not out.exists():
            raise InputError(f"{out}: --append needs an existing log")
    check_outputs({"--out": out, "--video": video_path}, force=config.force, inputs=(config.poses,),
                  hints={"--out": "use --append to add to it, or --force to replace it, or choose another name",
                         **({"--video": "choose another name; --force, which would replace it, does not go with --append"} if config.append else {})},
                  appended=("--out",) if config.append else ())
    spec = load_robot(config.robot, Path(config.poses) if config.poses else None).with_task(config.task)
    check_robot(config.video, spec)
    if config.append:
        old = read_log(out)
        if old.attrs.get("robot") != spec.name or old.attrs.get("poses") != ",".join(spec.poses.patterns()):
            raise InputError(f"{out}: cannot append, the log is of robot {old.attrs.get('robot')!r} with poses {old.attrs.get('poses')!r}")
        if task_of(old.attrs) != spec.task:
            raise InputError(f"{out}: cannot append, the log's rewards are for the task {task_of(old.attrs)}, this run's for {spec.task} (--task)")
    rng = np.random.default_rng(config.seed)
    policy = make_policy(config.policy, spec.poses.n_actions, rng, spec)
    started = time.perf_counter()
    robot = open_robot(spec, seed=config.seed, gui=config.gui, port=config.port)
    try:
        remove_replaced(out, config.force and not config.append)
        with open_log(
            out,
            spec,
            {"seed": config.seed, "policy": config.policy, "command_line": command_line, "config": asdict(config)},
            append=config.append,
            flush_interval_s=config.flush_interval_s,
        ) as writer:
            steps = dict(writer=writer, first_episode=writer.first_episode, episode_steps=config.episode_steps,
                         seed=config.seed, on_progress=on_progress)
            if config.video is None:
                stats, video = rollout(robot, policy, config.steps, **steps), {}
            else:
                stats, video = recorded_rollout(config.video, robot, policy, config.steps, **steps)
        total = writer.n_written
    finally:
        robot.close()
    wall = time.perf_counter() - started
    return {
        "out": str(out),
        "robot": spec.name,
        "policy": config.policy,
        "task": spec.task,
        "seed": config.seed,
        **stats.summary(),
        "speeds_measured": collect_measure(config),
        "n_steps_in_log": total,
        **video,
        "wall_time_s": round(wall, 3),
    }
