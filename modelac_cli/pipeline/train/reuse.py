"""`modelac reuse`: a new task learned from stored experience (issue 28, item 3; docs/guide/tasks.md).

From logs of one robot (a finished forward run's, any others), for a task T:

1. relabel every step for T from its logged body poses (pipeline/relabel.py) and fit the
   representation (`--states` points) with the previous pose: `model.h5`, the default learner's
   states (point, pose commanded last);
2. fit the same logs on the same points without it: `model-plain.h5`, train's --model (its points;
   the previous-pose bias learner's counts start empty);
3. plan conservatively in the previous-pose model (core/conservative.py): `plan.h5`, a policy from
   the logs alone (`modelac evaluate DIR/plan.h5 --task T` measures it);
4. train T on the robot from the plan (`train --init-policy`, the previous-pose bias actor's two
   tables split from the plan: core/bias_tables.py) for `--minutes` of robot time, in the same
   folder: log.h5, snapshot.h5, checkpoints/, config.json as every train run.

`--minutes 0` stops after the plan. The folder's reuse.json records the settings, the command line,
the logs (path, sha256, kind) and each stage's summary; train's config.json records the logs under
"reuse" and every snapshot of the run lists them among its inputs. Every check (the settings, the
logs: one robot and pose set, relabelling possible, the folder) comes before the first file is written.
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import STEP_KEYS, FitConfig, fit_model, logs_task, no_exact_states, read_logs
from modelac_cli.pipeline.plan import CONSERVATIVE_PENALTY, PlanConfig, check_config as check_plan, plan
from modelac_cli.pipeline.relabel import RELABEL_KEYS
from modelac_cli.pipeline.rollout import ProgressFn
from modelac_cli.pipeline.train.config import TrainConfig, check_config as check_train, train_config
from modelac_cli.store.atomic import write_text_atomic
from modelac_cli.store.outputs import check_writable_folder

MODEL_FILE = "model.h5"
"""The relabelled logs fitted with the previous pose (what the plan plans on)."""
PLAIN_MODEL_FILE = "model-plain.h5"
"""The same points without the previous pose (train's --model)."""
PLAN_FILE = "plan.h5"
"""The conservative plan (train's --init-policy)."""
RECORD_FILE = "reuse.json"
"""Settings, command line, the logs reused and every stage's summary."""
OWN_FILES = (MODEL_FILE, PLAIN_MODEL_FILE, PLAN_FILE, RECORD_FILE)
STEPS_UNDER_MINUTES = 10**8
"""The step budget of the fine-tuning when only --minutes is given (as train's): the minutes end it."""
DEFAULT_STATES = 13
DEFAULT_MINUTES = 5.0
STARTS = ("plan", "cycle")
"""ReuseConfig.start: the conservative plan, or the logs' best open-loop cycle."""
CYCLE_MAX_POSES = 4
"""The cycle start ranks cycles of 2 up to this many poses (as bench/best_gait.py searches)."""
CYCLE_MIN_VISITS = 5
"""The cycle start ranks only cycles whose every consecutive pair of commands the logs hold this often."""
CYCLE_TOP = 10
"""Cycles of the ranking kept in reuse.json."""


@dataclass(frozen=True)
class ReuseConfig:
    """Resolved settings of one `reuse` run; written to the folder's reuse.json."""

    logs: tuple[str, ...] = ()
    """Experience logs of one robot and pose set, with body poses where their task is not `task`."""
    task: str = "backward"
    """Task to learn (tasks.py); the logs are relabelled for it."""
    out: str = "runs/reuse"
    """Run folder: the models, the plan, reuse.json, then train's files."""
    states: int = DEFAULT_STATES
    """Points of the representation fitted to the logs (fit-model --states; the nearest count within
    NEAR_STATES where no threshold gives exactly this many on the logs)."""
    penalty: float = CONSERVATIVE_PENALTY
    """Conservative plan's uncertainty penalty K (task's reward unit per step): a pair seen N times loses K / sqrt(N)."""
    greedy_prob: float = 0.7
    """Probability the plan gives its planned action among the supported ones (plan --greedy-prob)."""
    init_scale: float = 1.0
    """The planned start's preferences times this (train --init-scale): below 1 less sure."""
    plan_speed_reward: float = 0.0
    """The plan's --speed-reward D (s): plan on each step's reward times D / max(duration, D), as
    train's speed reward pays its learner; 0: the reward as logged (research setting: bench/learning.py --set)."""
    start: str = "plan"
    """The fine-tuning's start: plan, the conservative plan; cycle, the open-loop cycle of 2 to
    CYCLE_MAX_POSES poses the logs' pose-commanded-last statistics rank first (core/cycles.py;
    research setting: bench/learning.py --set start=cycle, docs/lab/offline-planning.md section 6)."""
    minutes: float = DEFAULT_MINUTES
    """Robot-minutes of fine-tuning from the plan; 0: stop after the plan."""
    steps: int | None = None
    """Most decision steps of fine-tuning (the first of steps and minutes ends it)."""
    seed: int = 0
    """Seed of the fine-tuning run."""
    force: bool = False
    """Replace an earlier reuse run in `out` (a folder holding reuse.json); nothing else is replaced."""


def folder_files(out: Path) -> dict[str, Path]:
    return {name: out / name for name in OWN_FILES}


def check_config(config: ReuseConfig) -> None:
    from modelac_cli.tasks import check_task

    if not config.logs:
        raise InputError("give at least one experience log")
    check_task(config.task)
    checks.integer("--states", config.states, low=1)
    checks.number("--minutes", config.minutes, low=0)
    if config.steps is not None:
        checks.integer("--steps", config.steps, low=1)
    checks.seed(config.seed)
    checks.number("--init-scale", config.init_scale, low=0)
    if config.start not in STARTS:
        raise InputError(f"start must be one of {', '.join(STARTS)}, got {config.start!r}")


def check_folder(config: ReuseConfig) -> bool:
    """Refuse an --out that cannot be a new run folder: True when an earlier reuse run there is to
    be replaced (--force), which happens only after every other check."""
    out = Path(config.out)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"--out {out}: folder {parent} does not exist")
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: is a file, give a folder")
    for log in config.logs:
        if out.resolve() in Path(log).resolve().parents:
            raise InputError(f"--out {out}: holds the log {log}; write the run to another folder")
    check_writable_folder(parent, out)
    if not out.exists() or not any(out.iterdir()):
        return False
    if not config.force:
        raise InputError(f"--out {out}: already exists and is not empty (give --force to replace an earlier reuse run there, or choose another folder)")
    if not (out / RECORD_FILE).is_file():
        raise InputError(f"--out {out}: is not a reuse run folder (no {RECORD_FILE}); --force replaces only those: choose another folder")
    return True


