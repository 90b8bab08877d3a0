"""The typer application every command module registers on."""

from __future__ import annotations

import shlex
import sys

from typing import Annotated

import typer
from typer.core import TyperOption

_display_type = TyperOption.display_type_rich


def _display_type_of_value(self, ctx):
    """A flag takes no value: help shows no type for it (typer shows <bool>)."""
    return None if self.is_flag else _display_type(self, ctx)


TyperOption.display_type_rich = _display_type_of_value


def _print_version(value: bool) -> None:
    if value:
        from modelac_cli import __version__

        typer.echo(__version__)
        raise typer.Exit(0)


app = typer.Typer(
    name="modelac",
    help=(
        "Teach many-jointed legged robots to walk with a model-based actor-critic "
        "(Kimura & Kobayashi). Typical pipeline: collect -> fit-model -> plan -> train -> evaluate; "
        "every stage reads and writes HDF5 files, `inspect` shows what any of them holds."
    ),
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode="markdown",
    context_settings={"help_option_names": ["-h", "--help"]},
)


@app.callback()
def _root(
    version: Annotated[
        bool, typer.Option("--version", is_eager=True, help="Print the modelac version and exit.", callback=_print_version)
    ] = False,
    quiet: Annotated[bool, typer.Option("--quiet", help="No progress bars (also accepted after the command name).")] = False,
) -> None:
    """Teach many-jointed legged robots to walk with a model-based actor-critic (Kimura & Kobayashi)."""
    if quiet:
        from modelac_cli.cli import render

        render.set_quiet(True)


def command_line() -> str:
    """The command as the user typed it, for provenance."""
    return shlex.join(["modelac", *sys.argv[1:]])
