"""Policies from stored experience (issue 27, done-when 2): conservative plans from a learning row's runs.

    .venv/bin/python bench/offline_plan.py --runs DIR [--method ac] [--penalty K] [--min-share F] [--states 13] [--eval-steps N] [--jobs 2] [--out DIR/offline]

DIR is a `bench/learning.py --own-data` row's --out (run folders METHOD-sK with log.h5,
snapshot.h5 and result.json; data-sK the random log the run started from, `started_from`). Per seed k,
with no robot time:

- `own`: `plan --conservative` on the run's snapshot (its own model: the learner's states, points x
  the pose commanded last, with the counts of every step it took);
- `follow`: the same with `--follow` the run's log.h5 (its last quarter's most taken action in every
  state it visited, the own plan elsewhere);
- `fit`: `fit-model --prev-pose --states N` of the run's log.h5 alone, then `plan --conservative`;
- `random`: `fit-model --prev-pose --states N` of the random log alone (the README pipeline's
  3000 steps), then `plan --conservative` (and `rnd-dp`: the paper's plain plan on the points alone).

A row of shared states (bench/learning.py without --own-data) works too: its one random log,
DIR/random.h5, stands for every seed's.

Every plan is evaluated greedy (a plan's default) with the learning benchmark's protocol
(`evaluate_run`: 3 trials x --eval-steps, seeds 10000 + k + trial), the protocol the run's own
sampled evaluation in result.json used, so `own / trained` and `fit / trained` are ratios of the
same measurement. Prints a markdown table per seed, the median ratios, the seeds at >= 0.9 of the
trained policy and the random plans that go forward (> 0); writes offline-plan.json beside it.
"""

from __future__ import annotations

import argparse
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.learning import evaluate_run, names  # noqa: E402
from modelac_cli.errors import InputError  # noqa: E402
from modelac_cli.pipeline.fit_model import FitConfig, fit_model  # noqa: E402
from modelac_cli.pipeline.plan import CONSERVATIVE_PENALTY, PlanConfig, plan  # noqa: E402
from modelac_cli.store.h5io import json_attr, open_h5  # noqa: E402

KINDS = ("own", "follow", "fit", "random", "rnd-dp")


def plans_of_seed(job: dict) -> dict:
    """Fit, plan and evaluate the plans of one seed; a plan stored with the same settings (an
    earlier run of this script, perhaps with fewer KINDS) is not made again."""
    run, out, seed = Path(job["run"]), Path(job["out"]), job["seed"]
    out.mkdir(parents=True, exist_ok=True)
    stored = out / f"s{seed}.json"
    settings = {k: v for k, v in job.items() if k != "out"}
    earlier = json.loads(stored.read_text()) if stored.exists() else {}
    if earlier.get("settings") != settings:
        earlier = {}
    if earlier and all(kind in earlier["plans_mm_s"] for kind in KINDS):
        return earlier
    trained = json.loads((run / "result.json").read_text())
    random_log = Path(job["random_log"])
    fits = {"fit": (run / "log.h5", True), "random": (random_log, True), "rnd-dp": (random_log, False)}
    models = {"own": run / "snapshot.h5", "follow": run / "snapshot.h5"}
    speeds, planned = {}, {}
    for kind, (log, prev) in fits.items():
        models[kind] = out / f"model-{kind}-{job['states']}-s{seed}.h5"  # a fit of another --states in the same --out is another file
        if not models[kind].exists():
            try:
                fit_model(FitConfig(logs=(str(log),), out=str(models[kind]), states=job["states"], prev_pose=prev), command_line="bench/offline_plan.py")
            except InputError as e:  # e.g. no threshold gives exactly --states points on this log: that plan is not made
                speeds[kind], planned[kind] = None, {"error": str(e)}
    for kind in KINDS:
        path = out / f"plan-{kind}-s{seed}.h5"
        if kind in speeds:
            continue
        if kind in earlier.get("plans_mm_s", {}) and path.exists():
            speeds[kind], planned[kind] = earlier["plans_mm_s"][kind], earlier["planned"].get(kind, {})
            continue
        conservative = kind != "rnd-dp"
        extra = {"min_share": job["min_share"]} if conservative else {}
        if kind == "follow":
            extra["follow"] = str(run / "log.h5")
        summary = plan(PlanConfig(model=str(models[kind]), out=str(path), conservative=conservative, penalty=job["penalty"], force=True, **extra),
                       command_line="bench/offline_plan.py")
        planned[kind] = {k: summary[k] for k in ("states_planned", "states_halted") if k in summary}
        speeds[kind] = evaluate_run(path, seed, True, job["eval_steps"])["forward_speed_mm_s"]
    result = {"seed": seed, "settings": settings, "trained_mm_s": trained[names()["stochastic"]], "plans_mm_s": speeds, "planned": planned}
    stored.write_text(json.dumps(result, indent=2))
    return result


