"""Learning benchmark (issue: the learning core): modelac against ac, rnd-dp and random.

On the crawler (or --robot a1, or a robot folder): random data -> a 13-state representation (fit-model --states 13), shared by all
methods (--freeze-states); each method trains for a budget of simulated robot time, 5 seeds; the
final policy is evaluated on fresh robots. Prints a markdown table of forward speed (mean, min,
max over seeds) and writes per-run JSON next to it.

Sample efficiency (issue 27, DESIGN 9): every run is also evaluated at checkpoints, every
--checkpoint-minutes of robot time (default 1; 0 = none): the learner as it stood at the first
step at or after k minutes, rebuilt offline by replaying the run's own log through a fresh learner
(train --replay's exact replay: the training run itself is untouched, so its numbers are those of a
run without checkpoints), evaluated on fresh robots with the protocol of the final evaluation
(`evaluate_run`: 3 trials, seeds 10000 + seed + k, --eval-steps each) under the policy
--curve-policy (sampled by default; rnd-dp always greedy). SB3 methods cannot be replayed: they
write a checkpoint every SB3_CHECKPOINT_STEPS steps and the first one at or after k minutes is
taken. Per method it reports the robot-minutes to reach a quarter and half of the best gait
(`minutes_to`), the median over seeds with runs that never get there counted beyond the budget
(">15"), in sample-efficiency.json / .md, and draws sample-efficiency.png (median and
inter-quartile band per method, the best gait and random as lines).

    .venv/bin/python bench/learning.py [--robot crawler|a1|PATH] [--task forward|backward|turn-left|turn-right] [--minutes 15] [--seeds 5] [--jobs 2] [--out bench/out/learning]

--task T (docs/guide/tasks.md) runs the same benchmark for task T from scratch: the random data is
collected and paid for T, the model fitted, trained and evaluated for T, and every speed is T's
(backward speed in mm/s, a turn rate in deg/s), against T's best open-loop gait
(best_gait-T.json from bench/best_gait.py --task T --write). Its files are named for T, so a
forward row's representation and runs in the same --out are never reused for it.

--reuse-from DIR (issue 28: a new task from stored experience) adds two methods for a task T, run by `modelac reuse` (pipeline/train/reuse.py) instead of train: `reuse` starts seed
k from the stored experience of the finished forward run DIR/ac-sk (an --own-data row of DIR: its
log.h5 and the random log it was fitted on, DIR/data-sk/random.h5), `reuse-random` from that random
log alone (the paper's failure: a model built with random actions). Each relabels the logs for T,
fits --states points with the pose before, plans conservatively and fine-tunes T on the robot from
the plan for --minutes (train seed k; --minutes 0: the plan alone, no robot time). Minute 0 of its curve is the planned start; its result also
holds the plan alone (`plan_<speed>`: the plan's own policy, evaluated as the final snapshots are).
The robot-minutes counted are the fine-tuning's; the forward run's are already spent. In a row of
reuse methods alone, --set reaches `modelac reuse`'s settings (states, penalty, greedy_prob,
init_scale, plan_speed_reward, start), e.g. --set init_scale=3 or --set start=cycle. With
--task forward, `reuse-random` is the planned start of issue 27 (train --init-policy from a
conservative plan of the random data's model), to be compared seed by seed with the row's own `ac`
runs (the same random log, the same points, a uniform start).

A finished run's result is kept while its settings are unchanged; its evaluation curve is not one
of them (it is rebuilt from the run's log into eval-curve.json), so a row run with
--checkpoint-minutes 0 gains its curves when run again with checkpoints, without training again.

    .venv/bin/python bench/learning.py --own-data --minutes 15 --seeds 10 --methods ac --out F
    .venv/bin/python bench/learning.py --task backward --methods reuse,reuse-random --reuse-from F --minutes 5 --seeds 10 --out R
"""

from __future__ import annotations

import argparse
import json
import textwrap
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from modelac_cli.backends.spec import load_robot
from modelac_cli.errors import InputError
from modelac_cli.pipeline.collect import CollectConfig, collect
from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate
from modelac_cli.pipeline.fit_model import FitConfig, fit_model, no_exact_states
from modelac_cli.pipeline.train.loop import TrainConfig, train, train_config
from modelac_cli.tasks import DEFAULT_TASK, TASK_NAMES, task_info

