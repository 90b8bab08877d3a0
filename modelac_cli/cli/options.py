"""Options shared by several commands, declared once."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal, Optional

import typer

# Fixed choices, spelled here so that `--help` needs no numpy import; tests/cli/test_conventions.py
# checks them against the pipeline's own tuples. train's come from its settings (pipeline/train/config.py).
from modelac_cli.pipeline.train.config import HELD_POSE_RULES, UNTRIED_RULES  # noqa: E402
from modelac_cli.tasks import TASK_NAMES  # noqa: E402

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
Task = one_of(TASK_NAMES)


def task_option(default_text: str):
    """--task of a command: what the rewards are paid for (docs/guide/tasks.md); `default_text`
    says what it is when not given."""
    return Annotated[Optional[Task], typer.Option(
        "--task", help=f"Task the rewards are paid for: forward, backward (mm per step), turn-left, turn-right (mrad of "
                       f"heading change per step minus a drift penalty); docs/guide/tasks.md [default: {default_text}].")]


GuiOpt = Annotated[bool, typer.Option("--gui", help="Show the pybullet GUI (needs a screen).")]
VideoOpt = Annotated[
    Optional[Path],
    typer.Option("--video", help="Record a video of the run to FILE.gif or FILE.mp4 (simulated robots; headless).", rich_help_panel="Video"),
]
VideoSizeOpt = Annotated[
    str, typer.Option("--video-size", help="Video frame size, WIDTHxHEIGHT in pixels, from 16x16 to 1920x1080 (even numbers for .mp4).", rich_help_panel="Video")
]
VideoFpsOpt = Annotated[
    float,
    typer.Option("--video-fps", help="Video frames per second of robot time, 1 to 50 for .gif, 1 to 60 for .mp4; the file plays at this rate (real time).", rich_help_panel="Video"),
]
VideoEveryOpt = Annotated[
    Optional[int],
    typer.Option("--video-every", help="Physics substeps between frames, 1 to 10000 [default: from --video-fps].", rich_help_panel="Video"),
]


def force_option(what: str):
    """--force of a command writing files: what it replaces (docs/guide/outputs.md)."""
    return Annotated[bool, typer.Option("--force", help=f"Replace {what} if it exists (without it an existing file is refused).")]


def video_settings(video: Optional[Path], size: str, fps: float, every: Optional[int]):
    """The pipeline's VideoSettings of the --video options, or None without --video."""
    if video is None:
        return None
    from modelac_cli.pipeline.pictures.video import VideoSettings, parse_size

    width, height = parse_size(size)
    return VideoSettings(path=str(video), width=width, height=height, fps=fps, every=every)




# ------------------------------------------------- options that depend on other options

OPTION_NEEDS: dict[str, dict[str, str]] = {
    "*": {"--video-size": "--video", "--video-fps": "--video", "--video-every": "--video"},
    "evaluate": {"--force": "--video"},
}
"""Per command ("*": every command having both): an option that does nothing without another,
refused when given alone instead of being ignored."""

OPTION_CONFLICTS: dict[str, list[tuple[str, str]]] = {
    "collect": [("--append", "--force")],
    "experiment": [("--jobs", "--scheduler")],
    "train": [("--replay", "--gui"), ("--replay", "--port")],
}
"""Per command: pairs of options of which one makes the other do nothing or contradicts it."""

_CONFLICT_WHY = {
    ("--append", "--force"): "--append adds to the log and --force replaces it",
    ("--jobs", "--scheduler"): "--jobs sets local worker processes; with --scheduler the cluster runs the trials",
    ("--replay", "--gui"): "--replay feeds a log through the learner, no robot runs",
    ("--replay", "--port"): "--replay feeds a log through the learner, no robot runs",
}


def _given(ctx, param) -> bool:
    """Whether the user gave this option (on the command line or through an environment variable)."""
    source = ctx.get_parameter_source(param.name)
    return getattr(source, "name", "") in ("COMMANDLINE", "ENVIRONMENT")


def refuse_idle_options(ctx) -> None:
    """Refuse, in one line, an option that does nothing in this command line (OPTION_NEEDS) or
    that contradicts another one given with it (OPTION_CONFLICTS). Runs before every command."""
    from modelac_cli.errors import InputError

    params = {opt: p for p in ctx.command.params for opt in p.opts if opt.startswith("--")}
    name = ctx.info_name
    needs = {**OPTION_NEEDS["*"], **OPTION_NEEDS.get(name, {})}
    for option, needed in needs.items():
        if option in params and needed in params and _given(ctx, params[option]) and ctx.params.get(params[needed].name) in (None, False):
            raise InputError(f"{option} does nothing without {needed}")
    for a, b in OPTION_CONFLICTS.get(name, []):
        if a in params and b in params and _given(ctx, params[a]) and _given(ctx, params[b]):
            raise InputError(f"{a} and {b} do not go together: {_CONFLICT_WHY[(a, b)]}")


def install_option_rules(command) -> None:
    """Make every command of the click group `command` (and of its sub-groups) run
    refuse_idle_options before its body: the rules hold in one place for every command."""
    for sub in command.commands.values():
        if hasattr(sub, "commands"):  # a group (export, import)
            install_option_rules(sub)
            continue
        if getattr(sub, "_modelac_rules", False):
            continue
        original = sub.invoke

        def invoke(ctx, original=original):
            refuse_idle_options(ctx)
            return original(ctx)

        sub.invoke = invoke
        sub._modelac_rules = True
