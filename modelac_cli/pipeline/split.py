"""`modelac split`: refine a snapshot's representation by likelihood-based state splitting
(paper 3.4, Fig. 7's AdjSp1, AdjSp2, ...; DESIGN 1 "Improving the representation").

Reads a snapshot and the experience logs, re-quantises every stored observation against the
snapshot's points (no growth), splits greedily one state per round (`core.refine.greedy_split`),
re-quantises again and counts a fresh model from the logs. Writes a snapshot of stage "split"
with the refined representation, the rebuilt model and group `history` (attribute `rounds`: the
JSON list of round records). Policy and values of the input are not carried over (their state
count no longer fits): run `plan` on the result. A train snapshot whose states carry the previous
pose (train's default, --prev-pose-bias) gives its points; the result's states are plain.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace

import numpy as np

from modelac_cli import checks
from modelac_cli.core import Quantizer, TransitionModel
from modelac_cli.core.refine import DEFAULT_FOLDS, DEFAULT_SMOOTHING, SCORES, greedy_split, heldout_folds
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import concat_steps, model_summary, observation_sequence, read_logs, task_rewards
from modelac_cli.pipeline.relabel import check_relabel
from modelac_cli.tasks import task_of
from modelac_cli.store.outputs import check_outputs


@dataclass(frozen=True)
class SplitConfig:
    """Resolved settings of one `split` run; stored in the snapshot."""

    model: str = "model.h5"
    """Snapshot whose representation is refined (from fit-model, split, plan or train)."""
    logs: tuple[str, ...] = ()
    """Experience logs whose transitions score the splits and fill the rebuilt model."""
    out: str = "model-split.h5"
    """Snapshot to write."""
    splits: int = 1
    """Most rounds of splitting, one state per round; stops early when no split gains."""
    min_visits: int = 30
    """Transitions that must leave each side of a split."""
    score: str = "heldout"
    """heldout (cross-validated likelihood of next states) or bic (penalised likelihood)."""
    seed: int = 0
    """Seed of the 2-means restarts."""
    restarts: int = 3
    """2-means starts per state: the farthest-point pair, then restarts - 1 random pairs."""
    folds: int = DEFAULT_FOLDS
    """Folds of the heldout score (alternate episodes when there are enough, else every k-th step)."""
    smoothing: float = DEFAULT_SMOOTHING
    """Additive smoothing (pseudo-count per next state) of the held-out likelihood."""
    min_gain: float = 0.0
    """A split is accepted only when its score gain exceeds this many nats."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""


def check_config(config: SplitConfig) -> None:
    checks.integer("--splits", config.splits, low=0)
    checks.integer("--min-visits", config.min_visits, low=1)
    checks.choice("--score", config.score, SCORES)
    checks.integer("--restarts", config.restarts, low=1)
    checks.integer("--folds", config.folds, low=2)
    checks.number("--smoothing", config.smoothing, above=0)
    checks.number("--min-gain", config.min_gain, low=0)
    checks.seed(config.seed)


def model_rule(snap) -> dict:
    """The untried-pair rule of a snapshot's model, as TransitionModel keywords."""
    m = snapshots.load_model(snap)
    return {"untried": m.untried, "optimistic_reward": m.optimistic_reward, "prior_count": m.prior_count}


def split(config: SplitConfig, *, command_line: str = "", on_progress=None) -> dict:
    """Split the snapshot's states on the logs' data and write the refined snapshot."""
    check_config(config)
    out = check_outputs({"--out": config.out}, force=config.force, inputs=(config.model, *config.logs))["--out"]
    started = time.perf_counter()
    snap = snapshots.read(config.model)
    spec = snapshots.robot_of(snap)
    spec, logs = read_logs(config.logs, spec)
    for log in logs:
        if log.attrs.get("robot") != spec.name:
            raise InputError(f"{log.path}: log is of robot {log.attrs.get('robot')!r}, the snapshot of {spec.name!r}")
    task = task_of(snap.attrs)  # the split model's rewards are for the snapshot's task: logs of another are relabelled
    spec = spec.with_task(task)
    for log in logs:
        check_relabel(log.path, log.attrs, log.steps, task)
    steps = concat_steps(logs)
    if len(steps["action"]) == 0:
        raise InputError("the logs hold no steps")
    steps["reward"] = task_rewards(logs, spec, task)
    rep = snapshots.load_representation(snap)
    if rep.quantizer.n_states == 0:
        raise InputError(f"{config.model}: snapshot has no states to split")
    rule = model_rule(snap)

    Z, i_obs, i_next = observation_sequence(steps["obs"], steps["next_obs"])
    action = steps["action"].astype(np.int64)
    if config.folds > len(action):
        raise InputError(f"--folds {config.folds}: the logs hold only {len(action)} transitions")
    folds = heldout_folds(len(action), config.folds, episode=steps["episode"])
    rng = np.random.default_rng(config.seed)

    def report(record):
        if on_progress is not None:
            on_progress({"done": int(record["round"]), "total": config.splits, "extra": f"{record['n_states']} states"})

    result = greedy_split(
        rep.quantizer.points, rep.scaled(Z), i_obs, i_next, action, spec.poses.n_actions,
        splits=config.splits, score=config.score, folds=folds, min_visits=config.min_visits,
        smoothing=config.smoothing, rng=rng, restarts=config.restarts, min_gain=config.min_gain, on_round=report,
    )
    # the split snapshot's states are the new points alone (a train snapshot's previous pose is not
    # kept: train --prev-pose-bias on it starts its counts empty, as on any plain --model)
    new_rep = replace(rep, quantizer=Quantizer(result.points, rep.quantizer.threshold), prev_pose=False)
    s, s2 = result.labels[i_obs], result.labels[i_next]
    model = TransitionModel(new_rep.quantizer.n_states, spec.poses.n_actions, **rule)
    model.add_batch(s, action, s2, steps["reward"], steps["duration_s"])

    n_before = rep.quantizer.n_states
    history = {
        "rounds": json.dumps(result.rounds),
        "score": config.score,
        "splits_asked": config.splits,
        "splits_done": len(result.rounds) - 1,
        "n_states_before": n_before,
    }
    snapshots.save(
        out,
        stage="split",
        spec=spec,
        config=config,
        seed=config.seed,
        command_line=command_line,
        inputs=[snapshots.input_record(config.model), *(snapshots.input_record(p) for p in config.logs)],
        groups={
            "representation": snapshots.representation_group(new_rep, spec),
            "model": snapshots.model_group(model),
            "history": history,
        },
    )
    summary = model_summary(new_rep, model, s, action, s2)
    return {
        "out": str(out),
        "robot": spec.name,
        "score": config.score,
        "n_states_before": n_before,
        "splits_asked": config.splits,
        "splits_done": len(result.rounds) - 1,
        **summary,
        "rounds": result.rounds,
        "wall_time_s": round(time.perf_counter() - started, 3),
    }