METHODS = ("modelac", "ac", "rnd-dp")
REUSE_METHODS = ("reuse", "reuse-random")
"""Methods of --reuse-from: a forward run's stored experience (its log and its random log), or the random log alone."""
SB3_METHODS = ("ppo", "dqn", "a2c")
SB3_CHECKPOINT_STEPS = 10
"""Checkpoint spacing of SB3 runs in the benchmark (decision steps): the curve's point at k minutes
is the first checkpoint at or after them, at most this many steps late."""


def names(task: str = DEFAULT_TASK) -> dict:
    """The names a task's figures go by here: result keys of the greedy and sampled evaluations
    (forward's as they always were: greedy_mm_s, stochastic_mm_s), the curve points' speed key,
    the unit and name of the speed, the file suffix of its data and runs, and its best gait's
    file and key (bench/best_gait.py --write)."""
    info = task_info(task)
    if task == DEFAULT_TASK:
        return {"greedy": "greedy_mm_s", "stochastic": "stochastic_mm_s", "plan": f"plan_{info.speed_key}", "curve": "speed_mm_s", "unit": "mm/s",
                "name": "forward speed", "suffix": "", "best_file": "best_gait.json", "best_key": "speed_mm_s"}
    return {"greedy": f"greedy_{info.speed_key}", "stochastic": f"stochastic_{info.speed_key}", "plan": f"plan_{info.speed_key}", "curve": info.speed_key,
            "unit": info.speed_unit, "name": info.speed_name, "suffix": f"-{task}", "best_file": f"best_gait-{task}.json", "best_key": info.speed_key}


def shared_model(folder: Path, random_steps: int, states: int, data_seed: int = 1000, robot: str = "crawler", adjust: int = 0,
                 task: str = DEFAULT_TASK) -> Path:
    """The shared representation: random data at data_seed, fit-model --states N [--adjust K].
    Where no threshold gives exactly N states on that data (24 on seed 1000: the count jumps from
    23 to 25), the next data set is used (data_seed + 10000 j, j = 1..4), as `modelac experiment`
    does."""
    folder.mkdir(parents=True, exist_ok=True)
    suffix = names(task)["suffix"]
    model = folder / ((f"model-{states}" if adjust == 0 else f"model-{states}-adj{adjust}") + f"{suffix}.h5")
    if model.exists():
        return model
    for j in range(5):
        log = folder / (("random" if j == 0 else f"random-{data_seed + 10000 * j}") + f"{suffix}.h5")
        if not log.exists():
            collect(CollectConfig(robot=robot, policy="random", steps=random_steps, seed=data_seed + 10000 * j, out=str(log),
                                  task=None if task == DEFAULT_TASK else task))
        try:
            fit_model(FitConfig(logs=(str(log),), out=str(model), states=states, adjust=adjust, task=None if task == DEFAULT_TASK else task))
            return model
        except InputError as e:
            if not no_exact_states(e):
                raise
            continue
    raise InputError(f"no data set of seeds {data_seed} + 10000 j (j < 5) gives exactly {states} states")


def evaluate_run(snapshot: Path | str, seed: int, greedy: bool, steps: int = 500, task: str = DEFAULT_TASK) -> dict:
    """The benchmark's evaluation of one run's snapshot: `evaluate`, 3 trials x `steps` decision
    steps after its random warm-up, trial k seeded 10000 + seed + k, measuring `task`'s speed."""
    return evaluate(EvaluateConfig(snapshot=str(snapshot), steps=steps, trials=3, seed=10_000 + seed, greedy=greedy,
                                   task=None if task == DEFAULT_TASK else task))


def job_task(job: dict) -> str:
    """The task of a job (forward's jobs name none, as they always did)."""
    return job.get("task", DEFAULT_TASK)


REUSE_SETTINGS = ("states", "penalty", "greedy_prob", "init_scale", "plan_speed_reward", "start")
"""ReuseConfig fields --set reaches in a row of reuse methods only."""


def set_value(key: str, text: str, reusing: bool = False):
    """A --set KEY=VALUE value in the type of TrainConfig's field (true/false for a flag; a number
    where the default is None); in a row of reuse methods only, one of REUSE_SETTINGS of
    ReuseConfig (`modelac reuse`'s options)."""
    if reusing:
        from modelac_cli.pipeline.train.reuse import ReuseConfig

        if key not in REUSE_SETTINGS:
            raise SystemExit(f"--set {key}: a row of reuse methods takes --set for {', '.join(REUSE_SETTINGS)} (modelac reuse's options)")
        return type(getattr(ReuseConfig(), key))(text)
    default = getattr(TrainConfig(), key)
    if isinstance(default, bool):
        if text.lower() not in ("true", "false", "1", "0"):
            raise SystemExit(f"--set {key}: a flag takes true or false, got {text!r}")
        return text.lower() in ("true", "1")
    return type(default)(text) if default is not None else float(text)


