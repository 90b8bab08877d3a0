"""Learning benchmark (issue: the learning core): modelac against ac, rnd-dp and random.

On the crawler: random data -> a 13-state representation (fit-model --states 13), shared by all
methods (--freeze-states); each method trains for a budget of simulated robot time, 5 seeds; the
final policy is evaluated on fresh robots. Prints a markdown table of forward speed (mean, min,
max over seeds) and writes per-run JSON next to it.

    .venv/bin/python bench/learning.py [--minutes 15] [--seeds 5] [--jobs 2] [--out bench/out/learning]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from modelac_cli.pipeline.collect import CollectConfig, collect
from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate
from modelac_cli.pipeline.fit_model import FitConfig, fit_model
from modelac_cli.pipeline.train import TrainConfig, train

METHODS = ("modelac", "ac", "rnd-dp")


def shared_model(folder: Path, random_steps: int, states: int) -> Path:
    log = folder / "random.h5"
    if not log.exists():
        collect(CollectConfig(policy="random", steps=random_steps, seed=1000, out=str(log)))
    model = folder / f"model-{states}.h5"
    if not model.exists():
        fit_model(FitConfig(logs=(str(log),), out=str(model), states=states))
    return model


def trial(job: dict) -> dict:
    started = time.perf_counter()
    out = Path(job["folder"]) / f"{job['method']}-s{job['seed']}"
    if (out / "result.json").exists():
        return json.loads((out / "result.json").read_text())
    if out.exists():
        import shutil

        shutil.rmtree(out)
    cfg = TrainConfig(
        method=job["method"], seed=job["seed"], steps=10**7, minutes=job["minutes"], out=str(out),
        model=job["model"], freeze_states=True, checkpoint_every=10**6, **job.get("overrides", {}),
    )
    summary = train(cfg)
    result = {"method": job["method"], "seed": job["seed"], "train_steps": summary["steps"], "train_robot_min": summary["robot_time_s"] / 60,
              "train_speed_mm_s": summary["forward_speed_mm_s"], "final_window_mm_s": summary["final_window_speed_mm_s"]}
    for greedy in (True, False):
        ev = evaluate(EvaluateConfig(snapshot=str(out / "snapshot.h5"), steps=job["eval_steps"], trials=3, seed=10_000 + job["seed"], greedy=greedy))
        result["greedy_mm_s" if greedy else "stochastic_mm_s"] = ev["forward_speed_mm_s"]
    result["wall_s"] = time.perf_counter() - started
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result


def random_trial(job: dict) -> dict:
    ev = evaluate(EvaluateConfig(snapshot="random", steps=job["eval_steps"], trials=3, seed=10_000 + job["seed"]))
    return {"method": "random", "seed": job["seed"], "greedy_mm_s": ev["forward_speed_mm_s"], "stochastic_mm_s": ev["forward_speed_mm_s"]}


def table(results: list[dict]) -> str:
    lines = ["| method | policy | mean mm/s | min | max | per seed |", "|---|---|---:|---:|---:|---|"]
    for method in (*METHODS, "random"):
        rows = [r for r in results if r["method"] == method]
        if not rows:
            continue
        for key, label in (("greedy_mm_s", "greedy"), ("stochastic_mm_s", "stochastic")):
            if method == "random" and label == "greedy":
                continue
            if method == "rnd-dp" and label == "stochastic":
                continue
            v = np.array([r[key] for r in rows])
            lines.append(f"| {method} | {label} | {v.mean():.1f} | {v.min():.1f} | {v.max():.1f} | {' '.join(f'{x:.0f}' for x in v)} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--minutes", type=float, default=15.0, help="robot-time budget per training run")
    p.add_argument("--seeds", type=int, default=5, help="number of seeds")
    p.add_argument("--first-seed", type=int, default=0, help="seeds run from this one up")
    p.add_argument("--states", type=int, default=13)
    p.add_argument("--random-steps", type=int, default=3000)
    p.add_argument("--eval-steps", type=int, default=500)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--set", action="append", default=[], help="override a TrainConfig field, e.g. --set alpha=0.1")
    p.add_argument("--out", default="bench/out/learning")
    args = p.parse_args()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    overrides = {}
    for item in args.set:
        k, v = item.split("=", 1)
        overrides[k] = type(getattr(TrainConfig(), k))(v) if getattr(TrainConfig(), k) is not None else float(v)
    model = shared_model(folder, args.random_steps, args.states)
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    jobs = [
        {"method": m, "seed": s, "minutes": args.minutes, "model": str(model), "folder": str(folder), "eval_steps": args.eval_steps, "overrides": overrides}
        for s in seeds for m in args.methods.split(",")
    ]
    started = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(trial, jobs))
        results += list(pool.map(random_trial, [{"seed": s, "eval_steps": args.eval_steps} for s in seeds]))
    for r in results:
        print(json.dumps(r))
    print()
    print(f"crawler, {args.states} shared states (fit from {args.random_steps} random steps), {args.minutes:g} min of robot time per run, "
          f"seeds {seeds.start}-{seeds.stop - 1}, evaluation {args.eval_steps} steps x 3 trials; overrides {overrides or 'none'}; wall {time.perf_counter() - started:.0f} s")
    print(table(results))


if __name__ == "__main__":
    main()
