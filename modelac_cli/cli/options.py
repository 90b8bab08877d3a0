"""Options shared by several commands, declared once."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

# Fixed choices, spelled here so that `--help` needs no numpy import; tests/cli/test_conventions.py
# checks them against the pipeline's own tuples. train's come from its settings (pipeline/train/config.py).
from modelac_cli.pipeline.train.config import HELD_POSE_RULES, UNTRIED_RULES  # noqa: E402

SPLIT_SCORES = ("heldout", "bic")
PRESETS = ("paper", "defaults", "fig4", "fig5", "fig6", "fig7")


def one_of(choices) -> object:
    """The type of an option taking one of fixed `choices`: typer lists them in --help, the shell
    completes them, and anything else is refused with one line naming them."""
    return Literal[tuple(choices)]


def _robot_names() -> tuple[str, ...]:
    from modelac_cli.backends.robot_folder import available_robots
    from modelac_cli.errors import InputError

    try:
        return tuple(available_robots()) or ("crawler",)
    except InputError:
        return ("crawler",)


Untried = one_of(UNTRIED_RULES)
HeldPose = one_of(HELD_POSE_RULES)
SplitScore = one_of(SPLIT_SCORES)
Preset = one_of(PRESETS)


def complete_robot(incomplete: str) -> list[str]:
    """Shell completion of --robot: the package's robot names (a path completes as a path)."""
    return [name for name in _robot_names() if name.startswith(incomplete)]


RobotName = str
"""A robot: a name under robots/ or the path of a robot folder (checked by load_robot)."""
ROBOT_HELP = (f"Robot: a name under robots/ ({', '.join(_robot_names())}) or the path of a robot folder "
              "holding robot.toml and poses.toml (docs/guide/robots.md).")

SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random draw; same seed and inputs give the same numbers.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout (progress stays on stderr).")]
RobotOpt = Annotated[RobotName, typer.Option("--robot", help=ROBOT_HELP, autocompletion=complete_robot)]
PosesOpt = Annotated[Optional[Path], typer.Option("--poses", help="Poses file (TOML) in place of the robot folder's poses.toml.")]
PortOpt = Annotated[
    Optional[str],
    typer.Option("--port", help="Serial link of a real robot: a device path (/dev/ttyUSB0) or a pyserial URL (socket://host:port)."),
]
GuiOpt = Annotated[bool, typer.Option("--gui", help="Show the pybullet GUI (needs a screen).")]
VideoOpt = Annotated[
    Optional[Path],
    typer.Option("--video", help="Record a video of the run to FILE.gif or FILE.mp4 (simulated robots; headless).", rich_help_panel="Video"),
]
VideoSizeOpt = Annotated[str, typer.Option("--video-size", help="Video frame size, WIDTHxHEIGHT in pixels.", rich_help_panel="Video")]
VideoFpsOpt = Annotated[
    float, typer.Option("--video-fps", help="Video frames per second of robot time; the file plays at this rate (real time).", rich_help_panel="Video")
]
VideoEveryOpt = Annotated[
    Optional[int],
    typer.Option("--video-every", help="Physics substeps between frames [default: from --video-fps].", rich_help_panel="Video"),
]


def video_settings(video: Optional[Path], size: str, fps: float, every: Optional[int]):
    """The pipeline's VideoSettings of the --video options, or None without --video."""
    if video is None:
        return None
    from modelac_cli.pipeline.pictures.video import VideoSettings, parse_size

    width, height = parse_size(size)
    return VideoSettings(path=str(video), width=width, height=height, fps=fps, every=every)