def run_folder(job: dict) -> Path:
    return Path(job["folder"]) / f"{job['method']}-s{job['seed']}{names(job_task(job))['suffix']}"


def run_settings(job: dict) -> dict:
    """What a run depends on: the job without its folder and its evaluation curve (the curve is
    rebuilt from the run's log and stored apart, eval-curve.json, so a finished run gains one or
    another without training again)."""
    return {k: v for k, v in job.items() if k not in ("folder", "curve")}


def stored_job(job: dict) -> tuple[dict, dict | None]:
    """(the job as a stored result names it, the result stored in its run folder or None, its
    "job" compared by run_settings)."""
    out = run_folder(job)
    stored = json.loads((out / "result.json").read_text()) if (out / "result.json").exists() else None
    if stored is not None and "job" in stored:
        stored = {**stored, "job": run_settings(stored["job"])}
    return run_settings(job), stored


def check_folders(jobs: list[dict]) -> None:
    """A run folder names only method and seed: refuse to overwrite a finished run of other
    settings (another --states, --set or budget) rather than lose it; use another --out."""
    for job in jobs:
        asked, stored = stored_job(job)
        if stored is not None and stored.get("job") != asked:
            raise SystemExit(f"{run_folder(job)} holds a finished run of other settings; give this row its own --out")


def trial(job: dict) -> dict:
    """One training run and its final evaluation (reused when stored), then its evaluation curve
    at checkpoints when job["curve"] asks for one (reused when stored with the same settings)."""
    result = train_and_evaluate(job)
    if job.get("curve"):
        result = {**result, "curve": evaluation_curve(run_folder(job), job, result)}
    return result


def train_and_evaluate(job: dict) -> dict:
    started = time.perf_counter()
    out = run_folder(job)
    asked, stored = stored_job(job)  # a stored result counts only for the same run
    if stored is not None and stored.get("job") == asked:
        return stored
    if out.exists():
        import shutil

        shutil.rmtree(out)
    if job["method"] in REUSE_METHODS:
        return reuse_and_evaluate(job, out, started)
    cfg = train_config(
        job.get("preset", "default"), robot=job.get("robot", "crawler"), method=job["method"], seed=job["seed"], steps=10**7, minutes=job["minutes"], out=str(out),
        model=job["model"], freeze_states=job.get("freeze", True), checkpoint_every=job.get("checkpoint_every", 10**6), **job.get("overrides", {}),
        **({"task": job["task"]} if "task" in job else {}),
    )
    summary = train(cfg)
    result = {"method": job["method"], "seed": job["seed"], "train_steps": summary["steps"], "train_robot_min": summary["robot_time_s"] / 60,
              "train_reward_per_s": summary["train_reward_per_s"], "train_reward_per_s_last_window": summary["train_reward_per_s_last_window"]}
    task, n = job_task(job), names(job_task(job))
    for greedy in (True, False):
        ev = evaluate_run(out / "snapshot.h5", job["seed"], greedy, job["eval_steps"], task)
        result[n["greedy"] if greedy else n["stochastic"]] = ev[task_info(task).speed_key]
    result["wall_s"] = time.perf_counter() - started
    result["job"] = asked
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result


def reuse_logs(source: Path, method: str, seed: int) -> list[str]:
    """The logs `method` reuses for seed k: the forward run source/ac-sk's log and the random log
    its representation was fitted on (source/data-sk/random.h5); reuse-random the random log alone."""
    random_log = source / f"data-s{seed}" / "random.h5"
    logs = [random_log] if method == "reuse-random" else [source / f"ac-s{seed}" / "log.h5", random_log]
    for log in logs:
        if not log.is_file():
            raise SystemExit(f"--reuse-from {source}: no {log}; run the forward row there first (--own-data --methods ac)")
    return [str(log) for log in logs]


