"""`modelac export minari` and `modelac import minari`: logs to and from Minari datasets."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import JsonOpt, force_option

export_app = typer.Typer(help="Write modelac files in formats other tools read.", no_args_is_help=True)
import_app = typer.Typer(help="Turn data from other tools into modelac files.", no_args_is_help=True)
app.add_typer(export_app, name="export")
app.add_typer(import_app, name="import")

DatasetIdHelp = "Minari dataset id, (namespace/)(env/)name-vN, in MINARI_DATASETS_PATH (default ~/.minari/datasets)."


def _show(summary: dict, json_out: bool, title: str) -> None:
    from modelac_cli.cli.render import err_console, key_value_table, print_json

    if json_out:
        print_json(summary)
    else:
        err_console.print(key_value_table(title, summary))


@export_app.command("minari")
def export_minari(
    logs: Annotated[list[Path], typer.Argument(help="Experience logs of one robot and pose set.")],
    dataset_id: Annotated[str, typer.Option("--dataset-id", help=DatasetIdHelp)],
    force: Annotated[bool, typer.Option("--force", help="Replace a local dataset of the same id.")] = False,
    author: Annotated[Optional[str], typer.Option("--author", help="Author stored in the dataset's metadata.")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Write experience logs as a Minari dataset: one episode per log episode, with observations
    (joint rad, touch bits), actions (pose index), rewards (the robot's unit), terminations,
    truncations, and each step's duration and end reason in infos; robot, pose set and reward unit
    in the metadata.

    Example: modelac export minari data/random-s0.h5 --dataset-id modelac/crawler/random-v0
    """
    from modelac_cli.pipeline.interop.minari_io import ExportConfig, export_minari as run

    config = ExportConfig(logs=tuple(str(p) for p in logs), dataset_id=dataset_id, force=force, author=author)
    _show(run(config, command_line=command_line()), json_out, f"exported -> {dataset_id}")


@import_app.command("minari")
def import_minari(
    dataset_id: Annotated[str, typer.Argument(help=DatasetIdHelp)],
    out: Annotated[Path, typer.Option("--out", help="Experience log to write (HDF5). Its folder must exist.")],
    robot: Annotated[Optional[str], typer.Option("--robot", help="Robot the data is of [default: the dataset's modelac_robot].")] = None,
    force: force_option("the log (--out)") = False,
    json_out: JsonOpt = False,
) -> None:
    """Turn a Minari dataset of a modelac robot into an experience log, so fit-model, split and
    train --replay can learn from data recorded elsewhere.

    Example: modelac import minari modelac/crawler/random-v0 --out data/from-minari.h5
    """
    from modelac_cli.pipeline.interop.minari_io import ImportConfig, import_minari as run

    config = ImportConfig(dataset_id=dataset_id, out=str(out), robot=robot, force=force)
    _show(run(config, command_line=command_line()), json_out, f"imported {dataset_id} -> {out}")
