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
        typer.Option("--curve", help="eval: the experiments' evaluated checkpoints (forward speed on fresh robots); window: the training reward per second per window of steps. Default: eval when every folder is an experiment, else window."),
    ] = None,
    best: Annotated[bool, typer.Option("--best-gait/--no-best-gait", help="Draw the best open-loop gait of the robot as a line (a forward speed: on eval curves only).")] = True,
    title: Annotated[Optional[str], typer.Option("--title", help="Figure title.")] = None,
    force: force_option("the figure (--out)") = False,
    json_out: JsonOpt = False,
) -> None:
    """Learning curves of several runs: the mean over seeds and its min-max band, one line per
    group of runs with the same settings but the seed (labelled by method, states and the settings
    the groups differ in), against robot minutes.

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
            what = "forward speed" if summary["quantity"] == "forward_speed_mm_s" else "training reward per second"
            unit = " mm/s" if summary["quantity"] == "forward_speed_mm_s" else "/s"
            out_console.print(f"{label}: seeds {g['seeds']}, final {what} {g['final_mean']:+.1f}{unit} [{g['final_min']:+.1f}, {g['final_max']:+.1f}] at {g['minutes']:.2f} min", soft_wrap=True)
