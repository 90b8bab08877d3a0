"""`modelac train`: learn a gait on a robot, one loop from the first step to the snapshot.

Per step: act, execute, log, learn, curve; every `checkpoint_every` steps the log is flushed and a
checkpoint written. Settings: train_config; the learner: learner_setup; the run folder: train_run.

Resume: the newest checkpoint restores learner, representation and random generator; the steps
the log holds after it are replayed through the learner offline (replay.replay_steps); a
deterministic simulator is brought back to the same physical state by re-executing the current
episode's logged actions; then the same loop continues. A resumed crawler run therefore equals an
uninterrupted one.
"""

from __future__ import annotations

import time
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.base import FALLEN, Robot
from modelac_cli.backends.registry import open_robot
from modelac_cli.backends.spec import RobotSpec, load_robot
from modelac_cli.errors import InputError
from modelac_cli.tasks import task_info
from modelac_cli.pipeline.train.learner_setup import resolve_task
from modelac_cli.pipeline.train.replay import replay_steps
from modelac_cli.pipeline.train.run_config import budget_left, extended_config, record_extension
from modelac_cli.pipeline.rollout import ProgressFn, RolloutStats, log_step, next_episode, open_log, start_episode
from modelac_cli.pipeline.interop.sb3_policy import SB3_METHODS
from modelac_cli.pipeline.train.config import (  # noqa: F401  (train's settings, importable from here)
    METHODS,
    PAPER_SETTINGS,
    PRESETS,
    TRAIN_METHODS,
    TrainConfig,
    check_config,
    config_from_dict,
    train_config,
)
from modelac_cli.pipeline.train.run import TrainRun, latest_checkpoint, prepare_folder, read_run_config, write_config
from modelac_cli.store.episode_log import ExperienceLog, read_log


def train(config: TrainConfig, *, command_line: str = "", on_progress: ProgressFn | None = None, resume: bool = False,
          budgets: dict | None = None, started_by: dict | None = None) -> dict:
    """Train on a robot; with resume, continue the run in `config.out` (its stored config wins,
    but for `budgets`: a new `steps` and/or `minutes` budget, see run_config.extended_config).
    Resuming a run that has nothing left to run changes no file.

    started_by (a new run only): the command that made the run's inputs in its folder (`reuse`):
    {"command": name, "files": the names of its files already in the folder, "inputs": input
    records (its logs), "record": what config.json keeps of it}; its inputs are recorded in every
    snapshot before --model's and --init-policy's, its record in config.json under its name."""
    started = time.perf_counter()
    folder = Path(config.out)
    if budgets and "steps" in budgets:
        checks.integer("--steps", budgets["steps"], low=1)
    if budgets and "minutes" in budgets:
        checks.number("--minutes", budgets["minutes"], above=0)
    if resume:
        config = replace(read_run_config(folder), out=config.out, port=config.port, gui=config.gui)
        try:
            check_config(config)
        except InputError as exc:  # the user gave none of these settings: the file holds them
            raise InputError(f"{folder / 'config.json'}: damaged run config ({exc})") from None
    check_config(config)
    spec = load_robot(config.robot, Path(config.poses) if config.poses else None)
    if not resume:  # config.json records the task the run resolved to
        config = replace(config, task=resolve_task(config, spec))
    spec = spec.with_task(config.task)
    if config.method in SB3_METHODS:  # Stable-Baselines3 learners: their own loop (train_sb3)
        from modelac_cli.pipeline.train.sb3 import train_sb3

        return train_sb3(config, command_line=command_line, on_progress=on_progress, resume=resume)
    if resume:
        run, log = _resumed(folder, config, spec, command_line, budgets or {})
        config = run.config
        if not budget_left(config, run.step, run.curve.robot_time) and (folder / "snapshot.h5").is_file():
            return run.summary({"n_steps": 0, "note": "nothing left to run"}, time.perf_counter() - started)
    else:
        prepare_folder(folder, allowed=started_by["files"] if started_by else ())
        run = TrainRun.start(config, spec, command_line=command_line, folder=folder, first_inputs=tuple(started_by["inputs"]) if started_by else ())
        log = None
    if not budget_left(config, run.step, run.curve.robot_time):  # killed before its snapshot was written
        return run.finish({"n_steps": 0, "note": "nothing left to run"}, time.perf_counter() - started)
    # the robot before the folder: one that cannot be reached leaves nothing behind to block a rerun
    robot = open_robot(spec, seed=config.seed, gui=config.gui, port=config.port)
    try:
        folder.mkdir(exist_ok=True)
        if not resume:
            write_config(folder, config, command_line, {started_by["command"]: started_by["record"]} if started_by else None)
        obs = robot.reset(config.seed) if log is None or run.step == 0 else _restore_robot(robot, run, log)
        stats = _learn(run, robot, obs, on_progress, append=resume)
    finally:
        robot.close()
    session = {k: v for k, v in stats.summary().items() if k not in (task_info(spec.task).speed_key, "reward_per_s")}  # the run's own speeds lead the summary
    return run.finish(session, time.perf_counter() - started)


