"""`modelac reuse`: a new task from stored experience (pipeline/train/reuse.py)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.learning import CONSERVATIVE_PENALTY  # plan's, in a module --help loads without numpy
from modelac_cli.cli.options import JsonOpt, Task
STAGES = {"fit": ("1/4", "relabel + fit with the pose before"), "fit_plain": ("2/4", "fit the points alone"), "plan": ("3/4", "conservative plan"),
          "train": ("4/4", "fine-tune")}
"""Each stage's number and short name, as the progress lines show them."""


@app.command()
def reuse(
    logs: Annotated[list[Path], typer.Argument(help="Experience logs of one robot and pose set (a finished run's log.h5, collect's logs), with body poses where they were paid for another task.")],
    task: Annotated[Task, typer.Option("--task", help="Task to learn: forward, backward (mm per step), turn-left, turn-right (mrad per step); the logs are relabelled for it (docs/guide/tasks.md).")],
    out: Annotated[Path, typer.Option("--out", help="Run folder: model.h5, model-plain.h5, plan.h5, reuse.json, then train's log.h5, snapshot.h5, config.json.")],
    minutes: Annotated[float, typer.Option("--minutes", help="Robot-minutes of fine-tuning from the plan; 0 stops after the plan.")] = 5.0,
    steps: Annotated[Optional[int], typer.Option("--steps", help="Most decision steps of fine-tuning (the first of --steps and --minutes ends it) [default: no limit].")] = None,
    seed: Annotated[int, typer.Option("--seed", help="Seed of the fine-tuning run (the fits and the plan draw nothing).")] = 0,
    states: Annotated[int, typer.Option("--states", help="Points of the representation fitted to the logs (fit-model --states); where no threshold gives exactly that many, the nearest count within 3.")] = 13,
    penalty: Annotated[float, typer.Option("--penalty", help="Conservative plan's uncertainty penalty K in the task's reward unit per step: a pair seen N times loses K / sqrt(N).")] = CONSERVATIVE_PENALTY,
    greedy_prob: Annotated[float, typer.Option("--greedy-prob", help="Probability the plan gives its planned action among the actions the logs support (plan --greedy-prob).")] = 0.7,
    init_scale: Annotated[float, typer.Option("--init-scale", help="The planned start's preferences times this: below 1 a less sure start, 0 a uniform one.")] = 1.0,
    force: Annotated[bool, typer.Option("--force", help="Replace an earlier reuse run in --out (a folder holding reuse.json); any other folder is refused.")] = False,
    json_out: JsonOpt = False,
) -> None:
    """Learn a new task from stored experience: relabel the logs for --task, fit the
    representation with the pose commanded last, plan conservatively, then start train (the
    defaults) from the plan and fine-tune on the robot for --minutes.

    The folder records the logs it reused (path and sha256, in reuse.json, config.json and every
    snapshot). Evaluate the plan alone with `modelac evaluate DIR/plan.h5 --task T`, the
    fine-tuned policy with `modelac evaluate DIR/snapshot.h5`.

    Example: modelac reuse runs/forward-s0/log.h5 --task backward --minutes 5 --out runs/back-s0
    """
    from modelac_cli.cli.render import err_console, key_value_table, out_console, print_json, progress_enabled, step_progress
    from modelac_cli.pipeline.train.reuse import ReuseConfig, reuse as run

    config = ReuseConfig(logs=tuple(str(p) for p in logs), task=task, out=str(out), minutes=minutes, steps=steps, seed=seed, states=states,
                         penalty=penalty, greedy_prob=greedy_prob, init_scale=init_scale, force=force)
    status = None  # the running stage's spinner: transient, so that an error stays the only line

    def stop_status() -> None:
        nonlocal status
        if status is not None:
            status.stop()
            status = None

    with step_progress(f"reuse 4/4 train {task}", 1) as bar:
        def progress(info: dict) -> None:
            nonlocal status
            if "stage" not in info:
                bar(info)
            elif progress_enabled():
                number, name = STAGES[info["stage"]]
                head = f"[bold]reuse {number}[/bold]"
                if info.get("done"):
                    stop_status()
                    if info["stage"] != "train":  # the bar and the summary show the run
                        err_console.print(f"{head} {name}: {_done_text(info['stage'], info['result'])}")
                elif info["stage"] == "train":
                    err_console.print(f"{head} {info['text']}")
                else:
                    status = err_console.status(f"{head} {info['text']}")
                    status.start()

        try:
            summary = run(config, command_line=command_line(), on_progress=progress)
        finally:
            stop_status()
    if json_out:
        print_json(summary)
        return
    shown = {k: v for k, v in summary.items() if k not in ("logs", "fit", "fit_plain", "plan", "train")}
    shown["logs"] = ", ".join(record["path"] for record in summary["logs"])
    out_console.print(key_value_table(f"reuse -> {out}", shown))
    for name in ("fit", "plan", "train"):
        if summary.get(name):
            out_console.print(key_value_table(name, {k: v for k, v in summary[name].items() if not isinstance(v, (list, dict))}))


def _done_text(stage: str, result: dict) -> str:
    """One line of what a stage made (the stage's file first)."""
    if stage in ("fit", "fit_plain"):
        asked = result.get("states_asked", result["n_points"])
        near = "" if asked == result["n_points"] else f"; {result['n_points']} points, the nearest count to --states {asked} a threshold gives on these logs"
        return f"{result['out']}: {result['n_states']} states, {result['tried_pairs']} tried pairs{near} ({result['wall_time_s']:.1f} s)"
    if stage == "plan":
        key, rate = next(((k, v) for k, v in result.items() if k.startswith("model_")), ("model rate", 0.0))
        return (f"{result['out']}: {result['states_planned']} states planned, {result['states_halted']} halts, "
                f"{result['visits_in_planned_states']:.0%} of the visits in planned states, {key} {rate:.1f} ({result['wall_time_s']:.1f} s)")
    return ""
