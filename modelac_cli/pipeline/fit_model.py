"""`modelac fit-model`: quantise stored experience into states and count a transition model."""

from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.spec import RobotSpec, load_robot_of
from modelac_cli.core import Quantizer, TransitionModel, UNTRIED_RULES, count_points, find_threshold
from modelac_cli.core.refine import adjust_points
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.relabel import RELABEL_KEYS, check_relabel, rewards_for
from modelac_cli.pipeline.representation import Representation, new_representation
from modelac_cli.store.episode_log import ExperienceLog, read_log
from modelac_cli.store.outputs import check_outputs
from modelac_cli.tasks import check_task, task_of

DEFAULT_THRESHOLD = 2.0
"""The paper's distance threshold for generating a new state."""


NO_EXACT_STATES = "no threshold gives exactly"
"""How fit-model's refusal of --states N begins where no threshold gives exactly N states on the
data (the count jumps past N as the threshold moves, or the data hold fewer observations)."""


def no_exact_states(error: InputError) -> bool:
    """Whether `error` is that refusal: callers that can use other data or another count retry on
    it alone, not on every refused input."""
    return str(error).startswith(NO_EXACT_STATES)


@dataclass(frozen=True)
class FitConfig:
    """Resolved settings of one `fit-model` run; stored in the snapshot."""

    logs: tuple[str, ...] = ()
    """Experience logs, quantised in the order given."""
    out: str = "model.h5"
    """Snapshot to write."""
    threshold: float | None = None
    """Distance above which a new state is created (default 2.0 unless `states` is given)."""
    states: int | None = None
    """Wanted number of states: the threshold is searched so that exactly this many arise."""
    init: str = "poses"
    """Initial points: poses (the action poses), none, or a TOML file of points."""
    untried: str = "optimistic"
    """Rule for untried state-action pairs: optimistic, self-loop or prior."""
    adjust: int = 0
    """Rounds of moving every point to the centre of gravity of its observations."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""
    prev_pose: bool = False
    """States are the points times the pose commanded last (as train --prev-pose counts them):
    state s * (A + 1) + p, p the previous step's action in the episode, A at its first step."""
    task: str | None = None
    """Task the model's rewards are for (modelac_cli/tasks.py); None: the task the logs were paid
    for. Logs of another task are relabelled from their logged body poses (pipeline/relabel.py)."""


STEP_KEYS = ("obs", "next_obs", "action", "reward", "duration_s", "episode")
"""The step fields a model is fitted from."""


def read_logs(paths, spec: RobotSpec | None = None, fields=None) -> tuple[RobotSpec, list[ExperienceLog]]:
    """Read logs that share one robot and pose set; return the robot's spec and the logs.
    fields: read only these step fields (default all)."""
    if not paths:
        raise InputError("give at least one experience log")
    logs = [read_log(p, fields=fields) for p in paths]
    first = logs[0]
    for log in logs[1:]:
        for key in ("robot", "poses"):
            if log.attrs.get(key) != first.attrs.get(key):
                raise InputError(f"{log.path}: {key} {log.attrs.get(key)!r} differs from {first.path}'s {first.attrs.get(key)!r}")
    spec = spec or load_robot_of(first.attrs)
    if ",".join(spec.poses.patterns()) != first.attrs.get("poses"):
        raise InputError(f"{first.path}: the log's poses differ from robot {spec.name!r}'s pose set")
    for log in logs:
        if int(log.attrs["obs_dim"]) != spec.obs_dim:
            raise InputError(f"{log.path}: observations have {log.attrs['obs_dim']} dimensions, robot {spec.name!r} has {spec.obs_dim}")
    return spec, logs


def logs_task(logs: list[ExperienceLog], asked: str | None) -> str:
    """The task a model of these logs is for: `asked` (checked; logs of another task must allow
    relabelling, pipeline/relabel.check_relabel), else the one task the logs were paid for."""
    if asked is not None:
        check_task(asked)
        for log in logs:
            check_relabel(log.path, log.attrs, log.steps, asked)
        return asked
    own = sorted({task_of(log.attrs) for log in logs})
    if len(own) > 1:
        raise InputError(f"the logs were paid for different tasks ({', '.join(own)}): give --task, the one to score them all for")
    return own[0]


def relabelled(logs: list[ExperienceLog], task: str) -> list[str]:
    """The logs whose rewards were scored anew for `task`."""
    return [str(log.path) for log in logs if task_of(log.attrs) != task]


