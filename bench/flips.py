"""Is a learned policy a local optimum? Every single-state change of its greedy table, scored.

    .venv/bin/python bench/flips.py SNAPSHOT [--model M.h5] [--steps 600] [--jobs 2] [--top 10]

A learner on a fixed representation ends with a nearly deterministic state -> pose table. This
bench takes that table (the snapshot's greedy first and second choices; the second is commanded
where the first is the held pose, as in `train`) and scores it and every table that differs from
it in one state's first choice, each by --steps decision steps from the reset posture (the
simulator seed of bench/ceiling.py, through its table_rollout). For each it prints the speed (mm/s of progress), the reward
per decision step, the mean step duration and the reward per second: a change that raises the
reward per second while lowering the reward per step is one that a learner discounting per
decision step is right to refuse, and one discounting per second of robot time should take.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.ceiling import table_rollout, table_theta  # noqa: E402
from modelac_cli.pipeline import snapshots  # noqa: E402


def measure(job: tuple[str, np.ndarray, int]) -> dict:
    """Speed, reward per step, mean duration and reward per second of one table."""
    st = table_rollout(*job)
    return {"speed": st.speed, "reward_per_step": st.reward / st.steps, "duration_s": st.robot_time_s / st.steps,
            "reward_per_s": st.reward / st.robot_time_s}


def tables(theta: np.ndarray):
    """(name, theta) of the greedy table and of every one-state change of its first choice."""
    order = np.argsort(-theta, axis=1, kind="stable")
    first, second = order[:, 0].copy(), order[:, 1].copy()
    S, A = theta.shape
    yield "learned", table_theta(first, second, A)
    for s in range(S):
        for a in range(A):
            if a == first[s]:
                continue
            f, sec = first.copy(), second.copy()
            f[s] = a
            if sec[s] == a:
                sec[s] = first[s]
            yield f"state {s}: {first[s]} -> {a}", table_theta(f, sec, A)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("snapshot", help="a train snapshot on a frozen representation")
    p.add_argument("--model", default="bench/out/learning/model-13.h5", help="the snapshot whose representation the tables index")
    p.add_argument("--steps", type=int, default=600)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--top", type=int, default=10, help="changes printed, fastest first")
    args = p.parse_args()
    theta = snapshots.load_learner(snapshots.read(args.snapshot)).actor.theta
    named = list(tables(theta))
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(measure, [(args.model, th, args.steps) for _, th in named]))
    print(f"greedy table of {args.snapshot}: {np.argmax(theta, axis=1).tolist()}\n")
    print("| table | speed mm/s | reward / step | step s | reward / s |\n|---|---:|---:|---:|---:|")
    rows = [(named[0][0], results[0])] + sorted(zip([n for n, _ in named[1:]], results[1:]), key=lambda x: -x[1]["speed"])[: args.top]
    for name, r in rows:
        print(f"| {name} | {r['speed']:.1f} | {r['reward_per_step']:.2f} | {r['duration_s']:.3f} | {r['reward_per_s']:.1f} |")
    base = results[0]["speed"]
    better = sum(r["speed"] > base + 0.1 * abs(base) for r in results[1:])
    print(f"\n{better} of {len(results) - 1} one-state changes are over 10% faster than the learned table")


if __name__ == "__main__":
    main()
