"""`modelac plot`: learning curves of several runs in one figure, grouped by their settings (every
setting of the run but its seed: runs are seeds of one group only when all else is equal; each
group is labelled by its method and states and by the settings in which the groups differ): the
mean over the group's seeds as a line, their min-max as a band, robot minutes on x, and, on a
forward-speed axis (evaluated curves), the robot's best open-loop gait (robots/<robot>/best_gait.json)
as a dashed line. Training windows are reward per second, not forward speed: no gait line there.

Averaging: `eval` curves (an experiment's evaluated checkpoints) are aligned by point (every
seed of a cell has its checkpoints at the same fractions of the budget; x is their mean time);
`window` curves are interpolated onto `GRID_POINTS` common times, from the latest first row to the
earliest last row of the group, so every seed covers every plotted time.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.pipeline.experiment.report import best_gait
from modelac_cli.pipeline.pictures.run_curves import QUANTITY, RunCurve, load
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
    """Draw the robot's best open-loop gait as a line (on forward-speed curves, kind eval)."""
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
    differing: dict = field(default_factory=dict)
    """The group's values of the settings in which the plotted groups differ (but method and states)."""

    def legend(self) -> str:
        n = len(self.seeds)
        count = f"{n} seed{'s' if n != 1 else ''}" if len(set(self.seeds)) == n else f"{n} runs, seeds {', '.join(map(str, self.seeds))}"
        return f"{self.label} ({count})"


LABEL_SKIP = ("method", "states", "freeze_states")
"""Settings the base label already says (method, the fixed states or "grown online")."""


def differing_settings(curves: list[RunCurve]) -> list[str]:
    """Names of the settings whose value is not the same for every curve (but LABEL_SKIP)."""
    tables = [dict(c.settings) for c in curves]
    names = sorted(set().union(*tables))
    return [n for n in names if n not in LABEL_SKIP and len({repr(t.get(n)) for t in tables}) > 1]


def _setting_text(name: str, value) -> str:
    if name == "preset":
        return f"{value} preset"
    return f"{name.replace('_', '-')} {'none' if value is None else value}"


def aggregate(curves: list[RunCurve], kind: str) -> list[GroupCurve]:
    """One GroupCurve per distinct settings (all but the seed), in order of first appearance;
    labelled `method, N states` and the settings in which the groups differ."""
    groups: dict[tuple, list[RunCurve]] = {}
    for c in curves:
        groups.setdefault(c.settings, []).append(c)
    differ = differing_settings(curves)
    out = []
    for settings, runs in groups.items():
        table = dict(settings)
        differing = {n: table.get(n) for n in differ}
        label = ", ".join([runs[0].base_label(), *(_setting_text(n, v) for n, v in differing.items())])
        if kind == "eval":
            k = min(len(r.speed) for r in runs)
            minutes = np.mean([r.minutes[:k] for r in runs], axis=0)
            values = np.array([r.speed[:k] for r in runs])
        else:
            start, stop = max(r.minutes[0] for r in runs), min(r.minutes[-1] for r in runs)
            minutes = np.linspace(start, stop, GRID_POINTS) if stop > start else np.array([start])
            values = np.array([np.interp(minutes, r.minutes, r.speed) for r in runs])
        out.append(GroupCurve(label, minutes, values.mean(axis=0), values.min(axis=0), values.max(axis=0),
                              tuple(sorted(r.seed for r in runs)), differing))
    return out


def draw(groups: list[GroupCurve], kind: str, reference: dict | None, title: str, path: Path, differ: list[str] = ()) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.8))
    for g in groups:
        line = ax.plot(g.minutes, g.mean, lw=2, marker="o" if kind == "eval" else None, ms=4,
                       label=g.legend())[0]
        if len(g.seeds) > 1:
            ax.fill_between(g.minutes, g.low, g.high, color=line.get_color(), alpha=0.18, lw=0)
    if reference and kind == "eval":  # a forward speed: only on the forward-speed axis
        ax.axhline(reference["speed_mm_s"], color="#777", ls="--", lw=1.2,
                   label=f"best open-loop gait cycle:{reference['cycle']} ({reference['speed_mm_s']:.0f} mm/s)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xlabel("robot time (min)")
    ax.set_ylabel("forward speed (mm/s), evaluated on fresh robots" if kind == "eval" else "training reward per second, per window (reward unit/s)")
    differ_text = f"groups differ in {', '.join(n.replace('_', '-') for n in differ)}; " if differ else ""
    ax.set_title(title + f"\n{differ_text}line: mean over seeds; band: min-max", fontsize=10)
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
    reference = best_gait(robots[0]) if config.best_gait and kind == "eval" and len(robots) == 1 else None
    groups = aggregate(curves, kind)
    differ = differing_settings(curves)
    title = config.title or f"{', '.join(robots)}: {len(curves)} runs from {len(config.sources)} folder{'s' if len(config.sources) > 1 else ''}"
    draw(groups, kind, reference, title, out, differ)
    return {
        "out": str(out),
        "curve": kind,
        "quantity": QUANTITY[kind],
        "runs": len(curves),
        "groups_differ_in": differ,
        "groups": {g.label: {"seeds": list(g.seeds), "settings": g.differing, "final_mean": round(float(g.mean[-1]), 3),
                             "final_min": round(float(g.low[-1]), 3), "final_max": round(float(g.high[-1]), 3),
                             "minutes": round(float(g.minutes[-1]), 3)} for g in groups},
        "best_gait_mm_s": reference["speed_mm_s"] if reference else None,
    }
