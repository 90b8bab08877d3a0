"""The progress bar measures the budget that will end the run, and at 80 columns nothing of its
counts and times is cut off (cli/render.step_progress), on the real crawler."""

import re

import pytest

from tests.conftest import run_modelac

TIME = re.compile(r"\d+:\d\d:\d\d")


def last_bar(stderr: str) -> str:
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert lines, "no progress bar"
    return lines[-1]


@pytest.mark.parametrize("columns", [80, 120])
def test_a_run_ended_by_its_minutes_counts_robot_time(tmp_path, columns):
    """--steps 100000 --minutes 0.05: the bar ends at the robot-time budget (3 s), not at a
    step count far from its total (it used to end at 77/100000)."""
    result = run_modelac("train", "--steps", 100000, "--minutes", 0.05, "--out", tmp_path / "t", env={"COLUMNS": str(columns)})
    assert result.returncode == 0, result.stderr
    bar = last_bar(result.stderr)
    assert "100000" not in bar and re.search(r" 3\.\d/3 (s|robot-s) ", bar), bar
    assert len(bar) <= columns and "…" not in bar and "..." not in bar, bar
    assert len(TIME.findall(bar)) == 2, bar  # elapsed and remaining, whole


def test_at_80_columns_the_longest_counts_fit(tmp_path):
    """The widest report a train run makes (six-digit counts, thousands of seconds, a long method
    name) keeps every field whole at 80 columns."""
    from rich.console import Console

    from modelac_cli.cli import render

    console = Console(width=80, file=open(tmp_path / "bar.txt", "w"), force_terminal=False)
    saved, render.err_console = render.err_console, console
    try:
        with render.step_progress("train modelac", 100000, enabled=True) as update:
            update({"done": 99999, "total": 100000, "robot_time_s": 8999.9, "reward_per_s": -9999.9, "extra": "1234 states"})
    finally:
        render.err_console = saved
        console.file.close()
    bar = last_bar((tmp_path / "bar.txt").read_text())
    assert "99999/100000" in bar and "robot 9000s" in bar and "rew -10000/s" in bar, bar
    assert len(TIME.findall(bar)) == 2 and "…" not in bar, bar
