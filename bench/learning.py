"""Learning benchmark (issue: the learning core): modelac against ac, rnd-dp and random.

On the crawler (or --robot a1, or a robot folder): random data -> a 13-state representation (fit-model --states 13), shared by all
methods (--freeze-states); each method trains for a budget of simulated robot time, 5 seeds; the
final policy is evaluated on fresh robots. Prints a markdown table of forward speed (mean, min,
max over seeds) and writes per-run JSON next to it.

    .venv/bin/python bench/learning.py [--robot crawler|a1|PATH] [--minutes 15] [--seeds 5] [--jobs 2] [--out bench/out/learning]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from modelac_cli.backends.spec import load_robot
from modelac_cli.errors import InputError
from modelac_cli.pipeline.collect import CollectConfig, collect
from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate
from modelac_cli.pipeline.fit_model import FitConfig, fit_model
from modelac_cli.pipeline.train.loop import TrainConfig, train, train_config

METHODS = ("modelac", "ac", "rnd-dp")


def shared_model(folder: Path, random_steps: int, states: int, data_seed: int = 1000, robot: str = "crawler", adjust: int = 0) -> Path:
    """The shared representation: random data at data_seed, fit-model --states N [--adjust K].
    Where no threshold gives exactly N states on that data (24 on seed 1000: the count jumps from
    23 to 25), the next data set is used (data_seed + 10000 j, j = 1..4), as `modelac experiment`
    does."""
    folder.mkdir(parents=True, exist_ok=True)
    model = folder / (f"model-{states}.h5" if adjust == 0 else f"model-{states}-adj{adjust}.h5")
    if model.exists():
        return model
    for j in range(5):
        log = folder / ("random.h5" if j == 0 else f"random-{data_seed + 10000 * j}.h5")
        if not log.exists():
            collect(CollectConfig(robot=robot, policy="random", steps=random_steps, seed=data_seed + 10000 * j, out=str(log)))
        try:
            fit_model(FitConfig(logs=(str(log),), out=str(model), states=states, adjust=adjust))
            return model
        except InputError:
            continue
    raise InputError(f"no data set of seeds {data_seed} + 10000 j (j < 5) gives exactly {states} states")


def evaluate_run(snapshot: Path | str, seed: int, greedy: bool, steps: int = 500) -> dict:
    """The benchmark's evaluation of one run's snapshot: `evaluate`, 3 trials x `steps` decision
    steps after its random warm-up, trial k seeded 10000 + seed + k."""
    return evaluate(EvaluateConfig(snapshot=str(snapshot), steps=steps, trials=3, seed=10_000 + seed, greedy=greedy))


def set_value(key: str, text: str):
    """A --set KEY=VALUE value in the type of TrainConfig's field (true/false for a flag; a number
    where the default is None)."""
    default = getattr(TrainConfig(), key)
    if isinstance(default, bool):
        if text.lower() not in ("true", "false", "1", "0"):
            raise SystemExit(f"--set {key}: a flag takes true or false, got {text!r}")
        return text.lower() in ("true", "1")
    return type(default)(text) if default is not None else float(text)


def run_folder(job: dict) -> Path:
    return Path(job["folder"]) / f"{job['method']}-s{job['seed']}"


def stored_job(job: dict) -> tuple[dict, dict | None]:
    """(the job as a stored result names it, the result stored in its run folder or None)."""
    out = run_folder(job)
    asked = {k: v for k, v in job.items() if k != "folder"}
    stored = json.loads((out / "result.json").read_text()) if (out / "result.json").exists() else None
    return asked, stored


def check_folders(jobs: list[dict]) -> None:
    """A run folder names only method and seed: refuse to overwrite a finished run of other
    settings (another --states, --set or budget) rather than lose it; use another --out."""
    for job in jobs:
        asked, stored = stored_job(job)
        if stored is not None and stored.get("job") != asked:
            raise SystemExit(f"{run_folder(job)} holds a finished run of other settings; give this row its own --out")


def trial(job: dict) -> dict:
    started = time.perf_counter()
    out = run_folder(job)
    asked, stored = stored_job(job)  # a stored result counts only for the same run
    if stored is not None and stored.get("job") == asked:
        return stored
    if out.exists():
        import shutil

        shutil.rmtree(out)
    cfg = train_config(
        job.get("preset", "default"), robot=job.get("robot", "crawler"), method=job["method"], seed=job["seed"], steps=10**7, minutes=job["minutes"], out=str(out),
        model=job["model"], freeze_states=job.get("freeze", True), checkpoint_every=10**6, **job.get("overrides", {}),
    )
    summary = train(cfg)
    result = {"method": job["method"], "seed": job["seed"], "train_steps": summary["steps"], "train_robot_min": summary["robot_time_s"] / 60,
              "train_reward_per_s": summary["train_reward_per_s"], "train_reward_per_s_last_window": summary["train_reward_per_s_last_window"]}
    for greedy in (True, False):
        ev = evaluate_run(out / "snapshot.h5", job["seed"], greedy, job["eval_steps"])
        result["greedy_mm_s" if greedy else "stochastic_mm_s"] = ev["forward_speed_mm_s"]
    result["wall_s"] = time.perf_counter() - started
    result["job"] = asked
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result


def random_trial(job: dict) -> dict:
    ev = evaluate(EvaluateConfig(snapshot="random", robot=job.get("robot", "crawler"), steps=job["eval_steps"], trials=3, seed=10_000 + job["seed"]))
    return {"method": "random", "seed": job["seed"], "greedy_mm_s": ev["forward_speed_mm_s"], "stochastic_mm_s": ev["forward_speed_mm_s"]}


def references(states: int, robot: str = "crawler") -> tuple[float, float | None]:
    """(best open-loop gait mm/s, representation ceiling mm/s or None) of the robot: best_gait.json
    (bench/best_gait.py) and ceiling.json (bench/ceiling.py --write) in its folder."""
    folder = load_robot(robot).folder
    best = json.loads((folder / "best_gait.json").read_text())["speed_mm_s"]
    ceiling_file = folder / "ceiling.json"
    ceiling = json.loads(ceiling_file.read_text()).get(str(states)) if ceiling_file.exists() else None
    return float(best), None if ceiling is None else float(ceiling["ceiling_mm_s"])


def table(results: list[dict], states: int = 13, robot: str = "crawler") -> str:
    """Markdown: per method and policy the mean, median, min, max speed over seeds, the seeds at
    >= 0.25 and >= 0.5 of the best gait, the mean as a fraction of the best gait and of the
    representation's ceiling, and every seed's speed."""
    best, ceiling = references(states, robot)
    lines = [f"best open-loop gait {best:.1f} mm/s; ceiling of the {states}-state representation "
             + (f"{ceiling:.1f} mm/s" if ceiling else "not measured (bench/ceiling.py --write)"), "",
             "| method | policy | mean mm/s | median | min | max | >= 0.25 gait | >= 0.5 gait | mean / gait | mean / ceiling | per seed |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for method in dict.fromkeys([*METHODS, *(r["method"] for r in results), "random"]):  # SB3 methods after the paper's
        rows = [r for r in results if r["method"] == method]
        if not rows:
            continue
        for key, label in (("greedy_mm_s", "greedy"), ("stochastic_mm_s", "sampled")):
            if method == "random" and label == "greedy":
                continue
            if method == "rnd-dp" and label == "sampled":
                continue
            v = np.array([r[key] for r in rows])
            frac_c = f"{v.mean() / ceiling:.2f}" if ceiling else "n/a"
            lines.append(f"| {method} | {label} | {v.mean():.1f} | {np.median(v):.1f} | {v.min():.1f} | {v.max():.1f} | "
                         f"{int((v >= 0.25 * best).sum())}/{v.size} | {int((v >= 0.5 * best).sum())}/{v.size} | "
                         f"{v.mean() / best:.2f} | {frac_c} | {' '.join(f'{x:.0f}' for x in v)} |")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="crawler", help="a robot of robots/ or the path of a robot folder")
    p.add_argument("--minutes", type=float, default=15.0, help="robot-time budget per training run")
    p.add_argument("--seeds", type=int, default=5, help="number of seeds")
    p.add_argument("--first-seed", type=int, default=0, help="seeds run from this one up")
    p.add_argument("--states", type=int, default=13)
    p.add_argument("--random-steps", type=int, default=3000)
    p.add_argument("--eval-steps", type=int, default=500)
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--methods", default=",".join(METHODS))
    p.add_argument("--set", action="append", default=[], help="override a TrainConfig field, e.g. --set alpha=0.1")
    p.add_argument("--preset", default="default", help="train preset the --set values start from: default, modelac (the defaults before late cooling and the speed reward, docs/lab/notebook.md#24-cooling-late-the-new-defaults) or paper")
    p.add_argument("--own-data", action="store_true", help="the quickstart's pipeline (docs/guide/quickstart.md): every seed k collects its own random log "
                   "(seed 2000 + k), fits --states on it, and trains with states allowed to grow (no --freeze-states)")
    p.add_argument("--adjust", type=int, default=0, help="fit-model --adjust K for the representation(s): K rounds of Adj")
    p.add_argument("--out", default="bench/out/learning")
    args = p.parse_args()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    overrides = {k: set_value(k, v) for k, v in (item.split("=", 1) for item in args.set)}
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    if args.own_data:
        models = {s: shared_model(folder / f"data-s{s}", args.random_steps, args.states, data_seed=2000 + s, robot=args.robot, adjust=args.adjust) for s in seeds}
    else:
        models = dict.fromkeys(seeds, shared_model(folder, args.random_steps, args.states, robot=args.robot, adjust=args.adjust))
    jobs = [
        {"method": m, "seed": s, "minutes": args.minutes, "model": str(models[s]), "folder": str(folder), "eval_steps": args.eval_steps,
         "overrides": overrides, "preset": args.preset, "freeze": not args.own_data, "robot": args.robot}
        for s in seeds for m in args.methods.split(",")
    ]
    check_folders(jobs)
    started = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(trial, jobs))
        results += list(pool.map(random_trial, [{"seed": s, "eval_steps": args.eval_steps, "robot": args.robot} for s in seeds]))
    for r in results:
        print(json.dumps(r))
    print()
    data = "own data per seed (2000 + seed), states grow" if args.own_data else "shared states"
    adj = f", Adj {args.adjust} rounds" if args.adjust else ""
    print(f"{load_robot(args.robot).name}, {args.states} {data} (fit from {args.random_steps} random steps{adj}), preset {args.preset}, {args.minutes:g} min of robot time per run, "
          f"seeds {seeds.start}-{seeds.stop - 1}, evaluation {args.eval_steps} steps x 3 trials; overrides {overrides or 'none'}; wall {time.perf_counter() - started:.0f} s")
    print(table(results, args.states, args.robot))


if __name__ == "__main__":
    main()