def reuse_and_evaluate(job: dict, out: Path, started: float) -> dict:
    """One `modelac reuse` run (relabel, fit, conservative plan, fine-tune for job["minutes"]), its
    plan alone and its final snapshot evaluated as train_and_evaluate's runs are."""
    from modelac_cli.pipeline.train.reuse import PLAN_FILE, ReuseConfig, reuse

    task, n = job_task(job), names(job_task(job))
    out.parent.mkdir(parents=True, exist_ok=True)
    summary = reuse(ReuseConfig(logs=tuple(job["logs"]), task=task, out=str(out), minutes=job["minutes"], seed=job["seed"], **job.get("overrides", {})),
                    command_line=f"bench/learning.py {job['method']}")
    trained = summary["train"] or {"steps": 0, "robot_time_s": 0.0, "train_reward_per_s": None, "train_reward_per_s_last_window": None}
    result = {"method": job["method"], "seed": job["seed"], "reused_steps": summary["n_steps"], "plan_states": summary["plan"]["states_planned"],
              "train_steps": trained["steps"], "train_robot_min": trained["robot_time_s"] / 60,
              "train_reward_per_s": trained["train_reward_per_s"], "train_reward_per_s_last_window": trained["train_reward_per_s_last_window"]}
    ev = evaluate_run(out / PLAN_FILE, job["seed"], True, job["eval_steps"], task)  # greedy: a plan's own default
    result[n["plan"]] = ev[task_info(task).speed_key]
    for greedy in (True, False):  # --minutes 0: the plan is the policy (its own action probabilities, both rows)
        ev = evaluate_run(out / "snapshot.h5", job["seed"], greedy, job["eval_steps"], task) if summary["train"] else ev
        result[n["greedy"] if greedy else n["stochastic"]] = ev[task_info(task).speed_key]
    result["wall_s"] = time.perf_counter() - started
    result["job"] = run_settings(job)
    (out / "result.json").write_text(json.dumps(result, indent=2))
    return result


def checkpoint_bounds(budget_min: float, every_min: float) -> list[float]:
    """Robot-minutes of the checkpoints: 0, every, 2 every, ... up to the budget (included)."""
    if every_min <= 0:
        return []
    n = int(np.floor(budget_min / every_min + 1e-9))
    return [round(k * every_min, 9) for k in range(n + 1)]


def replayed_checkpoints(out: Path, minutes: list[float]) -> list[tuple[float, Path, int, float]]:
    """Snapshots of a run of modelac's learners at each of `minutes` (robot time), rebuilt by
    replaying its log through a fresh learner of its config (replay.replay_steps, actions checked
    against the log, so the rebuilt learner is the one that ran): at minute m, the learner after
    the first step whose robot time reaches m (minute 0: before any step). Returns (minute,
    snapshot, steps, robot time s) for the minutes the run reached; written to out/minutes/."""
    from modelac_cli.pipeline.train.replay import replay_steps
    from modelac_cli.pipeline.train.run import TrainRun, read_run_config
    from modelac_cli.store.episode_log import read_log

    config = read_run_config(out)
    spec = load_robot(config.robot, Path(config.poses) if config.poses else None).with_task(config.task)
    log = read_log(out / "log.h5", obs_dim=spec.obs_dim, n_actions=spec.poses.n_actions)
    folder = out / "minutes"
    folder.mkdir(exist_ok=True)
    run = TrainRun.start(config, spec, command_line="bench/learning.py checkpoint replay", folder=folder)
    found, pending, i = [], list(minutes), 0
    while pending:
        if run.curve.robot_time >= pending[0] * 60.0:
            run.follow_schedule()  # the policy at the temperature of this point of the run (as finish does)
            path = folder / f"minute-{pending[0]:06.2f}.h5"
            run.save(path)
            found.append((pending.pop(0), path, run.step, run.curve.robot_time))
            continue
        if i >= log.n_steps:
            break
        replay_steps(run, log.steps, i, i + 1, check_actions=True)
        i += 1
    return found


def sb3_checkpoints(out: Path, minutes: list[float]) -> list[tuple[float, Path, int, float]]:
    """An SB3 run's checkpoints (every SB3_CHECKPOINT_STEPS steps) nearest after each of
    `minutes`; minute 0 is not stored (SB3's initial network)."""
    from modelac_cli.pipeline import snapshots

    stored = []
    for path in sorted((out / "checkpoints").glob("step-*.h5")):
        progress = snapshots.read(path).groups["progress"]
        stored.append((float(progress["robot_time_s"]), int(progress["step"]), path))
    stored.append((None, None, out / "snapshot.h5"))
    found = []
    for m in minutes:
        if m == 0:
            continue
        for t, step, path in stored:
            if t is None:
                final = snapshots.read(path).groups["progress"]
                t, step = float(final["robot_time_s"]), int(final["step"])
            if t >= m * 60.0:
                found.append((m, path, step, t))
                break
    return found


