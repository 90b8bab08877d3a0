"""One trial of `modelac experiment`: a pure function of its payload (a JSON-able dict) that runs
in a worker process (local pool or dask worker), writes its run folder under a work folder and
returns its numbers, so the client needs no shared filesystem with the workers.

Trial kinds (`payload["kind"]`):
- `train`: random data set -> shared representation of `states` states (fit-model --states N) ->
  `train --method M --model REP --freeze-states --minutes B` -> the checkpoint nearest to each
  1/`curve_points` of the budget, and the final snapshot, evaluated on fresh robots.
- `plan`: the paper's figure 7: the same random data set -> `states` states, Adj, AdjSp1..K
  (one split per round, each from the last) -> plan -> the greedy policy evaluated.
- `random`: the uniform random policy evaluated (a floor for every table).

The random data set of trial seed k is `collect --policy random --steps random_steps --seed
data_seed + k` (or the next one, see `shared_representation`): every method and every stage of
seed k with one state count starts from the same data, hence from the same representation.
Same payload, same numbers.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path

from modelac_cli.tasks import FORWARD  # the paper's comparisons are of forward gaits, whatever robot.toml pays for
from modelac_cli.errors import InputError
from modelac_cli.store.atomic import AtomicFile

RANDOM_STEPS_PER_MIN = 1250
"""Decision steps a crawler takes per minute of robot time under random poses (3000 steps take
about 143 s); sizes the checkpoint interval so a budget holds ~10 checkpoints per curve point."""

DATA_ATTEMPTS = 5
"""Random data sets tried per trial seed until one yields exactly the wanted number of states."""

DATA_SEED_STRIDE = 10_000
"""Attempt j of trial seed k collects with seed data_seed + k + j * DATA_SEED_STRIDE."""

TRAIN_EVAL_SEED = 10_000
"""Evaluations of train and random trials of seed k use seeds TRAIN_EVAL_SEED + EVAL_SEED_STRIDE * k
onwards (one per evaluation trial): apart from the seeds the data and the learner draw from."""
STAGES_EVAL_SEED = 20_000
"""The same for the plans of a stages trial."""
EVAL_SEED_STRIDE = 100
"""Seeds between the evaluations of two trial seeds: room for that many evaluation trials."""
SPLIT_SEED_STRIDE = 100
"""A stages trial of seed k splits round r with seed SPLIT_SEED_STRIDE * k + r."""


def eval_seed(base: int, trial_seed: int) -> int:
    """The first evaluation seed of trial seed `trial_seed` (base: TRAIN_EVAL_SEED or STAGES_EVAL_SEED)."""
    return base + EVAL_SEED_STRIDE * trial_seed


def random_data(payload: dict, seed: int, folder: Path, cache: Path | None) -> Path:
    """A random data set of `random_steps` steps collected with `seed`; built once per (robot,
    steps, seed) when `cache` is given. Written under a temporary name and renamed, so concurrent
    trials never see half a file."""
    from modelac_cli.pipeline.collect import CollectConfig, collect

    name = f"random-{payload['robot']}-{payload['random_steps']}-s{seed}.h5"
    target = (cache or folder) / name
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    with AtomicFile(target) as tmp:
        collect(CollectConfig(robot=payload["robot"], policy="random", steps=payload["random_steps"], seed=seed, out=str(tmp), task=FORWARD))
    return target


def fit_representation(log: Path, states: int, out: Path, adjust: int = 0) -> Path:
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model

    fit_model(FitConfig(logs=(str(log),), out=str(out), states=states, adjust=adjust))
    return out


def shared_representation(payload: dict, states: int, out: Path, folder: Path, cache: Path | None) -> tuple[Path, Path, int]:
    """The representation every method of this trial seed shares: `fit-model --states N` on the
    seed's random data set. Some data sets hold no threshold that gives exactly N states (the
    count jumps from N-1 to N+1); then the next data set of the seed is tried, up to
    DATA_ATTEMPTS. Returns (snapshot, log, data seed used)."""
    from modelac_cli.pipeline.fit_model import no_exact_states

    first = payload["data_seed"] + payload["seed"]
    for attempt in range(DATA_ATTEMPTS):
        seed = first + attempt * DATA_SEED_STRIDE
        log = random_data(payload, seed, folder, cache)
        try:
            return fit_representation(log, states, out), log, seed
        except InputError as exc:
            if not no_exact_states(exc) or attempt == DATA_ATTEMPTS - 1:
                raise


def evaluate_snapshot(snapshot: str, payload: dict, seed: int, greedy: bool | None) -> dict:
    """Mean, min and max forward speed (mm/s) of a policy over the evaluation trials."""
    from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate

    ev = evaluate(EvaluateConfig(snapshot=snapshot, robot=payload["robot"], steps=payload["eval_steps"],
                                 trials=payload["eval_trials"], seed=seed, greedy=greedy, task=FORWARD))
    return {"speed_mm_s": ev["forward_speed_mm_s"], "min_mm_s": ev["min"], "max_mm_s": ev["max"], "greedy": ev["greedy"]}


def checkpoint_interval(minutes: float, curve_points: int) -> int:
    """Decision steps between checkpoints: ~10 checkpoints per curve point at random-pose pace."""
    return max(1, round(minutes * RANDOM_STEPS_PER_MIN / (10 * curve_points)))


def curve_checkpoints(rows: list[dict], budget_s: float, points: int) -> list[tuple[float, int]]:
    """For each mark k/points of the budget (k = 1..points-1) the checkpointed step whose robot
    time is nearest to it: [(fraction, step)]. rows: the run's curve rows, one per checkpoint."""
    marks = []
    for k in range(1, points):
        target = budget_s * k / points
        if rows:
            best = min(rows, key=lambda r: abs(r["robot_time_s"] - target))
            marks.append((k / points, int(best["step"])))
    return marks


