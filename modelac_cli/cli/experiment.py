"""`modelac experiment`: the paper's experiments in one command."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import JsonOpt, Preset
from modelac_cli.cli.render import err_console, key_value_table, out_console, print_json, progress_enabled


def trial_progress():
    """A rich bar over trials (finished + failed of total) with the running and failed counts;
    returns (progress, callback for the pipeline)."""
    progress = Progress(
        TextColumn("[bold]experiment"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("running {task.fields[running]}  failed {task.fields[failed]}  skipped {task.fields[skipped]}  {task.fields[last]}"),
        TimeElapsedColumn(),
        console=err_console,
        disable=not progress_enabled(),
    )
    task = None

    def update(info: dict) -> None:
        nonlocal task
        if task is None:
            progress.start()
            task = progress.add_task("experiment", total=info["total"], running=0, failed=0, skipped=0, last="")
        last = f"{info['event']} {info['trial']}" if info.get("trial") else ""
        progress.update(task, completed=info["done"] + info["failed"], running=info["running"], failed=info["failed"],
                        skipped=info["skipped"], last=last)
        if info["event"] == "failed":
            err_console.print(f"[red]trial {info['trial']} failed[/red] (see trials/{info['trial']}/error.json)")

    return progress, update


@app.command()
def experiment(
    preset: Annotated[Optional[Preset], typer.Argument(help="paper (figures 4-7 at the paper's settings), defaults (figures 4-6 at train's own defaults), fig4 (13 states), fig5 (24), fig6 (46) or fig7 (Adj and AdjSp1..5, plan only); omit with --grid.")] = None,
    out: Annotated[Path, typer.Option("--out", help="Output folder: trials/TRIAL-ID/result.json, report.md, figures; run the command again to resume.")] = Path("runs/experiment"),
    grid: Annotated[Optional[Path], typer.Option("--grid", help="TOML grid instead of a preset: methods, states, stages, trials, minutes, random_steps, eval_steps, eval_trials, curve_points, a \\[train] table of train settings.")] = None,
    trials: Annotated[Optional[int], typer.Option("--trials", help="Trials (seeds 0..N-1) per cell [default: the grid's, 5].")] = None,
    minutes: Annotated[Optional[float], typer.Option("--minutes", help="Robot-time budget per training trial in minutes [default: the grid's, 15].")] = None,
    jobs: Annotated[int, typer.Option("--jobs", help="Local worker processes.")] = 2,
    scheduler: Annotated[Optional[str], typer.Option("--scheduler", help="dask.distributed scheduler address (tcp://host:8786): run the trials on that cluster (pip install 'modelac[cluster]').")] = None,
    json_out: JsonOpt = False,
) -> None:
    """Reproduce the paper's experiments: modelac, ac and rnd-dp on shared 13/24/46-state
    representations (figures 4-6) and rnd-dp planning on Adj/AdjSpK representations (figure 7),
    over seeds, in parallel; learning curves from checkpoints, a markdown report with tables and
    plots, speeds as a fraction of the best open-loop gait. Finished trials are skipped when the
    command runs again; a failed trial is reported (exit 1) and the others finish.

    Examples:

        modelac experiment paper --trials 5 --jobs 2 --out runs/paper

        modelac experiment fig4 --minutes 5 --out runs/fig4 --scheduler tcp://10.0.0.5:8786

        modelac experiment --grid my-grid.toml --out runs/custom
    """
    from modelac_cli.errors import InputError
    from modelac_cli.pipeline.experiment.grid import ExperimentConfig, run_experiment

    if (preset is None) == (grid is None):
        raise InputError("give a preset (paper, defaults, fig4, fig5, fig6, fig7) or --grid FILE.toml, not both")
    config = ExperimentConfig(preset=preset, grid_file=str(grid) if grid else None, out=str(out), trials=trials,
                              minutes=minutes, jobs=jobs, scheduler=scheduler)
    progress, update = trial_progress()
    try:
        summary = run_experiment(config, command_line=command_line(), on_progress=update)
    finally:
        if progress.live.is_started:  # a Progress stopped unstarted still prints a blank line (non-terminal stderr)
            progress.stop()
    if json_out:
        print_json(summary)
    else:
        shown = {k: summary[k] for k in ("out", "grid", "trials_total", "trials_run", "trials_skipped", "trials_failed", "wall_time_s", "report")}
        out_console.print(key_value_table(f"experiment {summary['grid']}", shown))
        for c in summary["training"]:
            f = c["final"]
            out_console.print(f"  {c['states']:>3} states  {c['method']:<8} {f['mean']:+7.1f} mm/s  [{f['min']:+.1f}, {f['max']:+.1f}]")
        for s in summary["stages"]:
            f = s["speed"]
            out_console.print(f"  plan {s['stage']:<8} {f['mean']:+7.1f} mm/s  [{f['min']:+.1f}, {f['max']:+.1f}]")
    if summary["trials_failed"]:
        raise typer.Exit(1)
