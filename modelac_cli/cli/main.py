"""The `modelac` command line: thin typer commands over the pipeline functions.

Errors: a usage or input error prints one line on stderr and exits 2; a robot fault exits 3; a
traceback only with --debug (anywhere on the command line) or MODELAC_DEBUG=1.
"""

from __future__ import annotations

import logging
import os
import shlex
import sys
from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli import __version__
from modelac_cli.errors import InputError, RobotFault

app = typer.Typer(
    name="modelac",
    help=(
        "Teach many-jointed legged robots to walk with a model-based actor-critic "
        "(Kimura & Kobayashi). Typical pipeline: collect -> fit-model -> plan -> train -> evaluate; "
        "every stage reads and writes HDF5 files, `inspect` shows what any of them holds."
    ),
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def command_line() -> str:
    return shlex.join(["modelac", *sys.argv[1:]])


SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random draw; same seed and inputs give the same numbers.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout (progress stays on stderr).")]
RobotOpt = Annotated[str, typer.Option("--robot", help="Robot name, a folder under robots/ (crawler: the pybullet simulation).")]


@app.command()
def collect(
    out: Annotated[Path, typer.Option("--out", help="Experience log to write (HDF5). Its folder must exist.")],
    robot: RobotOpt = "crawler",
    policy: Annotated[
        str, typer.Option("--policy", help="random (uniform poses) or cycle:I,J,K,... (repeat pose indices, an open-loop gait).")
    ] = "random",
    steps: Annotated[int, typer.Option("--steps", help="Decision steps to run.")] = 1000,
    seed: SeedOpt = 0,
    append: Annotated[bool, typer.Option("--append", help="Add to an existing log of the same robot and pose set.")] = False,
    episode_steps: Annotated[int, typer.Option("--episode-steps", help="Reset the robot every N steps; 0 = one episode.")] = 0,
    gui: Annotated[bool, typer.Option("--gui", help="Show the pybullet GUI (needs a screen).")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Run a fixed policy on the robot and store every decision step in an experience log.

    The log is flushed at least twice a second: a run killed at any moment leaves a log that opens
    and holds every step up to the last flush.

    Example: modelac collect --robot crawler --policy random --steps 3000 --seed 0 --out data/random-s0.h5
    """
    from modelac_cli.cli.render import err_console, key_value_table, print_json, step_progress
    from modelac_cli.pipeline.collect import CollectConfig, collect as run_collect

    config = CollectConfig(
        robot=robot, policy=policy, steps=steps, seed=seed, out=str(out), append=append, episode_steps=episode_steps, gui=gui
    )
    with step_progress(f"collect {policy}", steps) as progress:
        summary = run_collect(config, command_line=command_line(), on_progress=progress)
    if json_out:
        print_json(summary)
    else:
        err_console.print(key_value_table(f"collected {summary['n_steps']} steps -> {summary['out']}", summary))


@app.command()
def inspect(
    file: Annotated[Path, typer.Argument(help="An experience log or a snapshot.")],
    json_out: JsonOpt = False,
) -> None:
    """Show what a modelac file holds: kind, robot, steps, end reasons, forward speed, provenance."""
    from modelac_cli.cli.render import key_value_table, out_console, print_json
    from modelac_cli.pipeline.inspect import inspect_file

    info = inspect_file(file)
    if json_out:
        print_json(info)
    else:
        out_console.print(key_value_table(f"{file} ({info['kind']})", info))


@app.command()
def version() -> None:
    """Print the modelac version."""
    typer.echo(__version__)


def _fail(message: str, code: int) -> None:
    first = " ".join(str(message).split()) or "error"
    sys.stderr.write(f"modelac: error: {first}\n")
    sys.stderr.flush()
    sys.exit(code)


def main(argv: Optional[list[str]] = None) -> None:
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args or os.environ.get("MODELAC_DEBUG") == "1"
    args = [a for a in args if a != "--debug"]
    sys.argv = [sys.argv[0], *args]
    level = os.environ.get("MODELAC_LOG_LEVEL")
    if level:
        logging.basicConfig(level=level.upper(), stream=sys.stderr, format="%(name)s: %(message)s")
    try:
        result = app(args=args, prog_name="modelac", standalone_mode=False)
    except typer.Exit as exc:
        sys.exit(exc.exit_code)
    except typer.Abort:
        _fail("interrupted", 130)
    except typer.TyperException as exc:
        if debug:
            raise
        _fail(exc.format_message(), 2)
    except InputError as exc:
        if debug:
            raise
        _fail(str(exc), exc.exit_code)
    except RobotFault as exc:
        if debug:
            raise
        _fail(f"robot fault: {exc}", exc.exit_code)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    if isinstance(result, int) and result:
        sys.exit(result)


if __name__ == "__main__":
    main()
