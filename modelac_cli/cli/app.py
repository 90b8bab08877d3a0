"""The typer application every command module registers on."""

from __future__ import annotations

import shlex
import sys

import typer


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
    """The command as the user typed it, for provenance."""
    return shlex.join(["modelac", *sys.argv[1:]])
