"""`modelac experiment`: the paper's experiments (figures 4-7) as one grid of independent trials,
run in a local process pool or on a dask.distributed cluster, resumable, with a report.

Output folder DIR:
- `experiment.json`: the resolved grid and the command line.
- `trials/<trial-id>/result.json`: one finished trial (its payload, numbers and curve rows),
  written by the client; `trials/<trial-id>/error.json`: a failed one (retried on resume).
  Local trials keep their run folder in `trials/<trial-id>/run/`; dask trials run in a
  temporary folder on the worker and only their returned numbers travel back.
- `cache/`: random data sets shared by the local trials of one seed.
- `report.md`, `results.json` and the PNG figures (experiment_report.py).

Resume: run the same command again; trials with a result.json whose payload equals the new
one are skipped, a result.json of a different payload is refused (another grid: use another DIR).
"""

from __future__ import annotations

import json
import multiprocessing
import socket
import time
import tomllib
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path
from typing import Callable

from modelac_cli import checks
from modelac_cli.core.refine import SCORES
from modelac_cli.errors import InputError
from modelac_cli.pipeline.experiment.trial import run_trial, stage_chain
from modelac_cli.pipeline.train.run_config import in_keys_words
from modelac_cli.pipeline.train.config import METHODS, TRAIN_METHODS, TrainConfig, check_config as check_train_config, config_from_table
from modelac_cli.store.atomic import write_text_atomic

SCHEDULER_CONNECT_TIMEOUT_S = 5.0

FIG7_STAGES = ("base", "Adj", "AdjSp1", "AdjSp2", "AdjSp3", "AdjSp4", "AdjSp5")


@dataclass(frozen=True)
class Grid:
    """What an experiment runs: methods x representation sizes x seeds, plan-only representation
    stages x seeds, baselines x seeds, and the budgets and evaluation settings they share."""

    name: str = "paper"
    """Preset or grid-file name, for titles."""
    robot: str = "crawler"
    """Robot to run on (a simulator: trials run in parallel)."""
    methods: tuple[str, ...] = METHODS
    """Training methods (figures 4-6), each trained on every representation size."""
    states: tuple[int, ...] = (13, 24, 46)
    """Representation sizes for the training methods (fit-model --states N, frozen)."""
    stages: tuple[str, ...] = FIG7_STAGES
    """Plan-only stages of figure 7: base (fit-model --states stage_states), Adj, AdjSp1..K."""
    stage_states: int = 13
    """States of the representation the figure-7 stages start from."""
    baselines: tuple[str, ...] = ("random",)
    """Fixed policies evaluated per seed (only `random`)."""
    trials: int = 5
    """Seeds 0..trials-1 of every cell."""
    minutes: float = 15.0
    """Robot-time budget of every training trial, in minutes."""
    random_steps: int = 3000
    """Random decision steps of each seed's data set (the representation and figure 7's model)."""
    data_seed: int = 1000
    """Trial seed k uses the random data set collected with seed data_seed + k."""
    adjust: int = 10
    """Rounds of Adj (centre of gravity) for figure 7."""
    split_score: str = "heldout"
    """Split score for figure 7: heldout or bic."""
    min_visits: int = 30
    """Transitions each side of a split must keep."""
    eval_steps: int = 300
    """Decision steps of every evaluation trial."""
    eval_trials: int = 3
    """Evaluation trials (fresh robots) per evaluated policy; their mean is the trial's speed."""
    curve_points: int = 6
    """Learning-curve points per training trial: checkpoints at k/curve_points of the budget."""
    train: dict = field(default_factory=dict)
    """Overrides of TrainConfig fields for every training trial (e.g. alpha = 0.05)."""


PRESETS = {
    "paper": {"train": {"preset": "paper"}},
    "defaults": {"name": "defaults", "stages": (), "train": {"preset": "default"}},
    "fig4": {"name": "fig4", "states": (13,), "stages": (), "train": {"preset": "paper"}},
    "fig5": {"name": "fig5", "states": (24,), "stages": (), "train": {"preset": "paper"}},
    "fig6": {"name": "fig6", "states": (46,), "stages": (), "train": {"preset": "paper"}},
    "fig7": {"name": "fig7", "methods": (), "states": (), "stages": FIG7_STAGES},
}


