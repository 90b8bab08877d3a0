"""`modelac lab`: the research variants that were tried and not adopted, kept reproducible.

`lab train` is `train` with every setting as an option: the product's that `train` leaves to
config files, and each lab variant's (modelac_cli/lab) in a panel of its own. `lab list` names the
variants, what they measured and where the notebook has their rows.
"""

from __future__ import annotations

from typing import Annotated

import typer

from modelac_cli.cli.app import app
from modelac_cli.cli.render import out_console, print_json

lab_app = typer.Typer(
    help="Research variants of the learner, tried and not adopted: reproducible, apart from train. "
         "The rows of the lab notebook (docs/lab/notebook.md) run here.",
    no_args_is_help=True,
    rich_markup_mode="markdown",
)
app.add_typer(lab_app, name="lab")

LAB_TRAIN_HELP = """`train` with every setting as an option, the lab variants' included.

A variant's settings are off at their defaults; give one to turn it on. `modelac lab list` names
the variants. A --config file may set the same settings.

Example:

    modelac lab train --rate-baseline 0.01 --minutes 15 --seed 0 --out runs/lab-rate
"""


def _register() -> None:
    from modelac_cli.cli.learning import run_train_command
    from modelac_cli.cli.train_command import lab_panels, make_command

    lab_app.command("train", help=LAB_TRAIN_HELP)(make_command(run_train_command, lab_panels()))


_register()


@lab_app.command("list")
def list_variants(json_out: Annotated[bool, typer.Option("--json", help="Print the list as JSON on stdout.")] = False) -> None:
    """The lab variants: their options, what they measured, and their notebook entry."""
    from dataclasses import fields

    from modelac_cli.lab import NOTEBOOK, variants
    from modelac_cli.pipeline.train.config import flag_of

    rows = [{"variant": v.name, "options": [flag_of(f.name) for f in fields(v.settings)], "summary": v.summary,
             "notebook": f"{NOTEBOOK}: {v.notebook}"} for v in variants()]
    if json_out:
        print_json(rows)
        return
    from rich.table import Table

    table = Table(title="lab variants (modelac lab train OPTION ...)", show_lines=False)
    for column in ("variant", "options", "measured", "notebook entry"):
        table.add_column(column, overflow="fold")
    for row in rows:
        table.add_row(row["variant"], " ".join(row["options"]), row["summary"], row["notebook"].split(": ", 1)[1])
    out_console.print(table)