def evaluation_curve(out: Path, job: dict, result: dict) -> dict:
    """The run's evaluated speed at checkpoints (module docstring), stored in out/eval-curve.json
    and reused while job["curve"] is unchanged."""
    settings = {**job["curve"], "eval_steps": job["eval_steps"]}
    path = out / "eval-curve.json"
    if path.exists():
        stored = json.loads(path.read_text())
        if stored.get("settings") == settings:
            return stored
    minutes = checkpoint_bounds(job["minutes"], settings["every_min"])
    sb3 = job["method"] in SB3_METHODS
    points = (sb3_checkpoints if sb3 else replayed_checkpoints)(out, minutes)
    greedy = True if job["method"] == "rnd-dp" else settings["policy"] == "greedy"
    task = job_task(job)
    rows = []
    for minute, snapshot, step, robot_s in points:
        ev = evaluate_run(snapshot, job["seed"], greedy, job["eval_steps"], task)
        rows.append({"minute": minute, "step": step, "robot_time_s": robot_s, names(task)["curve"]: ev[task_info(task).speed_key]})
    curve = {"settings": settings, "greedy": greedy, "points": rows}
    path.write_text(json.dumps(curve, indent=2))
    return curve


def minutes_to(minutes, speeds, threshold: float) -> float:
    """Robot-minutes at which an evaluated curve first reaches `threshold` (the task's unit): the first
    checkpoint's minute if it starts there; else linear interpolation between the last checkpoint
    below and the first at or above it; inf if it never gets there."""
    minutes, speeds = np.asarray(minutes, dtype=np.float64), np.asarray(speeds, dtype=np.float64)
    if speeds.size == 0:
        return float("inf")
    if speeds[0] >= threshold:
        return float(minutes[0])
    for k in range(1, speeds.size):
        if speeds[k] >= threshold:
            lo, hi = speeds[k - 1], speeds[k]
            return float(minutes[k - 1] + (threshold - lo) / (hi - lo) * (minutes[k] - minutes[k - 1]))
    return float("inf")


def median_minutes(values) -> float:
    """The median of per-seed minutes, runs that never got there (inf) counted beyond every
    finite one: inf when they are half or more."""
    return float(np.median(np.asarray(values, dtype=np.float64))) if len(values) else float("inf")


def shown_minutes(value: float, budget: float) -> str:
    return f">{budget:g}" if not np.isfinite(value) else f"{value:.1f}"


def efficiency(results: list[dict], best: float, budget: float, task: str = DEFAULT_TASK) -> dict:
    """Per method: the minutes to 0.25 and 0.5 of the best gait per seed and their median, and the
    evaluated speed at each checkpoint minute (median, quartiles, min, max over seeds). Random
    (no learning) is one constant row: its evaluation at every minute."""
    out, n = {}, names(task)
    sampled, key = n["stochastic"], n["curve"]
    for method in dict.fromkeys(r["method"] for r in results):
        rows = [r for r in results if r["method"] == method]
        if method == "random":
            v = np.array([r[sampled] for r in rows])
            per_seed = {str(r["seed"]): {"to_quarter": 0.0 if r[sampled] >= 0.25 * best else float("inf"),
                                         "to_half": 0.0 if r[sampled] >= 0.5 * best else float("inf")} for r in rows}
            curve = {"minutes": [0.0, budget], "median": [float(np.median(v))] * 2, "q25": [float(np.percentile(v, 25))] * 2,
                     "q75": [float(np.percentile(v, 75))] * 2, "min": [float(v.min())] * 2, "max": [float(v.max())] * 2}
        else:
            rows = [r for r in rows if r.get("curve", {}).get("points")]
            if not rows:
                continue
            per_seed = {}
            for r in rows:
                m = [p["minute"] for p in r["curve"]["points"]]
                s = [p[key] for p in r["curve"]["points"]]
                per_seed[str(r["seed"])] = {"to_quarter": minutes_to(m, s, 0.25 * best), "to_half": minutes_to(m, s, 0.5 * best)}
            grid = sorted({p["minute"] for r in rows for p in r["curve"]["points"]})
            table = np.array([[next((p[key] for p in r["curve"]["points"] if p["minute"] == g), np.nan) for g in grid] for r in rows])
            curve = {"minutes": grid, **{k: [float(x) for x in f(table)] for k, f in (
                ("median", lambda a: np.nanmedian(a, axis=0)), ("q25", lambda a: np.nanpercentile(a, 25, axis=0)),
                ("q75", lambda a: np.nanpercentile(a, 75, axis=0)), ("min", lambda a: np.nanmin(a, axis=0)), ("max", lambda a: np.nanmax(a, axis=0)))}}
            curve["seeds_per_minute"] = [int(x) for x in np.isfinite(table).sum(axis=0)]
        out[method] = {"seeds": len(rows), "per_seed": per_seed,
                       "to_quarter_median": median_minutes([p["to_quarter"] for p in per_seed.values()]),
                       "to_half_median": median_minutes([p["to_half"] for p in per_seed.values()]),
                       "curve": curve}
    return out