@dataclass(frozen=True)
class ExperimentConfig:
    """Resolved settings of one `experiment` run."""

    preset: str | None = "paper"
    """paper (figures 4-7 at the paper's settings), defaults (figures 4-6 at train's defaults),
    fig4, fig5, fig6 or fig7; None with `grid_file`."""
    grid_file: str | None = None
    """A TOML grid (Grid's fields as keys, a [train] table of overrides); replaces the preset."""
    out: str = "runs/experiment"
    """Output folder (resumed when it holds an experiment)."""
    trials: int | None = None
    """Override the grid's trials (seeds)."""
    minutes: float | None = None
    """Override the grid's robot-time budget per training trial."""
    jobs: int = 2
    """Local worker processes (ignored with a scheduler)."""
    scheduler: str | None = None
    """dask.distributed scheduler address (tcp://host:port); None: a local process pool."""


def load_grid_file(path: str) -> dict:
    if Path(path).is_dir():
        raise InputError(f"--grid {path}: is a folder, give a TOML file")
    try:
        doc = tomllib.loads(Path(path).read_bytes().decode("utf-8"))
    except FileNotFoundError:
        raise InputError(f"--grid {path}: no such file") from None
    except OSError as exc:
        raise InputError(f"--grid {path}: cannot read ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise InputError(f"--grid {path}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"--grid {path}: not valid TOML ({' '.join(str(exc).split())})") from None
    known = {f.name for f in fields(Grid)}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise InputError(f"--grid {path}: unknown key {unknown[0]!r} (known: {', '.join(sorted(known))})")
    doc.setdefault("name", Path(path).stem)
    return doc


def resolve_grid(config: ExperimentConfig) -> Grid:
    if config.grid_file:
        values = load_grid_file(config.grid_file)
    elif config.preset in PRESETS:
        values = dict(PRESETS[config.preset])
    else:
        raise InputError(f"unknown experiment {config.preset!r}: use {', '.join(PRESETS)} or --grid FILE.toml")
    if config.trials is not None:  # the command line's overrides first: what fails below is the grid's
        checks.integer("--trials", config.trials, low=1)
    if config.minutes is not None:
        checks.number("--minutes", config.minutes, above=0)
    try:
        for key in ("methods", "states", "stages", "baselines"):
            if key in values:
                if not isinstance(values[key], (list, tuple)):
                    raise InputError(f"grid {key} must be a list, got {values[key]!r}")
                values[key] = tuple(values[key])
        grid = Grid(**values)
        if config.trials is not None:
            grid = replace(grid, trials=config.trials)
        if config.minutes is not None:
            grid = replace(grid, minutes=config.minutes)
        check_grid(grid)
    except InputError as exc:
        if config.grid_file:
            raise InputError(f"--grid {config.grid_file}: {exc}") from None
        raise
    return grid


def check_grid(grid: Grid) -> None:
    """Every value of the grid, typed and in range, and the [train] overrides through train's own
    check, so that a bad grid fails here rather than in every trial."""
    checks.text("grid name", grid.name)
    checks.text("grid robot", grid.robot)
    checks.integer("grid trials", grid.trials, low=1)
    checks.number("grid minutes", grid.minutes, above=0)
    for method in grid.methods:
        checks.choice("grid methods", method, TRAIN_METHODS)
    for n in grid.states:
        checks.integer("grid states", n, low=1)
    checks.integer("grid stage_states", grid.stage_states, low=1)
    for stage in grid.stages:
        checks.text("grid stages", stage)
    stage_chain(list(grid.stages))
    for baseline in grid.baselines:
        checks.choice("grid baselines", baseline, ("random",))
    for key in ("random_steps", "eval_steps", "eval_trials", "curve_points", "min_visits"):
        checks.integer(f"grid {key}", getattr(grid, key), low=1)
    checks.integer("grid adjust", grid.adjust, low=0)
    checks.choice("grid split_score", grid.split_score, SCORES)
    checks.seed(grid.data_seed, "grid data_seed")
    checks.seed(grid.data_seed + grid.trials - 1, "grid data_seed plus trials")
    if not isinstance(grid.train, dict):
        raise InputError(f"grid [train] must be a table of train settings, got {grid.train!r}")
    known = {f.name for f in fields(TrainConfig)}
    reserved = {"robot", "method", "seed", "steps", "minutes", "out", "model", "freeze_states", "checkpoint_every", "curve_every",
                "task"}  # the paper's comparisons are of forward gaits (another task: bench/learning.py --task)
    bad = sorted(set(grid.train) - (known - reserved))
    if bad:
        raise InputError(f"grid [train] key {bad[0]!r}: not a train setting an experiment may override")
    for method in grid.methods:  # each trial's config as train_trial builds it
        try:
            check_train_config(config_from_table(grid.train, robot=grid.robot, method=method, seed=grid.trials - 1, minutes=grid.minutes,
                                                 model="model.h5", freeze_states=True))
        except InputError as exc:
            raise InputError(f"grid [train]: {in_keys_words(str(exc), grid.train) or exc}") from None