def _learn(run: TrainRun, robot: Robot, obs: np.ndarray, on_progress: ProgressFn | None, *, append: bool) -> RolloutStats:
    """The training loop, from step `run.step` (observing `obs`) to the step or robot-time budget;
    its steps are added to the run's log (`append`: to the steps it holds)."""
    config, ctrl, stats, first = run.config, run.controller, RolloutStats(task=run.spec.task), run.step
    targets = run.spec.poses.targets_u
    budget_s = np.inf if config.minutes is None else config.minutes * 60.0
    log_attrs = {"seed": config.seed, "policy": f"train:{config.method}", "command_line": run.command_line, "config": asdict(config)}
    with open_log(run.folder / "log.h5", run.spec, log_attrs, append=append) as log:
        for step in range(first, config.steps):
            if run.curve.robot_time >= budget_s:
                break
            if config.episode_steps and step > 0 and step % config.episode_steps == 0:
                _, obs = next_episode(robot, ctrl, config.seed, ctrl.episode, config.reset_warmup)
            run.follow_schedule()
            action = ctrl.act(obs, step)
            result = robot.execute(targets[action])
            log_step(log, obs, action, targets[action], result, ctrl.episode)
            ctrl.learn(obs, action, result.reward, result.obs, result.duration_s)
            stats.add(result)
            run.record(result.reward, result.duration_s, ctrl.episode)
            if run.step % config.checkpoint_every == 0:
                log.flush()  # a checkpoint never runs ahead of the log
                run.checkpoint()
            obs = result.obs
            if result.end_reason == FALLEN:  # the episode ends here; the next step starts from a reset
                _, obs = next_episode(robot, ctrl, config.seed, ctrl.episode, config.reset_warmup)
            if on_progress is not None:
                on_progress({"done": run.step, "total": config.steps, "robot_time_s": run.curve.robot_time,
                             "robot_time_budget_s": None if config.minutes is None else budget_s,
                             "reward_per_s": run.curve.window_speed if run.curve.rows else stats.reward_rate, "extra": f"{run.n_states} states"})
    return stats


def _resumed(folder: Path, config: TrainConfig, spec: RobotSpec, command_line: str, budgets: dict) -> tuple[TrainRun, ExperienceLog]:
    """The run in `folder` as it was at its last logged step: the newest checkpoint, then the
    log's steps after it replayed through the learner (checked against the actions logged)."""
    log_path = folder / "log.h5"
    if not log_path.exists():
        raise InputError(f"{folder}: no log.h5 to resume from")
    log = read_log(log_path, obs_dim=spec.obs_dim, n_actions=spec.poses.n_actions)
    checkpoint = latest_checkpoint(folder, log.n_steps)
    if checkpoint is None:
        run = TrainRun.start(config, spec, command_line=command_line, folder=folder)
    else:
        run = TrainRun.restore(checkpoint, config, spec, command_line=command_line, folder=folder)
    replay_steps(run, log.steps, run.step, log.n_steps, check_actions=True)
    if log.n_steps:
        run.episode = run.controller.episode = int(log.steps["episode"][-1])  # the checkpoint may sit on the last logged step
    extended = extended_config(folder, config, log.n_steps, run.curve.robot_time, **budgets)
    if extended != config:
        check_config(extended)
        run.config = extended
        record_extension(folder, run.config, command_line)
    return run, log


def _restore_robot(robot: Robot, run: TrainRun, log: ExperienceLog) -> np.ndarray:
    """Bring the robot to where the log left off. A deterministic simulator re-executes the
    current episode's logged actions from its reset (and must reproduce the logged
    observations); a real robot simply stays where it is. After a logged fall, the next
    episode starts from a reset, as in the loop."""
    steps, seed = log.steps, run.config.seed
    if not getattr(robot, "deterministic", False):
        obs = robot.observe()
    else:
        last_episode = int(steps["episode"][-1])
        first = int(np.argmax(steps["episode"] == last_episode))
        obs = start_episode(robot, seed + last_episode, run.config.reset_warmup) if first > 0 else robot.reset(seed)
        targets = robot.spec.poses.targets_u
        for i in range(first, log.n_steps):
            obs = robot.execute(targets[int(steps["action"][i])]).obs
        if not np.array_equal(obs, steps["next_obs"][-1]):
            raise InputError("the simulator did not reproduce the logged steps: cannot resume this run exactly")
    if int(steps["end_reason"][-1]) == FALLEN:
        run.episode, obs = next_episode(robot, run.controller, seed, run.controller.episode, run.config.reset_warmup)
    return obs
