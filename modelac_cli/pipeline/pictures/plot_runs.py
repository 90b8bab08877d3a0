"""`modelac plot`: learning curves of several runs in one figure, grouped by method and number of
states: the mean over the group's seeds as a line, their min-max as a band, robot minutes on x,
and the robot's best open-loop gait (robots/<robot>/best_gait.json) as a dashed line.

Averaging: `eval` curves (an experiment's evaluated checkpoints) are aligned by point (every
seed of a cell has its checkpoints at the same fractions of the budget; x is their mean time);
`window` curves are interpolated onto `GRID_POINTS` common times, from the latest first row to the
earliest last row of the group, so every seed covers every plotted time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.pipeline.experiment.report import best_gait
from modelac_cli.pipeline.pictures.run_curves import RunCurve, load
from modelac_cli.store.outputs import check_outputs

GRID_POINTS = 60
PLOT_SUFFIXES = (".png", ".svg", ".pdf")


@dataclass(frozen=True)
class PlotConfig:
    """Settings of one `plot` run."""

    sources: tuple[str, ...]
    """Train run folders and experiment folders."""
    out: str
    """Figure to write: .png, .svg or .pdf."""
    curve: str | None = None
    """eval (experiments' evaluated checkpoints) or window (training speed); None: eval when
    every source is an experiment, else window."""
    best_gait: bool = True
    """Draw the robot's best open-loop gait as a line."""
    title: str | None = None
    """Figure title; None: made from the sources."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""


@dataclass(frozen=True)
class GroupCurve:
    """Mean and spread of one group. minutes, mean, low, high: (K,); seeds: the runs' seeds."""

    label: str
    minutes: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    seeds: tuple[int, ...]


def aggregate(curves: list[RunCurve], kind: str) -> list[GroupCurve]:
    """One GroupCurve per (method, states), in order of first appearance."""
    groups: dict[str, list[RunCurve]] = {}
    with_preset = len({c.preset for c in curves}) > 1
    for c in curves:
        groups.setdefault(c.group(with_preset), []).append(c)
    out = []
    for label, runs in groups.items():
        if kind == "eval":
            k = min(len(r.speed) for r in runs)
            minutes = np.mean([r.minutes[:k] for r in runs], axis=0)
            values = np.array([r.speed[:k] for r in runs])
        else:
            start, stop = max(r.minutes[0] for r in runs), min(r.minutes[-1] for r in runs)
            minutes = np.linspace(start, stop, GRID_POINTS) if stop > start else np.array([start])
            values = np.array([np.interp(minutes, r.minutes, r.speed) for r in runs])
        out.append(GroupCurve(label, minutes, values.mean(axis=0), values.min(axis=0), values.max(axis=0),
                              tuple(sorted(r.seed for r in runs))))
    return out


def draw(groups: list[GroupCurve], kind: str, reference: dict | None, title: str, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.8))
    for g in groups:
        line = ax.plot(g.minutes, g.mean, lw=2, marker="o" if kind == "eval" else None, ms=4,
                       label=f"{g.label} ({len(g.seeds)} seed{'s' if len(g.seeds) != 1 else ''})")[0]
        if len(g.seeds) > 1:
            ax.fill_between(g.minutes, g.low, g.high, color=line.get_color(), alpha=0.18, lw=0)
    if reference:
        ax.axhline(reference["speed_mm_s"], color="#777", ls="--", lw=1.2,
                   label=f"best open-loop gait cycle:{reference['cycle']} ({reference['speed_mm_s']:.0f} mm/s)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("robot time (min)")
    ax.set_ylabel("forward speed (mm/s), evaluated on fresh robots" if kind == "eval" else "training reward per second (mm/s), per window")
    ax.set_title(title + "\nline: mean over seeds; band: min-max", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot(config: PlotConfig) -> dict:
    """Read every curve, average by group, write the figure; returns what was drawn."""
    if not config.sources:
        raise InputError("give at least one train run folder or experiment folder")
    out = Path(config.out)
    if out.suffix.lower() not in PLOT_SUFFIXES:
        raise InputError(f"{out}: give a file ending in {', '.join(PLOT_SUFFIXES)}")
    check_outputs({"--out": out}, force=config.force)
    curves, kind = load(list(config.sources), config.curve)
    robots = sorted({c.robot for c in curves})
    reference = best_gait(robots[0]) if config.best_gait and len(robots) == 1 else None
    groups = aggregate(curves, kind)
    title = config.title or f"{', '.join(robots)}: {len(curves)} runs from {len(config.sources)} folder{'s' if len(config.sources) > 1 else ''}"
    draw(groups, kind, reference, title, out)
    return {
        "out": str(out),
        "curve": kind,
        "runs": len(curves),
        "groups": {g.label: {"seeds": list(g.seeds), "final_mean_mm_s": round(float(g.mean[-1]), 3),
                             "final_min_mm_s": round(float(g.low[-1]), 3), "final_max_mm_s": round(float(g.high[-1]), 3),
                             "minutes": round(float(g.minutes[-1]), 3)} for g in groups},
        "best_gait_mm_s": reference["speed_mm_s"] if reference else None,
    }