def efficiency_table(eff: dict, best: float, budget: float, policy: str, task: str = DEFAULT_TASK) -> str:
    """Markdown: per method the median robot-minutes to 0.25 and 0.5 of the best gait (">budget":
    not reached by half the seeds or more), the seeds that reached each, the median evaluated
    speed at 5 minutes and at the budget, and every seed's minutes to 0.5."""
    u = names(task)["unit"]
    lines = [("" if task == DEFAULT_TASK else f"task {task}, {names(task)['name']}: ")
             + f"robot-minutes to reach a quarter ({0.25 * best:.1f} {u}) and half ({0.5 * best:.1f} {u}) of the best open-loop gait "
             f"({best:.1f} {u}); evaluated {policy} (rnd-dp greedy) on fresh robots at every checkpoint; median over seeds, runs that "
             f"never get there counted beyond the budget ({budget:g} min)", "",
             f"| method | seeds | min to 0.25 gait | reached | min to 0.5 gait | reached | median {u} at 5 min | at budget | per seed min to 0.5 |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---|"]
    for method, e in eff.items():
        c = e["curve"]
        at = {m: v for m, v in zip(c["minutes"], c["median"])}
        five = at.get(5.0, at[c["minutes"][-1]] if method == "random" else None)
        q = [p["to_quarter"] for p in e["per_seed"].values()]
        h = [p["to_half"] for p in e["per_seed"].values()]
        lines.append(f"| {method} | {e['seeds']} | {shown_minutes(e['to_quarter_median'], budget)} | {sum(np.isfinite(q))}/{len(q)} | "
                     f"{shown_minutes(e['to_half_median'], budget)} | {sum(np.isfinite(h))}/{len(h)} | "
                     f"{'n/a' if five is None else f'{five:.1f}'} | {c['median'][-1]:.1f} | {' '.join(shown_minutes(x, budget) for x in h)} |")
    return "\n".join(lines)