def check_scheduler(address: str) -> None:
    """Fail at once, before anything is written, when no scheduler listens at tcp://HOST:PORT
    (other dask schemes, e.g. inproc:// or tls://, are left to dask)."""
    if not address.startswith("tcp://"):
        return
    host, _, port = address.removeprefix("tcp://").rpartition(":")
    if not host or not port.isdigit() or not 0 < int(port) <= 65535:
        raise InputError(f"--scheduler {address}: give tcp://HOST:PORT")
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=SCHEDULER_CONNECT_TIMEOUT_S).close()
    except OSError as exc:
        raise InputError(f"--scheduler {address}: cannot connect ({exc.strerror or exc})") from None


def expand(grid: Grid) -> list[dict]:
    """Every trial's payload, seed-major (partial results cover every cell early), each holding
    only the settings its kind depends on, so that changing one does not invalidate the others."""
    common = {"robot": grid.robot, "random_steps": grid.random_steps, "data_seed": grid.data_seed,
              "eval_steps": grid.eval_steps, "eval_trials": grid.eval_trials}
    out = []
    for seed in range(grid.trials):
        for n in grid.states:
            for method in grid.methods:
                out.append({"id": f"train-n{n}-{method}-s{seed}", "kind": "train", "seed": seed, "method": method, "states": n,
                            "minutes": grid.minutes, "curve_points": grid.curve_points, "train": dict(grid.train), **common})
        if grid.stages:
            out.append({"id": f"plan-n{grid.stage_states}-s{seed}", "kind": "plan", "seed": seed, "states": grid.stage_states,
                        "stages": list(grid.stages), "adjust": grid.adjust, "split_score": grid.split_score,
                        "min_visits": grid.min_visits, **common})
        for name in grid.baselines:
            out.append({"id": f"{name}-s{seed}", "kind": "random", "seed": seed, **common})
    return out


ProgressFn = Callable[[dict], None]
"""Receives {total, done, running, failed, skipped, event, trial} after every change."""


def _write_json(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomic(path, json.dumps(data, indent=1) + "\n")


def finished_results(folder: Path, payloads: list[dict]) -> dict[str, dict]:
    """The stored results of trials already done, by id; refuses a result of another payload."""
    done = {}
    for payload in payloads:
        path = folder / "trials" / payload["id"] / "result.json"
        if not path.is_file():
            continue
        try:
            stored = json.loads(path.read_text())
        except json.JSONDecodeError:
            continue  # a damaged result is run again
        if stored.get("payload") != payload:
            diff = sorted(k for k in set(payload) | set(stored.get("payload", {})) if payload.get(k) != stored.get("payload", {}).get(k))
            raise InputError(f"{path}: this trial was run with other settings ({', '.join(diff)}): use another --out for another grid")
        done[payload["id"]] = stored
    return done


def _worker_init() -> None:
    """Worker processes write nothing on the client's stdout (it may carry --json): the
    simulator's C-level banner goes to stderr."""
    import os
    import sys

    sys.stdout.flush()
    os.dup2(2, 1)


def _run_local(todo: list[dict], folder: Path, jobs: int, settle: Callable) -> None:
    """At most `jobs` trials in flight in spawned worker processes (pybullet is not fork-safe).
    A worker that dies (a crash in the simulator) fails the trials in flight; a fresh pool runs
    the rest."""
    ctx = multiprocessing.get_context("spawn")
    queue = list(todo)
    while queue:
        with ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_worker_init) as pool:
            pending = {}
            broken = False
            while (queue and not broken) or pending:
                while queue and not broken and len(pending) < jobs:
                    payload = queue[0]
                    try:
                        future = pool.submit(run_trial, payload, str(folder / "trials" / payload["id"] / "run"), str(folder / "cache"))
                    except BrokenProcessPool:
                        broken = True
                        break
                    queue.pop(0)
                    pending[future] = payload
                    settle(payload, None, None, started=True)
                if not pending:
                    break
                done, _ = wait(pending, return_when=FIRST_COMPLETED)
                for future in done:
                    payload = pending.pop(future)
                    broken = broken or isinstance(future.exception(), BrokenProcessPool)
                    _settle_future(future, payload, settle)


