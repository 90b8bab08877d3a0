"""Rich output shared by every command: progress on stderr, tables, JSON on stdout."""

from __future__ import annotations

import json
import sys
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn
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


@contextmanager
def step_progress(description: str, total: int, *, enabled: bool | None = None):
    """A progress bar over decision steps showing robot time and forward speed. Yields the
    callback the pipeline reports through. The bar appears at the first report, so a run that
    fails its input checks prints nothing but its error."""
    progress = Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("robot {task.fields[robot_time]:7.1f} s"),
        TextColumn("speed {task.fields[speed]:+7.1f} mm/s"),
        TextColumn("{task.fields[extra]}"),
        TimeElapsedColumn(),
        TimeRemainingColumn(),
        console=err_console,
        disable=not (progress_enabled() if enabled is None else enabled),
    )
    task = None

    def update(info: dict) -> None:
        nonlocal task
        if task is None:
            progress.start()
            task = progress.add_task(description, total=info.get("total", total), robot_time=0.0, speed=0.0, extra="")
        if "description" in info:  # a run of several stages names the one it is in
            progress.update(task, description=info["description"], total=info.get("total", total))
        progress.update(
            task,
            completed=info["done"],
            robot_time=info.get("robot_time_s", 0.0),
            speed=info.get("speed_mm_s", 0.0),
            extra=info.get("extra", ""),
        )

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
