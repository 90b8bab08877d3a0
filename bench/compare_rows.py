"""Paired comparison of learning rows: robot-minutes to a quarter and half of the best gait, and the
evaluated speed at a minute, seed by seed, from the sample-efficiency JSON files bench/learning.py
writes.

    .venv/bin/python bench/compare_rows.py ROW.json[:METHOD] ROW.json[:METHOD] [...] [--at 5] [--label NAME ...]

Each argument is a sample-efficiency*.json (bench/learning.py --checkpoint-minutes K) and the
method of it to read (default: the file's only learning method). The rows must measure one task
against one best gait. Prints a markdown table, one line per row: the median robot-minutes to 0.25
and 0.5 of the best gait (runs that never get there counted beyond their budget, shown ">B"), how
many seeds got there, the median evaluated speed at --at minutes and at the row's budget; then,
for the first row against each other on the seeds they share, the ratio of their medians of
minutes to half and a Wilcoxon signed-rank test of the speeds at --at minutes (scipy; two-sided).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.learning import median_minutes, shown_minutes  # noqa: E402


def read_row(arg: str) -> dict:
    path, _, method = arg.partition(":")
    data = json.loads(Path(path).read_text())
    methods = [m for m in data["methods"] if m != "random"]
    if not method:
        if len(methods) != 1:
            raise SystemExit(f"{path}: holds methods {', '.join(methods)}; name one as {path}:METHOD")
        method = methods[0]
    if method not in data["methods"]:
        raise SystemExit(f"{path}: no method {method} (it holds {', '.join(data['methods'])})")
    best_key = next(k for k in data if k.startswith("best_gait"))
    return {"path": path, "method": method, "budget": data["budget_min"], "best": data[best_key], "task": data.get("task", "forward"),
            **data["methods"][method]}


def speed_at(row: dict, minute: float) -> dict[str, float]:
    """Per seed, the evaluated speed at `minute` (the curve's median table holds no seeds; the per
    seed curve is rebuilt from the run folders' eval-curve.json beside the row file)."""
    folder = Path(row["path"]).parent
    out = {}
    for seed in row["per_seed"]:
        matches = sorted(folder.glob(f"{row['method']}-s{seed}*/eval-curve.json"))
        if not matches:
            continue
        points = json.loads(matches[0].read_text())["points"]
        key = next(k for k in points[0] if k not in ("minute", "step", "robot_time_s"))
        at = [p[key] for p in points if abs(p["minute"] - minute) < 1e-9]
        if at:
            out[seed] = at[0]
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("rows", nargs="+", help="sample-efficiency*.json[:METHOD]")
    p.add_argument("--at", type=float, default=5.0, help="robot-minute of the speed column and the paired test")
    p.add_argument("--label", action="append", default=[], help="a name per row, in order (default: METHOD of FILE's folder)")
    args = p.parse_args()
    rows = [read_row(a) for a in args.rows]
    if len({(r["task"], r["best"]) for r in rows}) != 1:
        raise SystemExit("the rows measure different tasks or best gaits: " + ", ".join(f"{r['path']}: {r['task']} {r['best']}" for r in rows))
    labels = args.label + [f"{r['method']} ({Path(r['path']).parent.name})" for r in rows[len(args.label):]]
    best = rows[0]["best"]
    print(f"task {rows[0]['task']}: best open-loop gait {best:g}; a quarter {0.25 * best:.1f}, half {0.5 * best:.1f}\n")
    print(f"| row | seeds | median min to 0.25 | reached | median min to 0.5 | reached | median at {args.at:g} min | median at budget | per seed min to 0.5 |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---|")
    at = [speed_at(r, args.at) for r in rows]
    for label, r, a in zip(labels, rows, at):
        q = [s["to_quarter"] for s in r["per_seed"].values()]
        h = [s["to_half"] for s in r["per_seed"].values()]
        med_at = f"{np.median(list(a.values())):.1f}" if a else "n/a"
        print(f"| {label} | {len(h)} | {shown_minutes(median_minutes(q), r['budget'])} | {sum(map(math.isfinite, q))}/{len(q)} | "
              f"{shown_minutes(median_minutes(h), r['budget'])} | {sum(map(math.isfinite, h))}/{len(h)} | {med_at} | {r['curve']['median'][-1]:.1f} | "
              f"{' '.join(shown_minutes(x, r['budget']) for x in h)} |")
    first = rows[0]
    for label, r, a in zip(labels[1:], rows[1:], at[1:]):
        seeds = sorted(set(first["per_seed"]) & set(r["per_seed"]), key=int)
        h0 = median_minutes([first["per_seed"][s]["to_half"] for s in seeds])
        h1 = median_minutes([r["per_seed"][s]["to_half"] for s in seeds])
        ratio = "n/a (neither median reached half)" if not (math.isfinite(h0) or math.isfinite(h1)) else (
            f"{h0 / h1:.2f}" if math.isfinite(h0) and math.isfinite(h1) else ("more than " + f"{first['budget'] / h1:.2f}" if math.isfinite(h1) else "below " + f"{h0 / r['budget']:.2f}"))
        line = f"\n{labels[0]} against {label} on {len(seeds)} shared seeds: median minutes to half {shown_minutes(h0, first['budget'])} against {shown_minutes(h1, r['budget'])} (ratio {ratio})"
        both = [s for s in seeds if s in at[0] and s in a]
        if len(both) >= 5:
            from scipy.stats import wilcoxon

            x, y = np.array([at[0][s] for s in both]), np.array([a[s] for s in both])
            test = wilcoxon(x, y) if np.any(x != y) else None
            line += (f"; at {args.at:g} min, median of the differences {np.median(y - x):+.1f} ({label} minus {labels[0]}), "
                     f"Wilcoxon signed-rank p = {test.pvalue:.3f} over {len(both)} pairs" if test else "; identical speeds")
        print(line)


if __name__ == "__main__":
    main()
