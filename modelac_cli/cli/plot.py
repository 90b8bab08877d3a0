"""`modelac plot`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app
from modelac_cli.cli.options import JsonOpt, force_option, one_of
CURVE_KINDS = ("eval", "window")
"""pictures/run_curves.py's curve kinds, spelled here so that --help loads no numpy (test_conventions checks)."""

CurveKind = one_of(CURVE_KINDS)


@app.command()
def plot(
    sources: Annotated[list[Path], typer.Argument(help="Train run folders and experiment folders.")],
    out: Annotated[Path, typer.Option("--out", help="Figure to write: .png, .svg or .pdf.")],
    curve: Annotated[
        Optional[CurveKind],
        typer.Option("--curve", help="eval: the experiments' evaluated checkpoints; window: the training speed per window of steps. Default: eval when every folder is an experiment, else window."),
    ] = None,
    best: Annotated[bool, typer.Option("--best-gait/--no-best-gait", help="Draw the best open-loop gait of the robot as a line.")] = True,
    title: Annotated[Optional[str], typer.Option("--title", help="Figure title.")] = None,
    force: force_option("the figure (--out)") = False,
    json_out: JsonOpt = False,
) -> None:
    """Learning curves of several runs: the mean over seeds and its min-max band, one line per
    method and number of states, against robot minutes.

    Examples:

        modelac plot runs/paper --out docs/learning.png

        modelac plot runs/train-s0 runs/train-s1 runs/train-s2 --out curves.png
    """
    from modelac_cli.cli.render import key_value_table, out_console, print_json
    from modelac_cli.pipeline.pictures.plot_runs import PlotConfig, plot as run

    summary = run(PlotConfig(sources=tuple(str(s) for s in sources), out=str(out), curve=curve, best_gait=best, title=title, force=force))
    if json_out:
        print_json(summary)
    else:
        out_console.print(key_value_table(f"plot -> {out}", {k: v for k, v in summary.items() if k != "groups"}))
        for label, g in summary["groups"].items():
            out_console.print(f"{label}: seeds {g['seeds']}, final {g['final_mean_mm_s']:+.1f} mm/s [{g['final_min_mm_s']:+.1f}, {g['final_max_mm_s']:+.1f}] at {g['minutes']:.2f} min", soft_wrap=True)
