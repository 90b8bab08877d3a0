"""What the learner earned against what the evaluation counts: reward per second beside forward
progress, for every run of a learning-benchmark folder.

The learning benchmark (bench/learning.py) scores a policy by its travel along the heading the
robot had at reset; the learner is paid the travel along each step's own heading minus a turning
penalty. A gait that turns slowly, or turns once while it starts, earns its full reward but loses
progress to the angle between where it walks and where it started facing. This bench evaluates
each run's snapshot exactly as bench/learning.py does (its evaluate_run: 3 trials x 500 decision
steps after 5 random warm-up poses, seeds 10000 + seed + k, sampled), and prints per run the forward speed, the
reward per second and their ratio; then the mean and median of each over the runs.

    .venv/bin/python bench/heading.py bench/out/v-NAME [--method modelac] [--greedy]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.learning import evaluate_run  # noqa: E402


def run_rates(snapshot: Path, seed: int, greedy: bool) -> tuple[float, float]:
    """(forward speed, reward per second) over the benchmark's 3 evaluation trials, each the
    trials' mean, as bench/learning.py averages them."""
    ev = evaluate_run(snapshot, seed, greedy)
    return ev["forward_speed_mm_s"], float(np.mean([r["reward_per_s"] for r in ev["results"]]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="a bench/learning.py --out folder")
    p.add_argument("--method", default="modelac")
    p.add_argument("--greedy", action="store_true", help="greedy policies (default: sampled, as the tables)")
    args = p.parse_args()
    runs = sorted(args.folder.glob(f"{args.method}-s*/snapshot.h5"), key=lambda f: int(f.parent.name.rsplit("-s", 1)[1]))
    if not runs:
        sys.exit(f"bench/heading.py: no {args.method}-sK/snapshot.h5 in {args.folder}")
    print("| seed | forward speed mm/s | reward per s | speed / reward |")
    print("|---:|---:|---:|---:|")
    rows = []
    for snap in runs:
        seed = int(snap.parent.name.rsplit("-s", 1)[1])
        speed, rate = run_rates(snap, seed, args.greedy)
        rows.append((speed, rate))
        print(f"| {seed} | {speed:.1f} | {rate:.1f} | {speed / rate if rate > 0 else float('nan'):.2f} |", flush=True)
    speed, rate = np.array(rows).T
    print(f"\n{len(rows)} runs: forward speed mean {speed.mean():.1f}, median {np.median(speed):.1f}; "
          f"reward per second mean {rate.mean():.1f}, median {np.median(rate):.1f}")


if __name__ == "__main__":
    main()