def train_trial(payload: dict, folder: Path, cache: Path | None) -> dict:
    from modelac_cli.pipeline.pictures.curve import read_curve
    from modelac_cli.pipeline.train.loop import train
    from modelac_cli.pipeline.train.config import config_from_table

    model, _, data_seed = shared_representation(payload, payload["states"], folder / "representation.h5", folder, cache)
    every = checkpoint_interval(payload["minutes"], payload["curve_points"])
    run = folder / "train"
    config = config_from_table(payload.get("train", {}), robot=payload["robot"], method=payload["method"],
                               seed=payload["seed"], steps=10**8, minutes=payload["minutes"], out=str(run), model=str(model),
                               freeze_states=True, checkpoint_every=every, curve_every=every, task=FORWARD)
    summary = train(config)
    rows = read_curve(run / "curve.csv")
    first_eval = eval_seed(TRAIN_EVAL_SEED, payload["seed"])
    curve = []
    for fraction, step in curve_checkpoints(rows, payload["minutes"] * 60.0, payload["curve_points"]):
        row = next(r for r in rows if int(r["step"]) == step)
        ev = evaluate_snapshot(str(run / "checkpoints" / f"step-{step:07d}.h5"), payload, first_eval, None)
        curve.append({"fraction": fraction, "step": step, "robot_time_s": row["robot_time_s"], **ev})
    final = evaluate_snapshot(str(run / "snapshot.h5"), payload, first_eval, None)
    curve.append({"fraction": 1.0, "step": summary["steps"], "robot_time_s": summary["robot_time_s"], **final})
    greedy = final if final["greedy"] else evaluate_snapshot(str(run / "snapshot.h5"), payload, first_eval, True)
    kept = {f"step-{p['step']:07d}.h5" for p in curve}
    for path in (run / "checkpoints").glob("step-*.h5"):
        if path.name not in kept:
            path.unlink()  # only the evaluated checkpoints stay: ~60 per run would be most of the folder
    return {
        "data_seed": data_seed,
        "final": final,
        "final_greedy": greedy,
        "curve": curve,
        "train": {"steps": summary["steps"], "robot_time_s": summary["robot_time_s"], "n_states": summary["n_states"],
                  "reward_per_s": summary["train_reward_per_s"], "reward_per_s_last_window": summary["train_reward_per_s_last_window"],
                  "forward_speed_mm_s": summary["train_forward_speed_mm_s"]},
        "train_curve": [{k: r[k] for k in ("step", "robot_time_s", "reward_per_s_window")} for r in rows],
    }


