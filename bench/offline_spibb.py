"""SPIBB's rule on top of `plan --follow` (issue 27 research, docs/lab/offline-planning.md section 7a; dropped).

    .venv/bin/python bench/offline_spibb.py --runs DIR [--min-visits 5] [--method ac] [--out DIR/offline-spibbN]

DIR is a `bench/learning.py` row's --out, as for bench/offline_plan.py. Per run, no robot time:
`plan --conservative --follow log.h5` on the run's snapshot, except that in a followed state the
plan's own action replaces the followed one where its pair has at least --min-visits visits and a
higher penalised Q than the followed action (SPIBB: improve on the behaviour only where the data
are thick). Evaluated as bench/offline_plan.py evaluates its plans (greedy, the runs' eval steps x
3 trials, seeds 10000 + k); prints a row per seed against the trained policy and the follow plan
(offline_plan.py's stored s{k}.json, when there).
"""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path
from unittest import mock

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.learning import evaluate_run  # noqa: E402
from bench.offline_plan import finished_seeds  # noqa: E402
from modelac_cli.core.conservative import ConservativePlan, follow_behaviour  # noqa: E402
from modelac_cli.pipeline import plan as plan_stage  # noqa: E402


def spibb_follow(plan: ConservativePlan, counts, min_visits: int) -> tuple[ConservativePlan, int]:
    """follow_behaviour, then in each followed state the plan's action where N(s, a_plan) >=
    min_visits and Q(s, a_plan) > Q(s, a_followed); returns the plan and how many states it
    changed from the followed action."""
    followed = follow_behaviour(plan, counts)
    counts = np.asarray(counts)
    greedy = followed.greedy.copy()
    changed = 0
    for s in np.flatnonzero(counts.sum(axis=1) > 0):
        mine, theirs = plan.greedy[s], followed.greedy[s]
        if mine >= 0 and mine != theirs and plan.visits[s, mine] >= min_visits and plan.Q[s, mine] > plan.Q[s, theirs]:
            greedy[s] = mine
            changed += 1
    return replace(followed, greedy=greedy), changed


def follow_rows(runs: Path, method: str, out: Path, rule, *, greedy: bool, label: str, patch: str = "follow_behaviour") -> list[dict]:
    """Per finished run of the row: `plan --conservative --follow log.h5` on the run's snapshot
    with pipeline.plan's `patch` function replaced by `rule(original, *args) -> (result, n
    changed)`, evaluated as bench/offline_plan.py evaluates (greedy or sampled, the run's eval
    steps x 3 trials, seeds 10000 + k). Prints a markdown row per seed against the trained policy
    and the follow plan (offline_plan.py's stored s{k}.json, when there) and the median ratio."""
    out.mkdir(parents=True, exist_ok=True)
    original = getattr(plan_stage, patch)
    rows = []
    print(f"| seed | trained (sampled) | follow | {label} | {label} / trained | states changed |\n|---:|---:|---:|---:|---:|---:|")
    for seed in finished_seeds(runs, method):
        f = runs / f"{method}-s{seed}"
        result = json.loads((f / "result.json").read_text())
        changed = []

        def patched(*a, **kw):
            made, n = rule(original, *a, **kw)
            changed.append(n)
            return made

        path = out / f"plan-s{seed}.h5"
        with mock.patch.object(plan_stage, patch, patched):
            plan_stage.plan(plan_stage.PlanConfig(model=str(f / "snapshot.h5"), out=str(path), conservative=True, follow=str(f / "log.h5"), force=True),
                            command_line=" ".join(sys.argv))
        speed = evaluate_run(path, seed, greedy, result["job"]["eval_steps"])["forward_speed_mm_s"]
        stored = runs / "offline" / f"s{seed}.json"
        follow = json.loads(stored.read_text())["plans_mm_s"].get("follow") if stored.is_file() else None
        trained = result["stochastic_mm_s"]
        rows.append({"seed": seed, "trained_mm_s": trained, "follow_mm_s": follow, "plan_mm_s": speed, "changed": changed[0]})
        print(f"| {seed} | {trained:.1f} | {'' if follow is None else f'{follow:.1f}'} | {speed:.1f} | {speed / trained:.2f} | {changed[0]} |", flush=True)
    ratios = np.array([r["plan_mm_s"] / r["trained_mm_s"] for r in rows])
    print(f"\nmedian {label} / trained {np.median(ratios):.2f} ({int((ratios >= 0.9).sum())}/{len(rows)} at >= 0.9)")
    return rows


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", required=True)
    p.add_argument("--min-visits", type=int, default=5)
    p.add_argument("--method", default="ac")
    p.add_argument("--out", default=None)
    args = p.parse_args()
    runs = Path(args.runs)
    out = Path(args.out) if args.out else runs / f"offline-spibb{args.min_visits}"
    rows = follow_rows(runs, args.method, out, lambda _, plan, counts: spibb_follow(plan, counts, args.min_visits), greedy=True, label="SPIBB")
    (out / "offline-spibb.json").write_text(json.dumps({"runs": str(runs), "min_visits": args.min_visits, "results": rows}, indent=2))


if __name__ == "__main__":
    main()