def fine_tune_config(config: ReuseConfig, log_attrs: dict) -> TrainConfig:
    """train's settings: the defaults, the logs' robot and poses file, the task, the plain model and the plan from the folder."""
    from modelac_cli.backends.robot_folder import reference_of

    out = Path(config.out)
    budget = {"minutes": config.minutes, "steps": STEPS_UNDER_MINUTES if config.steps is None else config.steps}
    poses = str(log_attrs.get("poses_file", "") or "") or None
    return train_config("default", robot=reference_of(log_attrs), poses=poses, task=config.task, out=str(out), model=str(out / PLAIN_MODEL_FILE), init_policy=str(out / PLAN_FILE),
                        init_scale=config.init_scale, seed=config.seed, **budget)


def reuse(config: ReuseConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    """The four stages (module docstring); on_progress gets {"stage": name, "text": ...} when a
    stage starts and ends, and train's step reports during the fine-tuning."""
    started = time.perf_counter()
    report = on_progress or (lambda info: None)
    check_config(config)
    plan_config = PlanConfig(model=str(Path(config.out) / MODEL_FILE), out=str(Path(config.out) / PLAN_FILE), conservative=True, penalty=config.penalty,
                             greedy_prob=config.greedy_prob, task=config.task, speed_reward=config.plan_speed_reward)
    check_plan(plan_config)
    replace_old = check_folder(config)
    spec, logs = read_logs(config.logs, fields=STEP_KEYS + RELABEL_KEYS)
    logs_task(logs, config.task)  # every log can be scored for the task (one robot and pose set: read_logs)
    if config.greedy_prob < 1.0 / spec.poses.n_actions:
        raise InputError(f"--greedy-prob must be at least 1/{spec.poses.n_actions} (uniform over the {spec.poses.n_actions} poses), got {config.greedy_prob:g}")
    train_settings = fine_tune_config(config, logs[0].attrs) if config.minutes > 0 else None
    if train_settings is not None:
        check_train(train_settings)
    n_steps = sum(log.n_steps for log in logs)
    del logs
    records = [snapshots.input_record(path) for path in config.logs]
    out = Path(config.out)
    if replace_old:
        shutil.rmtree(out)
    made_folder = not out.exists()
    out.mkdir(exist_ok=True)
    files = folder_files(out)
    try:
        return _stages(config, out, files, spec, records, n_steps, plan_config, train_settings, command_line, report, started)
    except InputError:  # the data refused a fit or the plan before the robot moved: nothing of this run stays
        if not (out / "log.h5").exists():  # the folder was new or empty: all it holds is this run's
            for path in out.iterdir():
                shutil.rmtree(path) if path.is_dir() else path.unlink()
            if made_folder:
                out.rmdir()
        raise


def _stages(config: ReuseConfig, out: Path, files: dict, spec, records: list, n_steps: int, plan_config: PlanConfig, train_settings,
            command_line: str, report, started: float) -> dict:
    """The four stages, in a folder that passed every check."""
    summary = {"out": str(out), "robot": spec.name, "task": config.task, "logs": records, "n_steps": n_steps}
    record = {"config": asdict(config), "command_line": command_line, "logs": records}

    def stage(name: str, text: str, work):
        report({"stage": name, "text": text})
        t0 = time.perf_counter()
        result = work()
        summary[name] = {**result, "wall_time_s": round(time.perf_counter() - t0, 3)}
        record["stages"] = {k: summary[k] for k in ("fit", "fit_plain", "plan", "train") if k in summary}
        write_text_atomic(files[RECORD_FILE], json.dumps(record, indent=2, default=str) + "\n")
        report({"stage": name, "done": True, "result": summary[name]})
        return result

    fit = FitConfig(logs=tuple(config.logs), out=str(files[MODEL_FILE]), states=config.states, prev_pose=True, task=config.task)
    fitted = stage("fit", f"relabel {len(config.logs)} log(s), {n_steps} steps, for {config.task}; fit {config.states} points x the pose before",
                   lambda: _without_visits(_fit_near(fit, command_line)))
    points = fitted["n_points"]  # --states, or the nearest count a threshold gives on these logs
    plain = FitConfig(logs=tuple(config.logs), out=str(files[PLAIN_MODEL_FILE]), states=points, task=config.task)
    stage("fit_plain", f"fit the same {points} points without the pose before (train's --model)", lambda: _without_visits(fit_model(plain, command_line=command_line)))
    _check_same_points(files[MODEL_FILE], files[PLAIN_MODEL_FILE])
    if config.start == "cycle":
        stage("plan", f"rank open-loop cycles of 2 to {CYCLE_MAX_POSES} poses by the logs' reward per second after each pose; start from the first",
              lambda: _cycle_plan(config, files, command_line))
    else:
        stage("plan", f"plan conservatively on {fitted['n_states']} states (penalty {config.penalty:g})",
              lambda: _without_states(plan(plan_config, command_line=command_line)))
    if train_settings is None:
        summary["train"] = None
    else:
        started_by = {"command": "reuse", "files": OWN_FILES, "inputs": records, "record": {k: v for k, v in record.items() if k != "stages"}}
        from modelac_cli.pipeline.train.loop import train

        budget = f"{config.minutes:g} robot-minutes" + (f" or {config.steps} steps" if config.steps is not None else "")
        stage("train", f"fine-tune {config.task} on the robot from the plan for {budget}",
              lambda: train(train_settings, command_line=command_line, on_progress=report, started_by=started_by))
    summary["wall_time_s"] = round(time.perf_counter() - started, 3)
    return summary


NEAR_STATES = 3
"""How far from --states the fit may go where no threshold gives exactly --states points on the logs."""


def _fit_near(fit: FitConfig, command_line: str) -> dict:
    """fit-model of --states points, or where no threshold gives exactly that many on these logs
    (the count can jump past a number as the threshold moves), of the nearest count that one does,
    N - 1, N + 1, N - 2, ... up to NEAR_STATES away; the summary says which (`states_asked`)."""
    wanted = fit.states
    for delta in [0] + [d for k in range(1, NEAR_STATES + 1) for d in (-k, k)]:
        if wanted + delta < 1:
            continue
        try:
            summary = fit_model(replace(fit, states=wanted + delta), command_line=command_line)
        except InputError as e:
            if not no_exact_states(e):
                raise
            continue
        return {**summary, "states_asked": wanted}
    raise InputError(f"no threshold gives between {max(wanted - NEAR_STATES, 1)} and {wanted + NEAR_STATES} points on these logs; give another --states")


def logs_cycles(paths, spec, task: str) -> list[tuple[float, tuple[int, ...], int]]:
    """The open-loop cycles of 2 to CYCLE_MAX_POSES poses ranked by the logs relabelled for task
    (core/cycles.py: pair statistics summed over the logs, each log's episodes apart), best first."""
    from modelac_cli.core.cycles import add, pair_stats, ranked_cycles
    from modelac_cli.pipeline.relabel import rewards_for
    from modelac_cli.pipeline.robot_check.gait_search import cycles

    _, logs = read_logs(paths, fields=STEP_KEYS + RELABEL_KEYS)
    A = spec.poses.n_actions
    stats = None
    for log in logs:
        steps = log.steps
        one = pair_stats(steps["action"], rewards_for(log.path, log.attrs, steps, spec, task), steps["duration_s"], steps["episode"], A)
        stats = one if stats is None else add(stats, one)
    return ranked_cycles(stats, cycles(A, CYCLE_MAX_POSES), CYCLE_MIN_VISITS)


def _cycle_plan(config: ReuseConfig, files: dict, command_line: str) -> dict:
    """The cycle start (ReuseConfig.start = "cycle"): the logs relabelled for the task, ranked by
    core/cycles.py, the first cycle written as the plan (a policy on model.h5's states that follows
    it with probability greedy_prob); the summary keeps the top CYCLE_TOP."""
    import numpy as np

    from modelac_cli.core.cycles import cycle_theta
    from modelac_cli.tasks import task_info

    snap = snapshots.read(files[MODEL_FILE])
    spec = snapshots.robot_of(snap)
    A = snap.n_actions
    ranked = logs_cycles(config.logs, spec, config.task)
    if not ranked:
        raise InputError(f"the logs hold no cycle of 2 to {CYCLE_MAX_POSES} poses whose every step was seen {CYCLE_MIN_VISITS} times: no cycle to start from")
    rate, best, fewest = ranked[0]
    n_points = int(np.asarray(snap.groups["representation"]["points"]).shape[0])
    theta = cycle_theta(n_points, A, best, 1.0, config.greedy_prob)
    groups = {"representation": snap.groups["representation"], "model": snap.groups["model"],
              "policy": {"theta": theta, "temperature": 1.0, "source": "cycle", "greedy_default": 1}}
    snapshots.save(files[PLAN_FILE], stage="plan", spec=spec, config=config, seed=-1, command_line=command_line,
                   inputs=[snapshots.input_record(files[MODEL_FILE])] + [snapshots.input_record(p) for p in config.logs], groups=groups)
    unit = f"{task_info(config.task).reward_unit}_per_s"
    name = lambda c: "cycle:" + ",".join(map(str, c))  # noqa: E731
    return {"out": str(files[PLAN_FILE]), "start": "cycle", "cycle": name(best), f"rate_{unit}": rate, "fewest_pair_visits": fewest,
            "cycles_ranked": len(ranked), "states_planned": int(theta.shape[0]), "top": [{"cycle": name(c), f"rate_{unit}": r, "fewest_pair_visits": n} for r, c, n in ranked[:CYCLE_TOP]]}


def _without_visits(fit_summary: dict) -> dict:
    """fit-model's summary without its per-state visits (the snapshot holds the counts)."""
    return {k: v for k, v in fit_summary.items() if k != "visits"}


def _without_states(plan_summary: dict) -> dict:
    """plan's summary without its per-state table (the plan snapshot keeps it: group support)."""
    return {k: v for k, v in plan_summary.items() if k not in ("states", "greedy_actions")}


def _check_same_points(a: Path, b: Path) -> None:
    """The two fits of one data found one set of points (the threshold search does not see the pose before)."""
    import numpy as np

    pa = snapshots.read(a).groups["representation"]["points"]
    pb = snapshots.read(b).groups["representation"]["points"]
    if pa.shape != pb.shape or not np.array_equal(pa, pb):
        raise InputError(f"{a} and {b}: the two fits found different points ({pa.shape[0]} and {pb.shape[0]})")