def stage_chain(stages: list[str]) -> int:
    """The number of split rounds the stages need (AdjSpK -> K)."""
    rounds = 0
    for name in stages:
        if name.startswith("AdjSp"):
            try:
                rounds = max(rounds, int(name[len("AdjSp"):]))
            except ValueError:
                raise InputError(f"stage {name!r}: give AdjSp followed by the number of splits") from None
        elif name not in ("base", "Adj"):
            raise InputError(f"stage {name!r}: use base, Adj or AdjSp1, AdjSp2, ...")
    return rounds


def plan_trial(payload: dict, folder: Path, cache: Path | None) -> dict:
    from modelac_cli.pipeline.plan import PlanConfig, plan
    from modelac_cli.pipeline.split import SplitConfig, split

    stages = list(payload["stages"])
    rounds = stage_chain(stages)
    base, log, data_seed = shared_representation(payload, payload["states"], folder / "base.h5", folder, cache)
    models = {"base": base}
    models["Adj"] = fit_representation(log, payload["states"], folder / "adj.h5", adjust=payload["adjust"])
    splits_done = {}
    previous = models["Adj"]
    for k in range(1, rounds + 1):
        out = folder / f"adjsp{k}.h5"
        s = split(SplitConfig(model=str(previous), logs=(str(log),), out=str(out), splits=1, score=payload["split_score"],
                              min_visits=payload["min_visits"], seed=SPLIT_SEED_STRIDE * payload["seed"] + k))
        models[f"AdjSp{k}"], previous = out, out
        splits_done[f"AdjSp{k}"] = s["splits_done"]
    first_eval = eval_seed(STAGES_EVAL_SEED, payload["seed"])
    out_stages = {}
    for name in stages:
        planned = folder / f"plan-{name}.h5"
        p = plan(PlanConfig(model=str(models[name]), out=str(planned)))
        ev = evaluate_snapshot(str(planned), payload, first_eval, True)
        out_stages[name] = {"n_states": p["n_states"], "split_accepted": splits_done.get(name), "model_speed_mm_s": p["model_speed_mm_s"], **ev}
    return {"data_seed": data_seed, "stages": out_stages}


def random_trial(payload: dict, folder: Path, cache: Path | None) -> dict:
    return {"final": evaluate_snapshot("random", payload, eval_seed(TRAIN_EVAL_SEED, payload["seed"]), False)}


KINDS = {"train": train_trial, "plan": plan_trial, "random": random_trial}


def run_trial(payload: dict, work_dir: str | None = None, cache_dir: str | None = None) -> dict:
    """Run one trial and return {"id", "payload", "result", "wall_s"}. work_dir: the trial's run
    folder (emptied first; kept afterwards); None: a temporary folder, removed afterwards.
    cache_dir: where random data sets are shared between trials of one machine (optional).
    Raises whatever the trial raises; the client records it."""
    started = time.perf_counter()
    kind = KINDS.get(payload.get("kind"))
    if kind is None:
        raise InputError(f"unknown trial kind {payload.get('kind')!r}")
    cache = Path(cache_dir) if cache_dir else None
    if work_dir is None:
        with tempfile.TemporaryDirectory(prefix="modelac-trial-") as tmp:
            result = kind(payload, Path(tmp), cache)
    else:
        folder = Path(work_dir)
        if folder.exists():
            shutil.rmtree(folder)
        folder.mkdir(parents=True)
        result = kind(payload, folder, cache)
    return {"id": payload["id"], "payload": payload, "result": result, "wall_s": round(time.perf_counter() - started, 3)}
