"""`modelac collect`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import force_option, task_option, GuiOpt, JsonOpt, PortOpt, PosesOpt, RobotOpt, SeedOpt, VideoEveryOpt, VideoFpsOpt, VideoOpt, VideoSizeOpt, video_settings


@app.command()
def collect(
    out: Annotated[Path, typer.Option("--out", help="Experience log to write (HDF5). Its folder must exist.")],
    robot: RobotOpt = "crawler",
    poses: PosesOpt = None,
    policy: Annotated[
        str, typer.Option("--policy", help="random (uniform poses) or cycle:I,J,K,... (repeat pose indices, an open-loop gait).")
    ] = "random",
    steps: Annotated[int, typer.Option("--steps", help="Decision steps to run.")] = 1000,
    seed: SeedOpt = 0,
    append: Annotated[bool, typer.Option("--append", help="Add to an existing log of the same robot and pose set.")] = False,
    episode_steps: Annotated[int, typer.Option("--episode-steps", help="Reset the robot every N steps; 0 = one episode.")] = 0,
    gui: GuiOpt = False,
    port: PortOpt = None,
    video: VideoOpt = None,
    video_size: VideoSizeOpt = "240x180",
    video_fps: VideoFpsOpt = 10.0,
    video_every: VideoEveryOpt = None,
    force: force_option("the log (--out) and the video") = False,
    task: task_option("robot.toml's [reward] task, forward") = None,
    json_out: JsonOpt = False,
) -> None:
    """Run a fixed policy on the robot and store every decision step in an experience log.

    The log is flushed at least twice a second: a run killed at any moment leaves a log that opens
    and holds every step up to the last flush.

    Example: modelac collect --robot crawler --policy random --steps 3000 --seed 0 --out data/random-s0.h5
    """
    from modelac_cli.cli.render import key_value_table, out_console, print_json, step_progress
    from modelac_cli.pipeline.collect import CollectConfig, collect as run_collect

    config = CollectConfig(
        robot=robot, poses=str(poses) if poses else None, policy=policy, steps=steps, seed=seed, out=str(out), append=append, episode_steps=episode_steps, gui=gui, port=port,
        video=video_settings(video, video_size, video_fps, video_every), force=force, task=task,
    )
    with step_progress(f"collect {policy}", steps) as progress:
        summary = run_collect(config, command_line=command_line(), on_progress=progress)
    if json_out:
        print_json(summary)
    else:
        out_console.print(key_value_table(f"collected {summary['n_steps']} steps -> {summary['out']}", summary))