def task_rewards(logs: list[ExperienceLog], spec: RobotSpec, task: str) -> np.ndarray:
    """(N,) the logs' rewards for `task`, in concat_steps' order: each log's own, or relabelled."""
    parts = [rewards_for(log.path, log.attrs, log.steps, spec, task) for log in logs]
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def concat_steps(logs: list[ExperienceLog], keys=STEP_KEYS) -> dict:
    """One step table over several logs; episode ids are made distinct across logs. A single
    log's arrays are used as they are (not copied)."""
    out = {k: logs[0].steps[k] if len(logs) == 1 else np.concatenate([log.steps[k] for log in logs]) for k in keys if k != "episode"}
    if "episode" in keys:
        episodes, offset = [], 0
        for log in logs:
            ep = log.steps["episode"].astype(np.int64) + offset
            episodes.append(ep)
            offset = int(ep.max()) + 1 if len(ep) else offset
        out["episode"] = np.concatenate(episodes)
    return out


def observation_sequence(obs: np.ndarray, next_obs: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The observations in the order a learner meets them, without repeats: obs_t is left out
    where it equals next_obs_{t-1} (the same moment). Returns (Z_raw (M, D), i_obs (N,),
    i_next (N,)) with obs == Z_raw[i_obs] and next_obs == Z_raw[i_next]. Quantising Z_raw in order
    gives exactly the states of quantising every obs_t, next_obs_t in turn."""
    n = len(obs)
    fresh = np.ones(n, dtype=bool)
    if n > 1:
        fresh[1:] = np.any(obs[1:] != next_obs[:-1], axis=1)
    # position of each row in the interleaved sequence: fresh obs rows take a slot, every next_obs one
    slots = fresh.astype(np.int64) + 1
    ends = np.cumsum(slots)
    i_next = ends - 1
    i_obs = np.where(fresh, ends - 2, np.r_[-1, i_next[:-1]])
    Z = np.empty((int(ends[-1]) if n else 0, obs.shape[1]))
    Z[i_next] = next_obs
    Z[i_obs[fresh]] = obs[fresh]
    return Z, i_obs, i_next


def quantise_steps(rep: Representation, obs: np.ndarray, next_obs: np.ndarray, *, grow: bool = True) -> tuple[np.ndarray, np.ndarray]:
    Z, i_obs, i_next = observation_sequence(obs, next_obs)
    idx = rep.quantizer.assign_many(rep.scaled(Z), grow=grow)
    return idx[i_obs], idx[i_next]


def build_model(n_states: int, n_actions: int, s, a, s2, r, dur, untried: str) -> TransitionModel:
    model = TransitionModel(n_states, n_actions, untried=untried)
    model.add_batch(s, a, s2, r, dur)
    return model


def adjust_representation(rep: Representation, steps: dict, rounds: int) -> Representation:
    """Adj (paper 3.4): `rounds` rounds of moving every point to the centre of gravity of the
    scaled observations nearest to it (each moment once, no growth); the threshold is kept."""
    Z, _, _ = observation_sequence(steps["obs"], steps["next_obs"])
    points, _ = adjust_points(rep.quantizer.points, rep.scaled(Z), rounds=rounds)
    return replace(rep, quantizer=Quantizer(points, rep.quantizer.threshold))


def fit(config: FitConfig, spec: RobotSpec, steps: dict) -> tuple[Representation, TransitionModel, np.ndarray, np.ndarray]:
    """Representation and model from a step table (pure of files)."""
    rep = new_representation(spec, config.init, DEFAULT_THRESHOLD)
    threshold = config.threshold
    # the observation sequence is built and scaled once, for the threshold search and the states
    Z, i_obs, i_next = observation_sequence(steps["obs"], steps["next_obs"])
    Zs = rep.scaled(Z)
    del Z
    if config.states is not None:
        init = rep.quantizer.points
        if config.states > len(init) + len(Zs):  # every observation a state is the most there can be
            raise InputError(f"{NO_EXACT_STATES} {config.states} states on this data: it holds {len(Zs)} observations")
        threshold = find_threshold(Zs, config.states, init_points=init if len(init) else None)
        init = init if len(init) else None
        got = count_points(Zs, threshold, init_points=init, limit=config.states)  # stops early when far off
        if got != config.states:
            closest = got if got <= config.states else f"more than {config.states}"
            raise InputError(
                f"{NO_EXACT_STATES} {config.states} states on this data (closest: {closest} at threshold {threshold:.4g})"
            )
    rep.quantizer.threshold = float(DEFAULT_THRESHOLD if threshold is None else threshold)
    idx = rep.quantizer.assign_many(Zs)
    s, s2 = idx[i_obs], idx[i_next]
    del Zs, idx
    if config.adjust > 0:
        rep = adjust_representation(rep, steps, config.adjust)
        s, s2 = quantise_steps(rep, steps["obs"], steps["next_obs"], grow=False)
    n_states = rep.quantizer.n_states
    if config.prev_pose:
        s, s2 = prev_pose_states(s, s2, steps["action"], steps["episode"], spec.poses.n_actions)
        n_states *= spec.poses.n_actions + 1
        rep = replace(rep, prev_pose=True)
    model = build_model(n_states, spec.poses.n_actions, s, steps["action"], s2, steps["reward"], steps["duration_s"], config.untried)
    return rep, model, s, s2


def prev_pose_states(s, s2, action, episode, n_actions: int) -> tuple[np.ndarray, np.ndarray]:
    """Point states (N,) of each step and its next observation -> states with the previous pose,
    as a train --prev-pose learner meets them: x = s (A + 1) + p, p the action of the step before
    in the same episode (A at an episode's first step); the next state carries this step's action."""
    action = np.asarray(action, dtype=np.int64)
    episode = np.asarray(episode)
    prev = np.full(len(action), n_actions, dtype=np.int64)
    if len(action) > 1:
        same = episode[1:] == episode[:-1]
        prev[1:] = np.where(same, action[:-1], n_actions)
    P = n_actions + 1
    return np.asarray(s, dtype=np.int64) * P + prev, np.asarray(s2, dtype=np.int64) * P + action


def check_config(config: FitConfig) -> None:
    if config.threshold is not None and config.states is not None:
        raise InputError("give --threshold or --states, not both")
    if config.threshold is not None:
        checks.number("--threshold", config.threshold, above=0)
    if config.states is not None:
        checks.integer("--states", config.states, low=1)
    checks.choice("--untried", config.untried, UNTRIED_RULES)
    checks.integer("--adjust", config.adjust, low=0)
    if config.init not in ("poses", "none") and not Path(config.init).is_file():
        raise InputError(f"--init {config.init}: give poses, none, or an existing points file")


def model_summary(rep: Representation, model: TransitionModel, s, a, s2) -> dict:
    visits = np.bincount(s, minlength=model.n_states)
    ll = model.log_likelihood(s, a, s2) if len(s) else 0.0
    return {
        "n_states": model.n_states,
        "n_points": rep.quantizer.n_states,
        "n_actions": model.n_actions,
        "threshold": rep.quantizer.threshold,
        "n_transitions": int(len(s)),
        "visits": visits.tolist(),
        "tried_pairs": int((model.visits() > 0).sum()),
        "log_likelihood_per_transition": float(ll / len(s)) if len(s) else 0.0,
    }


def fit_model(config: FitConfig, *, command_line: str = "") -> dict:
    check_config(config)
    points_file = () if config.init in ("poses", "none") else (config.init,)
    out = check_outputs({"--out": config.out}, force=config.force, inputs=(*config.logs, *points_file))["--out"]
    started = time.perf_counter()
    spec, logs = read_logs(config.logs, fields=STEP_KEYS + RELABEL_KEYS if config.task else STEP_KEYS)
    task = logs_task(logs, config.task)
    spec = spec.with_task(task)
    steps = concat_steps(logs)
    if len(steps["action"]) == 0:
        raise InputError("the logs hold no steps")
    steps["reward"] = task_rewards(logs, spec, task)
    rep, model, s, s2 = fit(config, spec, steps)
    summary = model_summary(rep, model, s, steps["action"], s2)
    snapshots.save(
        out,
        stage="fit-model",
        spec=spec,
        config=config,
        seed=-1,
        command_line=command_line,
        inputs=[snapshots.input_record(p) for p in config.logs],
        groups={"representation": snapshots.representation_group(rep, spec), "model": snapshots.model_group(model)},
    )
    return {"out": str(out), "robot": spec.name, "task": task, "relabelled": relabelled(logs, task), "n_steps": int(len(s)), **summary, "wall_time_s": round(time.perf_counter() - started, 3)}
