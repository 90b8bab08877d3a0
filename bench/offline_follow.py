"""Two variants of `plan --follow` (issue 27 research, docs/lab/offline-planning.md section 7b).

    .venv/bin/python bench/offline_follow.py --runs DIR --rule clone|last-steps [--method ac] [--out DIR/offline-RULE]

DIR is a `bench/learning.py` row's --out, as for bench/offline_plan.py. Per run, no robot time:
`plan --conservative --follow log.h5` on the run's snapshot, with one change:

- `clone`: in every state the followed window (the log's last quarter) visited, the policy is the
  window's own action frequencies, pi(a|s) = N_w(s, a) / N_w(s) (actions it never took there:
  never), not its most taken action; the conservative plan (its `greedy_prob` policy) elsewhere;
  evaluated sampled, as the trained policy is. Behaviour cloning on the learner's own states.
- `last-steps`: the window of session 17's `--follow`, the log's last quarter of steps, not each
  state's own last quarter of its visits (plan --follow since session 19): a state the run left
  early has no visit in it and falls back on the plan. Greedy, as the follow plan.

Evaluated with the runs' protocol (eval steps x 3 trials, seeds 10000 + k).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.offline_spibb import follow_rows  # noqa: E402
from modelac_cli.core.conservative import ConservativePlan  # noqa: E402

NEVER_LOGIT = 20.0
"""Logit gap, in units of the temperature, of an action the window never took in a state it visited."""


def clone_theta(theta: np.ndarray, counts, tau: float) -> np.ndarray:
    """theta (S, A) with each row of a state `counts` (S, A) visited replaced by tau * log of the
    visits' action frequencies (actions never taken there NEVER_LOGIT tau below the least taken)."""
    counts = np.asarray(counts, dtype=np.float64)
    theta = np.array(theta, dtype=np.float64)
    for s in np.flatnonzero(counts.sum(axis=1) > 0):
        n = counts[s]
        taken = n > 0
        row = np.empty_like(n)
        row[taken] = tau * np.log(n[taken] / n.sum())
        row[~taken] = row[taken].min() - NEVER_LOGIT * tau
        theta[s] = row
    return theta


def last_steps_counts(config, snap, spec) -> np.ndarray:
    """Session 17's plan.follow_counts: the actions of the last config.follow_last of the log's
    steps (at least one) in each state."""
    from modelac_cli.pipeline import plan as plan_stage

    s, actions = plan_stage.follow_steps(config, snap, spec)
    first = len(s) - max(1, int(round(len(s) * config.follow_last)))
    counts = np.zeros((int(snap.groups["model"]["n_states"]), snap.n_actions), dtype=np.int64)
    np.add.at(counts, (s[first:], actions[first:]), 1)
    return counts


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", required=True)
    p.add_argument("--rule", choices=("clone", "last-steps"), required=True)
    p.add_argument("--method", default="ac")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    runs = Path(args.runs)
    out = Path(args.out) if args.out else runs / f"offline-{args.rule}"
    if args.rule == "clone":
        from modelac_cli.pipeline import plan as plan_stage

        window = {}
        follow = plan_stage.follow_behaviour

        def keep_counts(plan: ConservativePlan, counts):
            window["counts"] = np.asarray(counts)
            return follow(plan, counts)

        def clone(original, plan: ConservativePlan, tau: float, **kw):
            theta = original(plan, tau, **kw)
            return clone_theta(theta, window["counts"], tau), int((window["counts"].sum(axis=1) > 0).sum())

        plan_stage.follow_behaviour = keep_counts  # the window's counts, seen on their way to the plan (this process only)
        rows = follow_rows(runs, args.method, out, clone, greedy=False, label="clone", patch="conservative_theta")
    else:
        def last_steps(_, config, snap, spec):
            counts = last_steps_counts(config, snap, spec)
            return counts, int((counts.sum(axis=1) > 0).sum())

        rows = follow_rows(runs, args.method, out, last_steps, greedy=True, label="last-steps", patch="follow_counts")
    (out / f"offline-{args.rule}.json").write_text(json.dumps({"runs": str(runs), "rule": args.rule, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
