"""`modelac inspect`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from modelac_cli.cli.app import app
from modelac_cli.cli.options import JsonOpt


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
