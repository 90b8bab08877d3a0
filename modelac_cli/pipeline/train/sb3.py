"""`modelac train --method ppo|dqn|a2c`: a Stable-Baselines3 learner under the rules of every
other method (issue 11).

Same robot and decision steps (the Gymnasium env, i.e. `collect`'s steps), same budget (the run
stops at `--steps` or once `--minutes` of robot time are used, checked after every step exactly
as `rollout` does), same run folder: config.json, log.h5 (every step, the format of `collect`),
checkpoints/step-NNNNNNN.h5 and snapshot.h5 (modelac snapshots: the representation, the counted
transition model of the run's experience and the SB3 model in group `sb3`, see sb3_policy),
sb3_model.zip (SB3's own file: `PPO.load("sb3_model.zip")`), curve.csv and curve.png. `evaluate`,
`collect --policy`, `experiment` and `plan` read the snapshot like any other.

The representation is only bookkeeping here (the networks see raw observations): `--model` (with
`--freeze-states`) gives the one the other methods share, else points grow from `--init`.
Settings: sb3_policy.sb3_settings, reasons in docs/decisions-sb3.md. Not offered: --resume and
--replay (SB3 keeps optimiser and rollout state that a log cannot rebuild), --init-policy.
"""

from __future__ import annotations

import copy
import json
import time
from dataclasses import asdict, fields
from pathlib import Path

import gymnasium as gym
import numpy as np

from modelac_cli.backends.spec import load_robot
from modelac_cli.core import TransitionModel
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.controllers import StateCache
from modelac_cli.pipeline.pictures.curve import CurveRecorder
from modelac_cli.pipeline.interop.gym_env import ModelacEnv
from modelac_cli.pipeline.representation import new_representation
from modelac_cli.pipeline.rollout import ProgressFn, open_log
from modelac_cli.pipeline.interop.sb3_policy import (DQN_EXPLORATION_FRACTION, NORMALIZE_REWARD, SB3_METHODS, algo_class,
                                             import_sb3, sb3_group, sb3_settings)
from modelac_cli.lab import variants
from modelac_cli.pipeline.train.config import flag_of, given_beyond_preset
from modelac_cli.pipeline.train.run import finish_run, prepare_folder
from modelac_cli.store.atomic import write_text_atomic


class Recorder(gym.Wrapper):
    """Counts every step the SB3 learner takes: budget, learning curve, and the transition model
    of the experience in the run's representation. Rewards pass through unchanged."""

    def __init__(self, env, states: StateCache, counts: TransitionModel, curve: CurveRecorder):
        super().__init__(env)
        self.states, self.counts, self.curve = states, counts, curve
        self.steps = 0
        self.robot_time_s = 0.0
        self._obs = None

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        s, s2 = self.states.state(self._obs), self.states.state(obs)
        self.counts.update(s, int(action), s2, float(reward), info["duration_s"])
        self.curve.add(float(reward), info["duration_s"], self.states.rep.quantizer.n_states)
        self.steps += 1
        self.robot_time_s += info["duration_s"]
        self._obs = obs
        return obs, reward, terminated, truncated, info


class BudgetSchedule:
    """DQN's epsilon as a function of the budget used (robot time, else steps), not of SB3's
    `total_timesteps`, which a robot-time budget leaves unknown."""

    def __init__(self, recorder: Recorder, budget_s: float | None, steps: int, start: float, end: float, fraction: float):
        self.recorder, self.budget_s, self.steps = recorder, budget_s, steps
        self.start, self.end, self.fraction = start, end, fraction

    def used(self) -> float:
        if self.budget_s:
            return self.recorder.robot_time_s / self.budget_s
        return self.recorder.steps / self.steps

    def __call__(self, progress_remaining: float) -> float:
        return self.start + (self.end - self.start) * min(1.0, self.used() / self.fraction)


class SB3Run:
    """One SB3 training run's files and state."""

    def __init__(self, config, spec, folder: Path, command_line: str, inputs: list, states: StateCache, counts: TransitionModel, settings: dict):
        self.config, self.spec, self.folder, self.command_line = config, spec, folder, command_line
        self.inputs, self.states, self.counts, self.settings = inputs, states, counts, settings
        self.curve = CurveRecorder(config.curve_every)
        self.model = None
        self.writer = None

    def save(self, path: Path) -> None:
        groups = {
            "representation": snapshots.representation_group(self.states.rep, self.spec),
            "model": snapshots.model_group(self.counts),
            "sb3": sb3_group(self.model, self.config.method, self.settings),
            # rng_state null: SB3 keeps its own generators (torch, numpy) inside the model; no resume
            "progress": {"step": self.curve.step, "robot_time_s": self.curve.robot_time, "rng_state": "null", "curve": json.dumps(self.curve.rows),
                         "curve_state": json.dumps(self.curve.state())},
        }
        snapshots.save(path, stage="train", spec=self.spec, config=self.config, seed=self.config.seed,
                       command_line=self.command_line, inputs=self.inputs, groups=groups)

    def checkpoint(self) -> None:
        self.writer.flush()  # a checkpoint never runs ahead of the log
        (self.folder / "checkpoints").mkdir(exist_ok=True)
        self.save(self.folder / "checkpoints" / f"step-{self.curve.step:07d}.h5")
        self.curve.write_csv(self.folder / "curve.csv")