def _run_dask(todo: list[dict], scheduler: str, settle: Callable) -> None:
    """Every trial submitted to the cluster; trials run in temporary folders on the workers."""
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install 'modelac[cluster]'") from None
    try:
        client = Client(scheduler, timeout=30)
    except OSError as exc:
        raise InputError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
    try:
        futures = {}
        for payload in todo:
            futures[client.submit(run_trial, payload, None, None, pure=False, key=f"modelac-{payload['id']}-{time.time_ns()}")] = payload
            settle(payload, None, None, started=True)
        for future in as_completed(futures):
            _settle_future(future, futures[future], settle)
    finally:
        client.close()


def _settle_future(future, payload: dict, settle: Callable) -> None:
    try:
        result = future.result()
    except Exception as exc:  # noqa: BLE001 - a failing trial is recorded, the others go on
        settle(payload, None, exc)
    else:
        settle(payload, result, None)


def run_experiment(config: ExperimentConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    """Run every trial of the grid that has no result yet, then aggregate and write the report.
    Returns a summary: counts, ids run / skipped / failed (with errors), the tables and the report path."""
    from modelac_cli.pipeline.experiment.report import write_report

    checks.integer("--jobs", config.jobs, low=1)
    grid = resolve_grid(config)
    if config.scheduler:
        check_scheduler(config.scheduler)
    folder = Path(config.out)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder}: exists and is not a folder")
    if folder.is_dir() and any(folder.iterdir()) and not (folder / "experiment.json").is_file():
        raise InputError(f"{folder}: not empty and not an experiment folder: choose another --out")
    started = time.perf_counter()
    payloads = expand(grid)
    results = finished_results(folder, payloads)
    todo = [p for p in payloads if p["id"] not in results]
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{folder}: cannot create the folder ({exc.strerror or exc})") from None
    _write_json(folder / "experiment.json", {"grid": asdict(grid), "command_line": command_line, "n_trials": len(payloads)})
    state = {"total": len(payloads), "done": len(results), "running": 0, "failed": 0, "skipped": len(results)}
    ran, failed = [], {}

    def report(event: str, trial: str) -> None:
        if on_progress is not None:
            on_progress({**state, "event": event, "trial": trial})

    def settle(payload: dict, result: dict | None, error: BaseException | None, started: bool = False) -> None:
        trial_dir = folder / "trials" / payload["id"]
        if started:
            state["running"] += 1
            report("started", payload["id"])
            return
        state["running"] -= 1
        if error is None:
            (trial_dir / "error.json").unlink(missing_ok=True)
            _write_json(trial_dir / "result.json", result)
            results[payload["id"]] = result
            ran.append(payload["id"])
            state["done"] += 1
            report("finished", payload["id"])
        else:
            message = f"{type(error).__name__}: {error}"
            tb = "".join(traceback.format_exception(error))
            _write_json(trial_dir / "error.json", {"id": payload["id"], "payload": payload, "error": message, "traceback": tb})
            failed[payload["id"]] = message
            state["failed"] += 1
            report("failed", payload["id"])

    report("begin", "")
    if todo:
        if config.scheduler:
            _run_dask(todo, config.scheduler, settle)
        else:
            _run_local(todo, folder, min(config.jobs, len(todo)), settle)
    summary = write_report(folder, grid, [results[p["id"]] for p in payloads if p["id"] in results], failed, command_line)
    return {
        "out": str(folder),
        "grid": grid.name,
        "trials_total": len(payloads),
        "trials_run": len(ran),
        "trials_skipped": state["skipped"],
        "trials_failed": len(failed),
        "ran": ran,
        "failed": failed,
        "wall_time_s": round(time.perf_counter() - started, 3),
        **summary,
    }
