"""Aggregation, figures and the markdown report of `modelac experiment`.

Every number is over trials (seeds): mean, min and max of one value per trial, where a trial's
value is the mean forward speed (mm/s of robot time) of its policy over the evaluation trials.
Speeds are also given as a fraction of the best-gait reference: the fastest open-loop cycle of
poses that `bench/best_gait.py` found, stored in robots/<robot>/best_gait.json.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from modelac_cli.backends.spec import load_robot
from modelac_cli.store.atomic import write_text_atomic

BEST_GAIT_FILE = "best_gait.json"


def best_gait(robot: str) -> dict | None:
    """The robot's best-gait reference ({cycle, speed_mm_s, steps, command, ...}) or None."""
    path = load_robot(robot).folder / BEST_GAIT_FILE
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    return {**data, "path": f"robots/{robot}/{BEST_GAIT_FILE}"}


def spread(values) -> dict:
    v = np.asarray(list(values), dtype=np.float64)
    if v.size == 0:
        return {"n": 0}
    return {"mean": float(v.mean()), "min": float(v.min()), "max": float(v.max()), "n": int(v.size), "values": v.round(2).tolist()}


def with_fraction(s: dict, ref: float | None) -> dict:
    if ref and s.get("n"):
        s = {**s, "fraction_mean": s["mean"] / ref, "fraction_min": s["min"] / ref, "fraction_max": s["max"] / ref}
    return s


def aggregate(grid, results: list[dict], ref: float | None) -> dict:
    """Tables as data: training cells by (states, method), curve points, figure-7 stages, baselines."""
    by_kind = {"train": [], "plan": [], "random": []}
    for r in results:
        by_kind[r["payload"]["kind"]].append(r)
    training = []
    curves = {}
    for n in grid.states:
        for method in grid.methods:
            rows = [r for r in by_kind["train"] if r["payload"]["states"] == n and r["payload"]["method"] == method]
            if not rows:
                continue
            cell = {"states": n, "method": method, "trials": len(rows),
                    "final": with_fraction(spread(r["result"]["final"]["speed_mm_s"] for r in rows), ref),
                    "final_greedy": with_fraction(spread(r["result"]["final_greedy"]["speed_mm_s"] for r in rows), ref),
                    "train_steps": spread(r["result"]["train"]["steps"] for r in rows)}
            training.append(cell)
            points = []
            for k in range(len(rows[0]["result"]["curve"])):
                at = [r["result"]["curve"][k] for r in rows if len(r["result"]["curve"]) > k]
                points.append({"fraction": at[0]["fraction"], "step": float(np.mean([p["step"] for p in at])),
                               "minutes": float(np.mean([p["robot_time_s"] for p in at])) / 60.0,
                               **spread(p["speed_mm_s"] for p in at)})
            curves.setdefault(n, {})[method] = points
    stages = []
    for name in grid.stages:
        rows = [r["result"]["stages"][name] for r in by_kind["plan"] if name in r["result"]["stages"]]
        if rows:
            stages.append({"stage": name, "states": spread(s["n_states"] for s in rows), "trials": len(rows),
                           "speed": with_fraction(spread(s["speed_mm_s"] for s in rows), ref),
                           "model_speed": spread(s["model_speed_mm_s"] for s in rows)})
    baselines = []
    if by_kind["random"]:
        baselines.append({"policy": "random", "trials": len(by_kind["random"]),
                          "speed": with_fraction(spread(r["result"]["final"]["speed_mm_s"] for r in by_kind["random"]), ref)})
    return {"training": training, "curves": curves, "stages": stages, "baselines": baselines}


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_curves(curves: dict, n: int, grid, ref: float | None, path: Path) -> None:
    """Mean with min/max bars per method (dots: the trials) against robot minutes (left) and
    decision steps (right)."""
    plt = _pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    for i, (method, points) in enumerate(curves.items()):
        mean = np.array([p["mean"] for p in points])
        err = [mean - np.array([p["min"] for p in points]), np.array([p["max"] for p in points]) - mean]
        for ax, key in zip(axes, ("minutes", "step")):
            x = np.array([p[key] for p in points]) * (1.0 + 0.01 * (i - 1))  # small offset keeps bars apart
            line = ax.errorbar(x, mean, yerr=err, marker="o", capsize=3, label=method)
            xs = np.concatenate([[xi] * len(p["values"]) for xi, p in zip(x, points)])
            ax.plot(xs, np.concatenate([p["values"] for p in points]), ".", ms=3, alpha=0.5, color=line[0].get_color())
    for ax, label in zip(axes, ("robot time (min)", "decision steps (mean over trials)")):
        ax.set_xlabel(label)
        ax.axhline(0.0, color="k", lw=0.5)
        if ref:
            ax.axhline(ref, color="#999", ls="--", lw=1, label="best open-loop gait")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("forward speed (mm/s), eval. of checkpoint")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{grid.robot}: {n} shared states, {grid.trials} trials (mean, bars min/max), {grid.minutes:g} min budget")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def plot_stages(stages: list[dict], grid, ref: float | None, path: Path) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8, 4))
    x = np.arange(len(stages))
    mean = np.array([s["speed"]["mean"] for s in stages])
    ax.bar(x, mean, color="#7a9cc6")
    ax.errorbar(x, mean, yerr=[mean - [s["speed"]["min"] for s in stages], np.array([s["speed"]["max"] for s in stages]) - mean],
                fmt="none", ecolor="k", capsize=4)
    for j, st in enumerate(stages):
        ax.plot([j] * len(st["speed"]["values"]), st["speed"]["values"], "o", ms=3, color="#333", alpha=0.6)
    if ref:
        ax.axhline(ref, color="#999", ls="--", lw=1, label="best open-loop gait")
        ax.legend(fontsize=8)
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_xticks(x, [stage_label(s["stage"], grid) for s in stages])
    ax.set_ylabel("greedy planned policy, forward speed (mm/s)")
    ax.set_title(f"{grid.robot}: figure 7, rnd-dp planning per representation, {grid.trials} trials")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def stage_label(stage: str, grid) -> str:
    return f"{grid.stage_states} states" if stage == "base" else stage