def efficiency_figure(eff: dict, best: float, budget: float, path: Path, title: str, task: str = DEFAULT_TASK) -> bool:
    """Evaluated speed against robot-minutes: per method the median over seeds and the
    inter-quartile band; the best gait and half of it as horizontal lines; random as a line."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for method, e in eff.items():
        c = e["curve"]
        style = {"color": "0.4", "linestyle": ":"} if method == "random" else {}
        line, = ax.plot(c["minutes"], c["median"], label=f"{method} (median of {e['seeds']})", marker="" if method == "random" else ".", **style)
        ax.fill_between(c["minutes"], c["q25"], c["q75"], color=line.get_color(), alpha=0.15, linewidth=0)
    n = names(task)
    ax.axhline(best, color="k", linestyle="--", linewidth=1, label=f"best open-loop gait {best:.0f} {n['unit']}")
    ax.axhline(0.5 * best, color="k", linestyle=":", linewidth=0.8, label="half of it")
    ax.set_xlim(0, budget)
    ax.set_xlabel("robot-minutes of training")
    ax.set_ylabel(f"evaluated {n['name']}, {n['unit']}")
    ax.set_title("\n".join(textwrap.wrap(title, 120)), fontsize=7)  # the row's whole header, wrapped to the figure's width
    ax.legend(fontsize=7, loc="upper left")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return True


def random_trial(job: dict) -> dict:
    task = job_task(job)
    ev = evaluate(EvaluateConfig(snapshot="random", robot=job.get("robot", "crawler"), steps=job["eval_steps"], trials=3, seed=10_000 + job["seed"],
                                 task=None if task == DEFAULT_TASK else task))
    n, speed = names(task), ev[task_info(task).speed_key]
    return {"method": "random", "seed": job["seed"], n["greedy"]: speed, n["stochastic"]: speed}


def references(states: int, robot: str = "crawler", task: str = DEFAULT_TASK) -> tuple[float, float | None]:
    """(best open-loop gait, representation ceiling or None) of the robot for `task`, in its unit:
    best_gait.json (bench/best_gait.py; another task's best_gait-TASK.json, --task T --write) and
    ceiling.json (bench/ceiling.py --write: forward only) in its folder."""
    folder = load_robot(robot).folder
    n = names(task)
    path = folder / n["best_file"]
    if not path.exists():
        raise SystemExit(f"{path}: no best open-loop gait of task {task} yet: run bench/best_gait.py --robot {robot} --task {task} --write")
    best = json.loads(path.read_text())[n["best_key"]]
    if task != DEFAULT_TASK:
        return float(best), None
    ceiling_file = folder / "ceiling.json"
    ceiling = json.loads(ceiling_file.read_text()).get(str(states)) if ceiling_file.exists() else None
    return float(best), None if ceiling is None else float(ceiling["ceiling_mm_s"])


def table(results: list[dict], states: int = 13, robot: str = "crawler", task: str = DEFAULT_TASK) -> str:
    """Markdown: per method and policy the mean, median, min, max speed over seeds, the seeds at
    >= 0.25 and >= 0.5 of the best gait, the mean as a fraction of the best gait and of the
    representation's ceiling, and every seed's speed."""
    best, ceiling = references(states, robot, task)
    n = names(task)
    u = n["unit"]
    lines = [("" if task == DEFAULT_TASK else f"task {task}, {n['name']}: ")
             + f"best open-loop gait {best:.1f} {u}; ceiling of the {states}-state representation "
             + (f"{ceiling:.1f} {u}" if ceiling else "not measured (bench/ceiling.py --write)"), "",
             f"| method | policy | mean {u} | median | min | max | >= 0.25 gait | >= 0.5 gait | mean / gait | mean / ceiling | per seed |",
             "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for method in dict.fromkeys([*METHODS, *(r["method"] for r in results), "random"]):  # SB3 methods after the paper's
        rows = [r for r in results if r["method"] == method]
        if not rows:
            continue
        for key, label in ((n["plan"], "plan alone"), (n["greedy"], "greedy"), (n["stochastic"], "sampled")):
            if label == "plan alone" and method not in REUSE_METHODS:
                continue
            if method in REUSE_METHODS and label != "plan alone" and all(r["train_steps"] == 0 for r in rows):
                continue  # --minutes 0: the plan is the policy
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
    p.add_argument("--task", default=DEFAULT_TASK, choices=TASK_NAMES, help="the task paid for, trained and measured (docs/guide/tasks.md)")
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
    p.add_argument("--checkpoint-minutes", type=float, default=1.0, help="evaluate every run at every this many robot-minutes (0 = only at the end)")
    p.add_argument("--curve-policy", choices=("sampled", "greedy"), default="sampled", help="policy evaluated at the checkpoints (rnd-dp: always greedy)")
    p.add_argument("--reuse-from", default=None, help="an --own-data forward row's --out whose runs (ac-sK) the methods reuse and reuse-random "
                   "start a non-forward --task from (modelac reuse; module docstring)")
    p.add_argument("--out", default="bench/out/learning")
    args = p.parse_args()
    folder = Path(args.out)
    folder.mkdir(parents=True, exist_ok=True)
    methods = args.methods.split(",")
    reusing = [m for m in methods if m in REUSE_METHODS]
    if reusing and len(reusing) != len(methods) and args.set:
        raise SystemExit("--set: give a row of reuse methods its own run (their --set names modelac reuse's options, the others' train's)")
    overrides = {k: set_value(k, v, bool(reusing)) for k, v in (item.split("=", 1) for item in args.set)}
    seeds = range(args.first_seed, args.first_seed + args.seeds)
    task = args.task
    references(args.states, args.robot, task)  # the task's best gait is there before any run starts
    if reusing and args.reuse_from is None:
        raise SystemExit(f"--methods {','.join(reusing)}: give --reuse-from (a forward --own-data row)")
    if reusing and args.preset != "default":
        raise SystemExit(f"--methods {','.join(reusing)}: reuse fine-tunes at train's defaults; --preset is for the other methods' own row")
    logs = {(m, s): reuse_logs(Path(args.reuse_from), m, s) for m in reusing for s in seeds}
    if len(reusing) == len(methods):
        models = dict.fromkeys(seeds, None)  # reuse fits its own representation from the logs
    elif args.own_data:
        models = {s: shared_model(folder / f"data-s{s}", args.random_steps, args.states, data_seed=2000 + s, robot=args.robot, adjust=args.adjust, task=task)
                  for s in seeds}
    else:
        models = dict.fromkeys(seeds, shared_model(folder, args.random_steps, args.states, robot=args.robot, adjust=args.adjust, task=task))
    named = {} if task == DEFAULT_TASK else {"task": task}
    jobs = [
        {"method": m, "seed": s, "minutes": args.minutes, "model": None if models[s] is None else str(models[s]), "folder": str(folder), "eval_steps": args.eval_steps,
         "overrides": overrides, "preset": args.preset, "freeze": not args.own_data, "robot": args.robot, **named,
         **({"logs": logs[m, s]} if m in REUSE_METHODS else {})}
        for s in seeds for m in methods
    ]
    for job in jobs:
        if job["method"] in SB3_METHODS and args.checkpoint_minutes > 0:
            job["checkpoint_every"] = SB3_CHECKPOINT_STEPS  # SB3 cannot be replayed: checkpoints as it goes
        if args.checkpoint_minutes > 0 and args.minutes > 0:
            job["curve"] = {"every_min": args.checkpoint_minutes, "policy": args.curve_policy}
    check_folders(jobs)
    started = time.perf_counter()
    with ProcessPoolExecutor(args.jobs) as pool:
        results = list(pool.map(trial, jobs))
        results += list(pool.map(random_trial, [{"seed": s, "eval_steps": args.eval_steps, "robot": args.robot, **named} for s in seeds]))
    for r in results:
        print(json.dumps({k: v for k, v in r.items() if k != "curve"}))
    print()
    adj = f", Adj {args.adjust} rounds" if args.adjust else ""
    data = ("states fitted by reuse to each seed's reused logs (--reuse-from)" if len(reusing) == len(methods) else
            f"{'own data per seed (2000 + seed), states grow' if args.own_data else 'shared states'} (fit from {args.random_steps} random steps{adj})")
    print(f"{load_robot(args.robot).name}{'' if task == DEFAULT_TASK else f', task {task}'}, {args.states} {data}, preset {args.preset}, {args.minutes:g} min of robot time per run, "
          f"seeds {seeds.start}-{seeds.stop - 1}, evaluation {args.eval_steps} steps x 3 trials; overrides {overrides or 'none'}; wall {time.perf_counter() - started:.0f} s")
    print(table(results, args.states, args.robot, task))
    if args.checkpoint_minutes > 0 and args.minutes > 0:
        best, _ = references(args.states, args.robot, task)
        eff = efficiency(results, best, args.minutes, task)
        title = f"{load_robot(args.robot).name}{'' if task == DEFAULT_TASK else f', task {task}'}, {args.states} {data}, preset {args.preset}, seeds {seeds.start}-{seeds.stop - 1}"
        text = efficiency_table(eff, best, args.minutes, args.curve_policy, task)
        suffix = names(task)["suffix"]
        best_key = "best_gait_mm_s" if task == DEFAULT_TASK else f"best_gait_{names(task)['best_key']}"
        (folder / f"sample-efficiency{suffix}.json").write_text(json.dumps({"title": title, **named, best_key: best, "budget_min": args.minutes,
                                                                            "policy": args.curve_policy, "band": "inter-quartile", "methods": eff}, indent=2))
        (folder / f"sample-efficiency{suffix}.md").write_text(f"{title}\n\n{text}\n")
        drawn = efficiency_figure(eff, best, args.minutes, folder / f"sample-efficiency{suffix}.png", title, task)
        print()
        print(text)
        print(f"\nwrote {folder / f'sample-efficiency{suffix}.json'}, .md" + (", .png (median and inter-quartile band)" if drawn else ""))


if __name__ == "__main__":
    main()