def _callback(run: SB3Run, recorder: Recorder, budget_s: float | None, on_progress: ProgressFn | None):
    from stable_baselines3.common.callbacks import BaseCallback

    config = run.config

    class Budget(BaseCallback):
        """After every step: checkpoint, report, and stop at the step or robot-time budget."""

        def _on_step(self) -> bool:
            if recorder.steps % config.checkpoint_every == 0:
                run.checkpoint()
            if on_progress is not None:
                on_progress({"done": recorder.steps, "total": config.steps, "step": recorder.steps, "robot_time_budget_s": budget_s,
                             "robot_time_s": recorder.robot_time_s, "reward_per_s": run.curve.window_speed if run.curve.rows else run.curve.travel / max(run.curve.robot_time, 1e-9),
                             "extra": config.method})
            if recorder.steps >= config.steps:
                return False
            return budget_s is None or recorder.robot_time_s < budget_s

    return Budget()


def _representation(config, spec):
    if config.model:
        snap = snapshots.read(config.model)
        snapshots.robot_of(snap, spec)
        snapshots.require_plain_states(snap, f"--method {config.method}")
        return snapshots.load_representation(snap), [snapshots.input_record(config.model)]
    return new_representation(spec, config.init, config.threshold), []


def check_sb3_config(config, resume: bool) -> None:
    if resume:
        raise InputError(f"--resume is not available for --method {config.method}: SB3 keeps optimiser and rollout state a log cannot rebuild; start a new run")
    if config.init_policy:
        raise InputError(f"--init-policy is for the actor-critic methods; --method {config.method} starts from SB3's initial network")
    given = given_beyond_preset(config, ("speed_reward", "temperature_end", "reset_warmup", "prev_pose_bias"))
    given += [fields(v.settings)[0].name for v in variants() if v.active(config)]
    if given:
        raise InputError(f"{flag_of(given[0])} is an option of modelac's learners; --method {config.method} does not use it")


def train_sb3(config, *, command_line: str = "", on_progress: ProgressFn | None = None, resume: bool = False) -> dict:
    """Train an SB3 learner on a robot (config: a TrainConfig with method in SB3_METHODS)."""
    if config.method not in SB3_METHODS:
        raise InputError(f"--method {config.method!r} is not an SB3 method")
    check_sb3_config(config, resume)
    import_sb3()
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    started = time.perf_counter()
    folder = Path(config.out)
    prepare_folder(folder)
    spec = load_robot(config.robot).with_task(config.task)
    rep, inputs = _representation(config, spec)
    counts = TransitionModel(rep.quantizer.n_states, spec.poses.n_actions, untried=config.untried)
    states = StateCache(rep, grow=not config.freeze_states, on_new_state=counts.grow)
    settings = sb3_settings(config.method, config.gamma)
    run = SB3Run(config, spec, folder, command_line, inputs, states, counts, settings)
    folder.mkdir(exist_ok=True)
    write_text_atomic(folder / "config.json", json.dumps({"config": asdict(config), "command_line": command_line, "sb3": settings,
                                                                        "normalize_reward": NORMALIZE_REWARD}, indent=2) + "\n")
    budget_s = None if config.minutes is None else config.minutes * 60.0
    log_run = {"seed": config.seed, "policy": f"train:{config.method}", "command_line": command_line, "config": asdict(config)}
    with open_log(folder / "log.h5", spec, log_run) as writer:
        run.writer = writer
        env = ModelacEnv(config.robot, port=config.port, gui=config.gui, held_pose=config.held_pose, log=writer)
        try:
            inner = gym.wrappers.TimeLimit(env, config.episode_steps) if config.episode_steps else env
            recorder = Recorder(inner, states, counts, run.curve)
            venv = DummyVecEnv([lambda: recorder])
            if NORMALIZE_REWARD:
                venv = VecNormalize(venv, norm_obs=False, norm_reward=True, gamma=config.gamma)
            run.model = algo_class(config.method)("MlpPolicy", venv, seed=config.seed, device="cpu", verbose=0, **copy.deepcopy(settings))  # A2C edits policy_kwargs
            if config.method == "dqn":
                run.model.exploration_schedule = BudgetSchedule(recorder, budget_s, config.steps, settings["exploration_initial_eps"],
                                                                settings["exploration_final_eps"], DQN_EXPLORATION_FRACTION)
            run.model.learn(total_timesteps=config.steps, callback=_callback(run, recorder, budget_s, on_progress))
        finally:
            env.close()
        run.writer = None
    return _finish(run, started)


def _finish(run: SB3Run, started: float) -> dict:
    run.model.save(run.folder / "sb3_model.zip", exclude=["exploration_schedule"])
    summary = finish_run(run.folder, run.config, run.spec, run.curve, steps=run.curve.step, n_states=run.states.rep.quantizer.n_states,
                         save=run.save, session={"n_steps": run.curve.step}, wall_time_s=time.perf_counter() - started)
    return {**summary, "sb3_model": str(run.folder / "sb3_model.zip")}