def _cell(s: dict, key: str = "") -> str:
    if not s.get("n"):
        return "-"
    return f"{s['mean']:+.1f} [{s['min']:+.1f}, {s['max']:+.1f}]"


def _frac(s: dict) -> str:
    if "fraction_mean" not in s:
        return "n/a"
    return f"{s['fraction_mean']:.2f} [{s['fraction_min']:.2f}, {s['fraction_max']:.2f}]"


def markdown(grid, tables: dict, ref_info: dict | None, failed: dict, figures: list[str], command_line: str) -> str:
    lines = [f"# Experiment {grid.name}: {grid.robot}", ""]
    if command_line:
        lines += [f"Command: `{command_line}`", ""]
    lines += [
        f"{grid.trials} trials (seeds 0..{grid.trials - 1}); each training trial has {grid.minutes:g} minutes of robot time on a "
        f"representation fitted (fit-model --states N, frozen) from {grid.random_steps} random steps (data seed {grid.data_seed} + trial seed), "
        f"shared by every method of that seed. Every policy is evaluated on fresh robots: {grid.eval_trials} x {grid.eval_steps} "
        "decision steps after 5 random warm-up poses; actor-critic policies sampled, rnd-dp and planned ones greedy. "
        "Cells: mean [min, max] over trials of forward speed in mm/s of robot time.",
        "",
    ]
    if ref_info:
        lines += [f"Best-gait reference: `cycle:{ref_info['cycle']}` at {ref_info['speed_mm_s']:.1f} mm/s over {ref_info['steps']} steps "
                  f"(from `{ref_info['path']}`, made by `{ref_info.get('command', '?')}`). \"Fraction\" is speed / reference.", ""]
    else:
        lines += ["No best-gait reference (robots/<robot>/best_gait.json, made by bench/best_gait.py): fractions are n/a.", ""]
    if tables["training"]:
        lines += ["## Learning (figures 4-6)", "", "| states | method | trials | final speed mm/s | fraction of best gait | greedy final mm/s | training steps |",
                  "|---:|---|---:|---|---|---|---:|"]
        for c in tables["training"]:
            lines.append(f"| {c['states']} | {c['method']} | {c['trials']} | {_cell(c['final'])} | {_frac(c['final'])} | "
                         f"{_cell(c['final_greedy'])} | {c['train_steps']['mean']:.0f} |")
        lines.append("")
    if tables["baselines"]:
        lines += ["| baseline | trials | speed mm/s | fraction of best gait |", "|---|---:|---|---|"]
        for b in tables["baselines"]:
            lines.append(f"| {b['policy']} | {b['trials']} | {_cell(b['speed'])} | {_frac(b['speed'])} |")
        lines.append("")
    if tables["stages"]:
        lines += [f"## Representation stages, plan only (figure 7: Adj = {grid.adjust} rounds of centre of gravity, AdjSpK = K greedy "
                  f"{grid.split_score} splits, min. {grid.min_visits} visits; model from the {grid.random_steps} random steps, greedy policy)", "",
                  "| stage | states | trials | speed mm/s | fraction of best gait | model-predicted mm/s |", "|---|---|---:|---|---|---|"]
        for s in tables["stages"]:
            st = s["states"]
            states = f"{st['min']:.0f}" if st["min"] == st["max"] else f"{st['min']:.0f}-{st['max']:.0f}"
            lines.append(f"| {stage_label(s['stage'], grid)} | {states} | {s['trials']} | {_cell(s['speed'])} | {_frac(s['speed'])} | {_cell(s['model_speed'])} |")
        lines.append("")
    if figures:
        lines += ["## Figures", ""] + [f"![{f}]({f})" for f in figures] + [""]
    if failed:
        lines += ["## Failed trials", ""] + [f"- `{k}`: {v}" for k, v in sorted(failed.items())] + [""]
    return "\n".join(lines)


def write_report(folder: Path, grid, results: list[dict], failed: dict, command_line: str) -> dict:
    """Write results.json, the figures and report.md; return {report, figures, tables, reference}."""
    ref_info = best_gait(grid.robot)
    ref = float(ref_info["speed_mm_s"]) if ref_info else None
    tables = aggregate(grid, results, ref)
    figures = []
    for n, curves in tables["curves"].items():
        name = f"curves-{n}-states.png"
        plot_curves(curves, n, grid, ref, folder / name)
        figures.append(name)
    if tables["stages"]:
        plot_stages(tables["stages"], grid, ref, folder / "stages.png")
        figures.append("stages.png")
    write_text_atomic(folder / "report.md", markdown(grid, tables, ref_info, failed, figures, command_line))
    data = {"reference": ref_info, **tables, "curves": {str(k): v for k, v in tables["curves"].items()}, "failed": failed}
    write_text_atomic(folder / "results.json", json.dumps(data, indent=1) + "\n")
    return {"report": str(folder / "report.md"), "figures": figures, "reference_mm_s": ref,
            "training": tables["training"], "stages": tables["stages"], "baselines": tables["baselines"]}
