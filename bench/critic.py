"""Benchmark: the modelac learner's whole per-step update against a cold exact solve.

    .venv/bin/python bench/critic.py [--quick]

For S = 13, 46, 500, 5000 states and 8 actions, a random sparse model like real data (each
(s, a) with 1-5 next states, 1-6 visits per edge) seeds a ModelAC learner.  Then the learner
runs: the actor samples a_t, the next state is drawn from the model's own edges (5% of the time
a new random next state, so new edges keep appearing), the reward is N(0, 5 mm), and
`update` does the whole step (model update, TD error, DP critic, actor).  The policy changes
every step through the actor, as in training.  The cold baseline is `solve_policy` (exact
solve of the current policy's values from scratch) in the same process; a cold sweep-based
solve from V = 0 is shown too.  Times are medians, in milliseconds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.core.critic import iterate_policy, solve_policy  # noqa: E402
from modelac_cli.core.learners import ModelAC  # noqa: E402
from modelac_cli.core.model import TransitionModel  # noqa: E402
from modelac_cli.core.toyworlds import random_sparse_model  # noqa: E402

N_ACTIONS = 8
NEW_EDGE_PROB = 0.05
REWARD_SD_MM = 5.0


def bench_size(S, steps, cold_repeats, rng):
    coo = random_sparse_model(S, N_ACTIONS, rng, max_next=5)
    learner = ModelAC(S, N_ACTIONS, model=TransitionModel.from_coo(S, N_ACTIONS, *coo))
    rows = coo[0] * N_ACTIONS + coo[1]
    order = np.argsort(rows, kind="stable")
    starts = np.searchsorted(rows[order], np.arange(S * N_ACTIONS + 1))
    nxt, cnt = coo[2][order], coo[3][order]

    s, times, sweeps = int(rng.integers(S)), [], []
    for t in range(steps):
        a = learner.act(s, rng)
        lo, hi = starts[s * N_ACTIONS + a], starts[s * N_ACTIONS + a + 1]
        if rng.random() < NEW_EDGE_PROB or hi == lo:
            s2 = int(rng.integers(S))
        else:
            w = cnt[lo:hi]
            s2 = int(nxt[lo + np.searchsorted(np.cumsum(w), rng.random() * w.sum(), side="right")])
        r = float(rng.normal(0.0, REWARD_SD_MM))
        t0 = time.perf_counter()
        info = learner.update(s, a, r, s2, 0.1)
        times.append(time.perf_counter() - t0)
        sweeps.append(info["dp_sweeps"])
        s = s2
    warm = slice(min(20, steps // 10), None)  # skip the first steps (caches, BLAS threads)

    pi = learner.actor.policy()
    cold, cold_iter = [], []
    for _ in range(cold_repeats):
        t0 = time.perf_counter()
        V = solve_policy(learner.model, pi, learner.gamma)
        cold.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        Vi, _ = iterate_policy(learner.model, pi, learner.gamma, tol=learner.dp_tol)
        cold_iter.append(time.perf_counter() - t0)
    assert np.abs(V - Vi).max() < 1e-6, "cold solves disagree"
    return {
        "states": S,
        "nnz": learner.model.nnz,
        "step_ms": 1e3 * float(np.median(times[warm])),
        "sweeps": float(np.median(sweeps[warm])),
        "cold_ms": 1e3 * float(np.median(cold)),
        "cold_iter_ms": 1e3 * float(np.median(cold_iter)),
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps and repeats")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    plan = [(13, 2000, 20), (46, 2000, 20), (500, 500, 5), (5000, 200, 3)]
    if args.quick:
        plan = [(S, max(50, n // 10), max(1, k // 3)) for S, n, k in plan]
    print(f"{'states':>7} {'edges':>8} {'ms/step':>9} {'sweeps':>7} {'ms/cold solve':>14} "
          f"{'ratio':>8} {'ms/cold sweeps':>15}")
    for S, steps, reps in plan:
        row = bench_size(S, steps, reps, rng)
        print(f"{row['states']:>7} {row['nnz']:>8} {row['step_ms']:>9.3f} {row['sweeps']:>7.0f} "
              f"{row['cold_ms']:>14.3f} {row['cold_ms'] / row['step_ms']:>8.1f} {row['cold_iter_ms']:>15.3f}",
              flush=True)
    print("ms/step: whole ModelAC.update (model, TD error, DP critic, actor); sweeps: median DP "
          "sweeps per step (0 = exact dense solve); ratio = cold solve / step.")


if __name__ == "__main__":
    main()