def finished_seeds(runs: Path, method: str) -> list[int]:
    """The seeds k of the finished forward runs METHOD-sK (result.json; no task suffix) in a
    bench/learning.py row's --out; exits with one line when there is none."""
    prefix = f"{method}-s"
    seeds = sorted(int(f.name[len(prefix):]) for f in runs.glob(f"{prefix}*") if f.name[len(prefix):].isdigit() and (f / "result.json").is_file())
    if not seeds:
        raise SystemExit(f"--runs {runs}: no finished forward run folders {prefix}K (result.json)")
    return seeds


def started_from(data: Path, states: int) -> Path:
    """The random log a --own-data row's seed started from: the one its model-STATES.h5 was fitted
    on (bench/learning.py moves on to random-(2000 + k + 10000 j).h5 where no threshold gives exactly
    STATES points on random.h5), else data/random.h5."""
    model = data / f"model-{states}.h5"
    if model.is_file():
        with open_h5(model) as f:
            logs = json_attr(f.attrs, "config", model, {}).get("logs") or []
        if len(logs) == 1 and Path(logs[0]).is_file():
            return Path(logs[0])
    return data / "random.h5"


def table(results: list[dict]) -> str:
    """The markdown table per seed and the line of medians; a plan that could not be made (its fit
    failed: None) shows as n/a and is left out of its medians and counts."""
    cell = lambda v, t=None: "n/a" if v is None else f"{v / t:.2f}" if t else f"{v:.1f}"  # noqa: E731
    lines = ["| seed | trained (sampled) | own plan | own / trained | follow plan | follow / trained | fit plan | fit / trained | random plan | rnd-dp |",
             "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for r in results:
        t, p = r["trained_mm_s"], r["plans_mm_s"]
        lines.append(f"| {r['seed']} | {t:.1f} | {cell(p['own'])} | {cell(p['own'], t)} | {cell(p['follow'])} | {cell(p['follow'], t)} | "
                     f"{cell(p['fit'])} | {cell(p['fit'], t)} | {cell(p['random'])} | {cell(p['rnd-dp'])} |")

    def made(kind, ratio=True):
        return np.array([r["plans_mm_s"][kind] / (r["trained_mm_s"] if ratio else 1.0) for r in results if r["plans_mm_s"][kind] is not None])

    own, follow, fit, rand, rnd = made("own"), made("follow"), made("fit"), made("random", False), made("rnd-dp", False)
    lines += ["", f"median own / trained {np.median(own):.2f} ({int((own >= 0.9).sum())}/{own.size} seeds at >= 0.9); "
              f"median follow / trained {np.median(follow):.2f} ({int((follow >= 0.9).sum())}/{follow.size}); "
              f"median fit / trained {np.median(fit):.2f} ({int((fit >= 0.9).sum())}/{fit.size}); "
              f"random data alone: forward (> 0) on {int((rand > 0).sum())}/{rand.size} seeds (median {np.median(rand):.1f} mm/s), "
              f"rnd-dp on {int((rnd > 0).sum())}/{rnd.size} (median {np.median(rnd):.1f})"]
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", required=True, help="a bench/learning.py row's --out (--own-data or shared states)")
    p.add_argument("--method", default="ac", help="the method whose run folders (METHOD-sK) are planned from")
    p.add_argument("--penalty", type=float, default=CONSERVATIVE_PENALTY, help="plan --conservative's penalty K")
    p.add_argument("--min-share", type=float, default=0.0, help="plan --conservative's --min-share: a pair counts only where the logged behaviour took it in this share of the state's visits")
    p.add_argument("--states", type=int, default=13, help="points of the fit and random plans' representations")
    p.add_argument("--eval-steps", type=int, default=None, help="default: the runs' own (their result.json), so the ratios compare one protocol")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--out", default=None, help="default: RUNS/offline")
    args = p.parse_args()
    runs = Path(args.runs)
    out = Path(args.out) if args.out else runs / "offline"
    seeds = finished_seeds(runs, args.method)
    jobs = []
    for seed in seeds:
        f = runs / f"{args.method}-s{seed}"
        random_log = started_from(runs / f"data-s{seed}", args.states)
        if not random_log.is_file():
            random_log = runs / "random.h5"  # a row of shared states
        if not random_log.is_file():
            raise SystemExit(f"--runs {runs}: neither data-s{seed}/random.h5 nor random.h5; give a bench/learning.py row")
        steps = args.eval_steps or json.loads((f / "result.json").read_text())["job"]["eval_steps"]
        jobs.append({"run": str(f), "seed": seed, "random_log": str(random_log), "penalty": args.penalty, "min_share": args.min_share, "states": args.states,
                     "eval_steps": steps, "out": str(out)})
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(plans_of_seed, jobs))
    text = table(results)
    print(f"conservative plans (penalty {args.penalty:g}, min share {args.min_share:g}) from {runs}'s {args.method} runs, seeds {results[0]['seed']}-{results[-1]['seed']}; "
          f"greedy, {jobs[0]['eval_steps']} steps x 3 trials, seeds 10000 + k\n\n{text}")
    (out / "offline-plan.json").write_text(json.dumps({"runs": str(runs), "penalty": args.penalty, "results": results}, indent=2))


if __name__ == "__main__":
    main()
