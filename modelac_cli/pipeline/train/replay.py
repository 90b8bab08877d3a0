"""`modelac train --replay`: a learner's updates along a stored log, offline; and the replay of a
log's tail that brings a resumed run back to where it was killed."""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

from modelac_cli.backends.spec import load_robot_of
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.relabel import check_relabel, rewards_for
from modelac_cli.pipeline.rollout import ProgressFn
from modelac_cli.pipeline.interop.sb3_policy import SB3_METHODS
from modelac_cli.pipeline.train.config import TrainConfig, check_config, config_from_dict, with_options
from modelac_cli.pipeline.train.run import TrainRun, prepare_folder, write_config
from modelac_cli.store.episode_log import read_log
from modelac_cli.tasks import task_of

REPLAY_REPORTS = 100
"""Progress reports over one replay."""


def replay_steps(run: TrainRun, steps: dict, start: int, stop: int, *, check_actions: bool) -> None:
    """Feed logged steps [start, stop) through the learner: the log's actions and observations
    stand in for the robot. The learner still draws its own action each step, so its random
    generator advances exactly as it did online; with check_actions, a draw that differs from
    the logged action means log and learner disagree."""
    ctrl = run.controller
    for i in range(start, stop):
        episode = int(steps["episode"][i])
        if i > 0 and episode != int(steps["episode"][i - 1]):
            ctrl.end_episode()
        obs, logged = steps["obs"][i], int(steps["action"][i])
        run.follow_schedule()
        drawn = ctrl.act(obs, i)
        if check_actions and drawn != logged:
            raise InputError(f"step {i}: the learner draws action {drawn}, the log holds {logged}: the log was not made by this run's config and seed")
        reward, duration_s = float(steps["reward"][i]), float(steps["duration_s"][i])
        ctrl.learn(obs, logged, reward, steps["next_obs"][i], duration_s)
        run.record(reward, duration_s, episode)


@dataclass(frozen=True)
class ReplayConfig:
    """Settings of `train --replay`: the learner's settings plus the log to replay."""

    log: str = "log.h5"
    """Experience log whose actions and observations stand in for the robot."""
    train: TrainConfig = TrainConfig()
    """The learner's settings (method, seed, model, ...); robot and budget come from the log."""


def replay_config(log_path: str, overrides: dict) -> ReplayConfig:
    """A training log replays by default with the config it was trained with; `overrides` (the
    options given on the command line) change any of it, e.g. another method."""
    log = read_log(log_path)
    base = TrainConfig()
    if str(log.attrs.get("policy", "")).startswith("train:"):
        base = config_from_dict(json.loads(log.attrs.get("config", "{}")))
    train = with_options(base, overrides, asked=overrides)
    # the task the replayed rewards are for: --task (the log relabelled from its body poses), else the log's own
    return ReplayConfig(log=str(log_path), train=replace(train, task=overrides.get("task") or task_of(log.attrs)))


def replay(config: ReplayConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    """Re-run a learner's updates along a stored log, offline. With the method and seed the log
    was trained with, the snapshot equals the one the run wrote."""
    started = time.perf_counter()
    tcfg = config.train
    check_config(replace(tcfg, steps=max(tcfg.steps, 1)))
    if tcfg.method in SB3_METHODS:
        raise InputError(f"--replay is for modelac's own learners; --method {tcfg.method} cannot be rebuilt from a log")
    folder = Path(tcfg.out)
    prepare_folder(folder)
    log = read_log(config.log)
    if log.n_steps == 0:
        raise InputError(f"{config.log}: the log holds no steps to replay")
    task = tcfg.task or task_of(log.attrs)
    check_relabel(log.path, log.attrs, log.steps, task)
    spec = load_robot_of(log.attrs).with_task(task)
    steps = {**log.steps, "reward": rewards_for(log.path, log.attrs, log.steps, spec, task)}
    if ",".join(spec.poses.patterns()) != log.attrs.get("poses") or int(log.attrs["obs_dim"]) != spec.obs_dim:
        raise InputError(f"{config.log}: the log's poses or dimensions differ from robot {spec.name!r}")
    run = TrainRun.start(tcfg, spec, command_line=command_line, folder=folder, first_inputs=(snapshots.input_record(config.log),))
    same_run = str(log.attrs.get("policy", "")) == f"train:{tcfg.method}" and int(log.attrs.get("seed", -1)) == tcfg.seed
    n = log.n_steps
    chunk = max(1, n // REPLAY_REPORTS)
    for start in range(0, n, chunk):
        replay_steps(run, steps, start, min(n, start + chunk), check_actions=same_run)
        if on_progress is not None:
            on_progress({"done": min(n, start + chunk), "total": n, "robot_time_s": run.curve.robot_time, "reward_per_s": run.curve.window_speed,
                         "extra": f"{run.n_states} states"})
    folder.mkdir(exist_ok=True)
    write_config(folder, tcfg, command_line)
    summary = run.finish({"n_steps": n, "replayed": str(config.log)}, time.perf_counter() - started)
    return {**summary, "replayed_log": str(config.log), "same_run": same_run, "relabelled": task != task_of(log.attrs)}
