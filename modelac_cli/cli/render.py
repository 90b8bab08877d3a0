"""Rich output shared by every command: progress on stderr, tables, JSON on stdout."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.table import Table

err_console = Console(stderr=True)
out_console = Console()
_quiet = False


def set_quiet(quiet: bool) -> None:
    """--quiet: no progress bars (summaries and errors still print)."""
    global _quiet
    _quiet = quiet


def progress_enabled() -> bool:
    return not _quiet


BAR_STEPS = 1000
"""Resolution of the progress bar: it counts thousandths of the budget that will end the work."""
WIDE_COLUMNS = 110
"""Terminal width from which the bar shows its long form: unit words, the reporter's extra text
(e.g. the states), a 40-column bar; below it, the compact form fits 80 columns."""


def budget_text(info: dict, compact: bool = False) -> tuple[float, str]:
    """The fraction of its budget a report says the work has used, and that budget's count: steps
    ("1282/3000 steps") or, when a robot-time budget is nearer its end, robot time ("5.2/15
    robot-min", seconds below two minutes): the bar measures the budget that will end the run.
    compact: without the unit words of steps ("1282/3000") and with "min"/"s" for robot time."""
    done, total = info.get("done", 0), max(info.get("total", 1), 1)
    fraction, text = done / total, f"{done}/{total}" + ("" if compact else " steps")
    budget_s = info.get("robot_time_budget_s")
    if budget_s:
        used_s = info.get("robot_time_s", 0.0)
        if used_s / budget_s >= fraction:
            fraction = used_s / budget_s
            unit = ("s" if compact else "robot-s") if budget_s < 120 else ("min" if compact else "robot-min")
            text = f"{used_s:.1f}/{budget_s:g} {unit}" if budget_s < 120 else f"{used_s / 60.0:.1f}/{budget_s / 60.0:g} {unit}"
    return min(max(fraction, 0.0), 1.0), text


def rate_text(info: dict, compact: bool = False) -> str:
    """The rate a report gives, named by what it measures: forward speed (speed_mm_s: travel along
    the reset heading) or the reward per second (reward_per_s, the learning signal's rate)."""
    digits = 0 if compact else 1
    if "reward_per_s" in info:
        return f"{'rew' if compact else 'reward'} {info['reward_per_s']:+.{digits}f}/s"
    if "speed_mm_s" in info:
        return f"fwd {info['speed_mm_s']:+.{digits}f} mm/s"
    if "task_speed" in info:  # another task's speed (pipeline/rollout.rate_report)
        name, short, value, unit = info["task_speed"]
        return f"{short if compact else name} {value:+.{digits}f} {unit}"
    return ""


@contextmanager
def step_progress(description: str, total: int, *, enabled: bool | None = None):
    """A progress bar over the work's budget: decision steps, or robot time when a robot-time
    budget ends the run first (budget_text), with robot time and the rate the reporter gives
    (rate_text). Yields the callback the pipeline reports through: {done, total (steps),
    robot_time_s, robot_time_budget_s (optional), speed_mm_s or reward_per_s, extra}. The bar
    appears at the first report, so a run that fails its input checks prints nothing but its
    error. Below WIDE_COLUMNS it is compact (no extra text, short labels, a short bar), so that at
    80 columns the counts and times are never cut."""
    compact = err_console.width < WIDE_COLUMNS
    columns = [
        TextColumn("[bold]{task.description}"),
        BarColumn(bar_width=10 if compact else 40),
        TextColumn("{task.fields[count]}"),
        TextColumn("robot {task.fields[robot_time]:.0f}s" if compact else "robot {task.fields[robot_time]:.1f} s"),
        TextColumn("{task.fields[rate]}"),
        *([] if compact else [TextColumn("{task.fields[extra]}")]),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
    ]
    progress = Progress(*columns, console=err_console, disable=not (progress_enabled() if enabled is None else enabled))
    task = None

    def update(info: dict) -> None:
        nonlocal task
        info = {"total": total, **info}
        fraction, count = budget_text(info, compact)
        fields = dict(count=count, robot_time=info.get("robot_time_s", 0.0), rate=rate_text(info, compact), extra=info.get("extra", ""))
        if task is None:
            progress.start()
            task = progress.add_task(description, total=BAR_STEPS, completed=round(fraction * BAR_STEPS), **fields)
        if "description" in info:  # a run of several stages names the one it is in
            progress.update(task, description=info["description"])
        progress.update(task, completed=round(fraction * BAR_STEPS), **fields)

    try:
        yield update
    finally:
        if task is not None:
            progress.stop()


def print_json(data) -> None:
    sys.stdout.write(json.dumps(data, indent=2, sort_keys=False, default=str) + "\n")
    sys.stdout.flush()


def key_value_table(title: str, data: dict) -> Table:
    table = Table(title=title, show_header=False, title_justify="left")
    table.add_column("key", style="bold")
    table.add_column("value")
    for key, value in data.items():
        if isinstance(value, float):
            text = f"{value:.4g}"
        elif isinstance(value, dict):
            text = ", ".join(f"{k}: {v}" for k, v in value.items())
        elif isinstance(value, list):
            text = " ".join(str(v) for v in value)
        else:
            text = str(value)
        table.add_row(key, text)
    return table
