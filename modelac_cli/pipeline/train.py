"""`modelac train`: learn a gait on a robot, or replay a stored log through a learner offline.

Run folder (DESIGN 3): config.json (resolved config and command line), log.h5 (the training log,
the same format as `collect`), checkpoints/step-NNNNNNN.h5 (snapshots with the learner state and
the random generator), snapshot.h5 (the final one), curve.csv and curve.png (learning curve).

Resume: the newest checkpoint restores learner, representation and random generator; the steps
the log holds after it are replayed through the learner offline; a deterministic simulator is
brought back to the same physical state by re-executing the current episode's logged actions; then
training continues. A resumed crawler run therefore equals an uninterrupted one.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.base import FALLEN, open_robot
from modelac_cli.backends.spec import RobotSpec, load_robot
from modelac_cli.core import TD_SCALES, UNTRIED_RULES, make_learner, theta_from_q
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.agent import HELD_POSE_RULES, HeldPose, LearningController
from modelac_cli.pipeline.curve import CurveRecorder, plot_curve
from modelac_cli.pipeline.fit_model import DEFAULT_THRESHOLD
from modelac_cli.pipeline.representation import Representation, new_representation
from modelac_cli.pipeline.rollout import ProgressFn, open_log, rollout
from modelac_cli.pipeline.sb3_policy import SB3_METHODS
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.h5io import check_writable_folder

METHODS = ("modelac", "ac", "rnd-dp")
TRAIN_METHODS = (*METHODS, *SB3_METHODS)
"""What --method accepts: the paper's methods, then the SB3 baselines (train_sb3)."""


@dataclass(frozen=True)
class TrainConfig:
    """Resolved settings of one `train` run; written to the run folder and every snapshot."""

    preset: str = "default"
    """Which settings the fields not given explicitly came from: default (the project's measured
    best, docs/learning.md) or paper (the paper's: gamma 0.9, alpha 0.02, lambda 1, temperature
    1, no actor options). Recorded in config.json and every snapshot."""
    robot: str = "crawler"
    """Robot name (a folder under robots/)."""
    method: str = "modelac"
    """Learner: modelac (DP critic), ac (TD(0) critic), rnd-dp (random behaviour, then value iteration)."""
    steps: int = 3000
    """Decision steps to run (the run also stops when `minutes` of robot time are used)."""
    minutes: float | None = None
    """Robot-time budget in minutes; None: only `steps` limits the run."""
    seed: int = 0
    """Seed of the action sampling and the robot."""
    out: str = "runs/train"
    """Run folder."""
    model: str | None = None
    """Snapshot giving the initial representation (and, unless fresh_model, the transition counts)."""
    init_policy: str | None = None
    """Snapshot whose policy (theta) starts the actor, e.g. from `plan`."""
    freeze_states: bool = False
    """Keep the representation fixed: no new states during training."""
    fresh_model: bool = False
    """With `model`: take its representation only, start the counts at zero."""
    threshold: float = DEFAULT_THRESHOLD
    """Distance for generating new states, when no `model` is given."""
    init: str = "poses"
    """Initial points when no `model` is given: poses, none or a TOML points file."""
    untried: str = "optimistic"
    """Rule for untried state-action pairs: optimistic, self-loop or prior."""
    held_pose: str = "exclude"
    """exclude: the pose the robot already holds is not offered as an action (no standing still
    by commanding it); allow: every pose is always offered."""
    gamma: float = 0.9
    """Discount per decision step (when gamma_per_s is 0)."""
    gamma_per_s: float = 0.0
    """Discount per second of robot time: a step of d seconds is discounted by gamma_per_s ** d
    (TD error, critic and traces), so the learner values travel per second, not per step.
    0: discount per decision step with gamma (the paper's)."""
    alpha: float = 0.002
    """Actor learning rate (the paper's 0.02 makes the policy nearly deterministic within a
    minute of robot time; 0.002 is the measured best, docs/learning.md section 3)."""
    lam: float = 1.0
    """Actor trace decay lambda."""
    temperature: float = 1.0
    """Softmax temperature of the actor."""
    beta: float = 0.4
    """TD(0) critic learning rate (method ac)."""
    td_scale: str = "none"
    """Actor step on the TD error as it is (none, the paper's) or divided by its running RMS (rms):
    alpha then counts typical TD errors and a run does not depend on the reward's unit."""
    td_scale_rate: float = 0.01
    """Rate of the running mean square of the TD errors (td_scale rms)."""
    entropy: float = 0.0
    """Entropy bonus: each step pulls the visited state's policy toward uniform by alpha times this
    times the entropy gradient (0: none, the paper's)."""
    policies: int = 1
    """Method modelac: this many policies improved at once from the shared model (importance-
    weighted actor updates), taking turns on the robot; the best-scored one is kept (1: one)."""
    segment_steps: int = 300
    """Decision steps each policy of a population acts before the next one takes over."""
    prob_floor: float = 0.0
    """Exploration floor f: the actor acts with (1 - f) softmax + f uniform over the offered
    poses (its eligibility and the critic use that mixture), so no pose is ever dropped in any
    state; snapshots keep the softmax without it (0: none, the paper's)."""
    model_actor: float = 0.0
    """Method modelac: each step, theta += this x (Q_pi - V_pi) from the model on every tried pair
    (divided by the TD scale with td_scale rms): the model improves the actor in every state."""
    checkpoint_every: int = 1000
    """Decision steps between checkpoints."""
    curve_every: int = 100
    """Decision steps per learning-curve row."""
    episode_steps: int = 0
    """Reset the robot every this many steps; 0 keeps one episode."""
    gui: bool = False
    """pybullet GUI."""
    port: str | None = None
    """Serial link of a real robot."""


PAPER_SETTINGS = {"gamma": 0.9, "gamma_per_s": 0.0, "alpha": 0.02, "lam": 1.0, "temperature": 1.0, "beta": 0.4,
                  "td_scale": "none", "entropy": 0.0, "model_actor": 0.0, "policies": 1,
                  "prob_floor": 0.0}
"""The paper's learner settings (section 4): every field a preset sets."""
PRESETS = {"default": {}, "paper": PAPER_SETTINGS}
"""Preset name -> TrainConfig fields it sets; "default" keeps TrainConfig's own defaults."""


def train_config(preset: str = "default", **given) -> TrainConfig:
    """A TrainConfig from a preset, with the fields in `given` (explicit options) winning."""
    if preset not in PRESETS:
        raise InputError(f"--preset must be one of {', '.join(PRESETS)}, got {preset!r}")
    return replace(TrainConfig(preset=preset), **{**PRESETS[preset], **given})


def config_from_dict(data: dict) -> TrainConfig:
    """The TrainConfig a run folder or log stored. Files from before presets existed name none
    and ran the paper's actor: the settings they lack are the paper's."""
    known = {f.name for f in fields(TrainConfig)}
    stored = {k: v for k, v in data.items() if k in known}
    if "preset" not in stored:
        stored = {**PAPER_SETTINGS, **stored, "preset": "paper"}
    return TrainConfig(**stored)


def check_config(config: TrainConfig) -> None:
    checks.choice("--method", config.method, TRAIN_METHODS)
    checks.choice("--preset", config.preset, PRESETS)
    checks.integer("--steps", config.steps, low=1)
    checks.seed(config.seed)
    checks.integer("--episode-steps", config.episode_steps, low=0)
    if config.minutes is not None:
        checks.number("--minutes", config.minutes, above=0)
    checks.choice("--untried", config.untried, UNTRIED_RULES)
    checks.choice("--held-pose", config.held_pose, HELD_POSE_RULES)
    checks.number("--gamma", config.gamma, low=0, below=1)
    checks.number("--gamma-per-s", config.gamma_per_s, low=0, below=1)
    checks.number("--lambda", config.lam, low=0, high=1)
    for name in ("alpha", "temperature", "threshold", "beta"):
        checks.number(f"--{name}", getattr(config, name), above=0)
    checks.choice("--td-scale", config.td_scale, TD_SCALES)
    checks.number("--td-scale-rate", config.td_scale_rate, above=0, high=1)
    for name in ("entropy", "model_actor"):
        checks.number(f"--{name.replace('_', '-')}", getattr(config, name), low=0)
    checks.number("--prob-floor", config.prob_floor, low=0, below=1)
    if config.model_actor and config.method != "modelac":
        raise InputError("--model-actor needs --method modelac (the model's Q under the policy)")
    if config.policies < 1 or config.segment_steps < 1:
        raise InputError("--policies and --segment-steps must be at least 1")
    if config.policies > 1 and config.method != "modelac":
        raise InputError("--policies above 1 needs --method modelac (every policy's critic comes from the shared model)")
    if config.checkpoint_every <= 0 or config.curve_every <= 0:
        raise InputError("--checkpoint-every and --curve-every must be positive")
    if config.init_policy and config.method == "rnd-dp":
        raise InputError("--init-policy is for the actor-critic methods; rnd-dp acts at random")
    if config.freeze_states and not config.model:
        raise InputError("--freeze-states needs --model (the representation to keep)")


def learner_kwargs(config: TrainConfig) -> dict:
    if config.method == "rnd-dp":
        return {"gamma": config.gamma, "gamma_per_s": config.gamma_per_s, "untried": config.untried}
    kw = {"gamma": config.gamma, "gamma_per_s": config.gamma_per_s, "alpha": config.alpha, "lam": config.lam, "tau": config.temperature, "untried": config.untried,
          "td_scale": config.td_scale, "td_scale_rate": config.td_scale_rate, "entropy": config.entropy,
          "prob_floor": config.prob_floor}
    if config.method == "ac":
        kw["beta"] = config.beta
    else:
        kw["model_actor"] = config.model_actor
        if config.policies > 1:
            kw.update(policies=config.policies, segment_steps=config.segment_steps)
    return kw


def build_learner(config: TrainConfig, spec: RobotSpec):
    """The learner and representation a run starts from, and the input files they came from."""
    inputs = []
    if config.model:
        snap = snapshots.read(config.model)
        snapshots.robot_of(snap, spec.name)
        rep = snapshots.load_representation(snap)
        inputs.append(snapshots.input_record(config.model))
    else:
        rep = new_representation(spec, config.init, config.threshold)
        snap = None
    S, A = rep.quantizer.n_states, spec.poses.n_actions
    kw = learner_kwargs(config)
    if config.init_policy:
        policy_snap = snapshots.read(config.init_policy)
        snapshots.robot_of(policy_snap, spec.name)
        if "policy" not in policy_snap.groups:
            raise InputError(f"{config.init_policy}: snapshot has no policy (run plan or train first)")
        theta = policy_snap.groups["policy"]["theta"]
        points = policy_snap.groups["representation"]["points"]
        if theta.shape[0] > S or not np.array_equal(points, rep.quantizer.points[: theta.shape[0]]):
            raise InputError(f"{config.init_policy}: its representation differs from the training representation (plan from the same --model)")
        full = np.zeros((S, A))
        full[: theta.shape[0]] = theta
        kw["theta"] = full
        inputs.append(snapshots.input_record(config.init_policy))
    if snap is not None and not config.fresh_model:
        kw["model"] = snapshots.load_model(snap, untried=config.untried)
    return make_learner(config.method, S, A, **kw), rep, inputs


def final_groups(learner, rep: Representation, spec: RobotSpec, config: TrainConfig) -> dict:
    groups = {
        "representation": snapshots.representation_group(rep, spec),
        "model": snapshots.model_group(learner.model),
        "learner": snapshots.learner_group(learner.state_dict()),
    }
    if config.method == "rnd-dp":
        V, Q = learner.finalize()
        groups["policy"] = {"theta": theta_from_q(Q, 1.0, greedy_prob=0.9), "temperature": 1.0, "source": "rnd-dp", "greedy_default": 1}
        groups["values"] = {"V": V, "Q": Q}
    else:
        groups["policy"] = {"theta": learner.actor.theta.copy(), "temperature": learner.actor.tau, "source": config.method, "greedy_default": 0}
        groups["values"] = {"V": learner.V.copy()}
    return groups


def rng_state(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state)


def rng_from_state(state: str) -> np.random.Generator:
    rng = np.random.default_rng()
    rng.bit_generator.state = json.loads(state)
    return rng


class Run:
    """Everything one training run holds in memory while it goes."""

    def __init__(self, config: TrainConfig, spec: RobotSpec, learner, rep: Representation, rng, inputs, command_line: str, folder: Path | None):
        self.config, self.spec, self.inputs, self.command_line, self.folder = config, spec, inputs, command_line, folder
        self.controller = LearningController(learner, rep, rng, freeze_states=config.freeze_states, held=HeldPose.of(spec, config.held_pose))
        self.curve = CurveRecorder(config.curve_every)
        self.step = 0
        self.episode = 0
        self.writer = None

    @property
    def learner(self):
        return self.controller.learner

    def record(self, reward: float, duration_s: float) -> None:
        self.step += 1
        self.curve.add(reward, duration_s, self.controller.rep.quantizer.n_states)

    def groups(self) -> dict:
        groups = final_groups(self.learner, self.controller.rep, self.spec, self.config)
        groups["progress"] = {
            "step": self.step,
            "episode": self.episode,
            "rng_state": rng_state(self.controller.rng),
            "robot_time_s": self.curve.robot_time,
            "curve": json.dumps(self.curve.rows),
            "curve_state": json.dumps(self.curve.state()),
        }
        return groups

    def save(self, path: Path, stage: str = "train") -> None:
        snapshots.save(
            path,
            stage=stage,
            spec=self.spec,
            config=self.config,
            seed=self.config.seed,
            command_line=self.command_line,
            inputs=self.inputs,
            groups=self.groups(),
        )

    def checkpoint(self) -> None:
        if self.writer is not None:
            self.writer.flush()  # a checkpoint never runs ahead of the log
        folder = self.folder / "checkpoints"
        folder.mkdir(exist_ok=True)
        self.save(folder / f"step-{self.step:07d}.h5")
        self.curve.write_csv(self.folder / "curve.csv")


def replay_steps(run: Run, steps: dict, start: int, stop: int, *, check_actions: bool) -> None:
    """Feed logged steps [start, stop) through the learner: the log's actions and observations
    stand in for the robot. The learner still draws its own action each step, so its random
    generator advances exactly as it did online; with check_actions, a draw that differs from
    the logged action means log and learner disagree."""
    ctrl = run.controller
    for i in range(start, stop):
        episode = int(steps["episode"][i])
        if i > 0 and episode != int(steps["episode"][i - 1]):
            ctrl.end_episode()
        run.episode = episode
        obs, logged = steps["obs"][i], int(steps["action"][i])
        drawn = ctrl.act(obs, i)
        if check_actions and drawn != logged:
            raise InputError(f"step {i}: the learner draws action {drawn}, the log holds {logged}: the log was not made by this run's config and seed")
        ctrl.learn(obs, logged, float(steps["reward"][i]), steps["next_obs"][i], float(steps["duration_s"][i]))
        run.record(float(steps["reward"][i]), float(steps["duration_s"][i]))


def _prepare_folder(out: Path) -> None:
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{out}: folder {parent} does not exist")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise InputError(f"{out}: already exists and is not empty (use --resume to continue that run, or choose another folder)")
    check_writable_folder(parent, out)


def _write_config(folder: Path, config: TrainConfig, command_line: str) -> None:
    (folder / "config.json").write_text(json.dumps({"config": asdict(config), "command_line": command_line}, indent=2) + "\n")


def read_run_config(folder: Path) -> TrainConfig:
    path = folder / "config.json"
    if not path.is_file():
        raise InputError(f"{folder}: not a train run folder (no config.json)")
    try:
        return config_from_dict(json.loads(path.read_text())["config"])
    except (json.JSONDecodeError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: damaged run config ({exc})") from None


def latest_checkpoint(folder: Path, max_step: int) -> Path | None:
    found = []
    for path in (folder / "checkpoints").glob("step-*.h5"):
        try:
            step = int(path.stem.split("-")[1])
        except ValueError:
            continue
        if step <= max_step:
            found.append((step, path))
    return max(found)[1] if found else None


def _finish(run: Run, stats_summary: dict, started: float) -> dict:
    run.curve.write_csv(run.folder / "curve.csv")
    run.save(run.folder / "snapshot.h5")
    plotted = plot_curve(run.curve.rows, run.folder / "curve.png", f"{run.config.method} on {run.spec.name}, seed {run.config.seed}")
    return {
        "out": str(run.folder),
        "method": run.config.method,
        "seed": run.config.seed,
        "steps": run.step,
        "robot_time_s": run.curve.robot_time,
        "n_states": run.controller.rep.quantizer.n_states,
        "forward_speed_mm_s": run.curve.travel / run.curve.robot_time if run.curve.robot_time > 0 else 0.0,
        "final_window_speed_mm_s": run.curve.window_speed,
        "snapshot": str(run.folder / "snapshot.h5"),
        "curve_png": str(run.folder / "curve.png") if plotted else None,
        "this_session": stats_summary,
        "wall_time_s": round(time.perf_counter() - started, 3),
    }


def train(config: TrainConfig, *, command_line: str = "", on_progress: ProgressFn | None = None, resume: bool = False,
          extend_to: int | None = None) -> dict:
    """Train on a robot; with resume, continue the run in `config.out` (its stored config wins,
    but for `extend_to`: a new step budget, see run_config.extended_config)."""
    started = time.perf_counter()
    folder = Path(config.out)
    if resume:
        config = replace(read_run_config(folder), out=config.out, port=config.port, gui=config.gui)
    check_config(config)
    if config.method in SB3_METHODS:  # Stable-Baselines3 learners: their own loop (train_sb3)
        from modelac_cli.pipeline.train_sb3 import train_sb3

        return train_sb3(config, command_line=command_line, on_progress=on_progress, resume=resume)
    if not resume:
        _prepare_folder(folder)
    spec = load_robot(config.robot)
    learner, rep, inputs = build_learner(config, spec)
    run = Run(config, spec, learner, rep, np.random.default_rng(config.seed), inputs, command_line, folder)
    log_path = folder / "log.h5"
    done, obs, replay_log = 0, None, None
    if resume:
        if not log_path.exists():
            raise InputError(f"{folder}: no log.h5 to resume from")
        replay_log = read_log(log_path, obs_dim=spec.obs_dim, n_actions=spec.poses.n_actions)
        done = replay_log.n_steps
        ckpt = latest_checkpoint(folder, done)
        start = 0
        if ckpt is not None:
            snap = snapshots.read(ckpt)
            run.controller = LearningController(
                snapshots.load_learner(snap), snapshots.load_representation(snap), rng_from_state(snap.groups["progress"]["rng_state"]),
                freeze_states=config.freeze_states, held=HeldPose.of(spec, config.held_pose),
                episode=int(snap.groups["progress"]["episode"]),
            )
            start = int(snap.groups["progress"]["step"])
            run.step = start
            progress = snap.groups["progress"]
            run.curve = CurveRecorder.restore(config.curve_every, json.loads(progress["curve"]), json.loads(progress.get("curve_state", "null")))
            run.curve.step = start
        replay_steps(run, replay_log.steps, start, done, check_actions=True)
        if done:
            run.episode = int(replay_log.steps["episode"][-1])  # the checkpoint may sit on the last logged step
            run.controller.episode = run.episode
        if extend_to is not None and extend_to != config.steps:
            from modelac_cli.pipeline.run_config import extended_config, record_extension

            config = run.config = extended_config(folder, config, extend_to, done, run.curve.robot_time)
            record_extension(folder, config, command_line)
    if done >= config.steps:
        return _finish(run, {"n_steps": 0, "note": "nothing left to run"}, started)
    # the robot before the folder: one that cannot be reached leaves nothing behind to block a rerun
    robot = open_robot(spec, seed=config.seed, gui=config.gui, port=config.port)
    try:
        folder.mkdir(exist_ok=True)
        if not resume:
            _write_config(folder, config, command_line)
        if replay_log is not None and done:
            obs = _restore_robot(robot, replay_log, config.seed)
            if int(replay_log.steps["end_reason"][-1]) == FALLEN:  # rollout resets after a fall
                run.controller.end_episode()
                run.episode = run.controller.episode
                obs = robot.reset(config.seed + run.episode)
        run.controller.hooks.append(lambda result: _after_step(run, result))
        with open_log(
            log_path,
            spec,
            {"seed": config.seed, "policy": f"train:{config.method}", "command_line": command_line, "config": asdict(config)},
            append=resume,
        ) as writer:
            run.writer = writer
            stats = rollout(
                robot,
                run.controller,
                config.steps - done,
                writer=writer,
                first_episode=run.episode,
                episode_steps=config.episode_steps,
                seed=config.seed,
                on_progress=_progress(run, on_progress),
                obs=obs,
                start_step=done,
                until_robot_time_s=None if config.minutes is None else config.minutes * 60.0,
                robot_time_before=run.curve.robot_time,
                reset_at_start=resume and done > 0,
            )
            run.writer = None
    finally:
        robot.close()
    return _finish(run, stats.summary(), started)


def _after_step(run: Run, result) -> None:
    run.record(result.reward, result.duration_s)
    run.episode = run.controller.episode  # rollout's numbering: scheduled resets and falls
    if run.step % run.config.checkpoint_every == 0:
        run.checkpoint()


def _progress(run: Run, on_progress: ProgressFn | None) -> ProgressFn | None:
    if on_progress is None:
        return None

    def report(info: dict) -> None:
        on_progress({**info, "extra": f"{run.controller.rep.quantizer.n_states} states", "speed_mm_s": run.curve.window_speed or info["speed_mm_s"]})

    return report


def _restore_robot(robot, log, seed: int) -> np.ndarray:
    """Bring the robot to where the log left off. A deterministic simulator re-executes the
    current episode's logged actions from its reset (and must reproduce the logged
    observations); a real robot simply stays where it is."""
    steps = log.steps
    if not getattr(robot, "deterministic", False):
        return robot.observe()
    last_episode = int(steps["episode"][-1])
    first = int(np.argmax(steps["episode"] == last_episode))
    obs = robot.reset(seed + last_episode if first > 0 else seed)
    targets = robot.spec.poses.targets_u
    for i in range(first, log.n_steps):
        result = robot.execute(targets[int(steps["action"][i])])
        obs = result.obs
    if not np.array_equal(obs, steps["next_obs"][-1]):
        raise InputError("the simulator did not reproduce the logged steps: cannot resume this run exactly")
    return obs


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
    return ReplayConfig(log=str(log_path), train=replace(base, **overrides))


def replay(config: ReplayConfig, *, command_line: str = "", on_progress: ProgressFn | None = None) -> dict:
    """Re-run a learner's updates along a stored log, offline. With the method and seed the log
    was trained with, the snapshot equals the one the run wrote."""
    started = time.perf_counter()
    tcfg = config.train
    check_config(replace(tcfg, steps=max(tcfg.steps, 1)))
    if tcfg.method in SB3_METHODS:
        raise InputError(f"--replay is for modelac's own learners; --method {tcfg.method} cannot be rebuilt from a log")
    folder = Path(tcfg.out)
    _prepare_folder(folder)
    log = read_log(config.log)
    if log.n_steps == 0:
        raise InputError(f"{config.log}: the log holds no steps to replay")
    spec = load_robot(str(log.attrs["robot"]))
    if ",".join(spec.poses.patterns()) != log.attrs.get("poses") or int(log.attrs["obs_dim"]) != spec.obs_dim:
        raise InputError(f"{config.log}: the log's poses or dimensions differ from robot {spec.name!r}")
    learner, rep, inputs = build_learner(tcfg, spec)
    inputs = [snapshots.input_record(config.log), *inputs]
    run = Run(tcfg, spec, learner, rep, np.random.default_rng(tcfg.seed), inputs, command_line, folder)
    same_run = str(log.attrs.get("policy", "")) == f"train:{tcfg.method}" and int(log.attrs.get("seed", -1)) == tcfg.seed
    n = log.n_steps
    chunk = max(1, n // 100)
    for start in range(0, n, chunk):
        replay_steps(run, log.steps, start, min(n, start + chunk), check_actions=same_run)
        if on_progress is not None:
            on_progress({"done": min(n, start + chunk), "total": n, "robot_time_s": run.curve.robot_time, "speed_mm_s": run.curve.window_speed, "extra": f"{rep.quantizer.n_states} states"})
    folder.mkdir(exist_ok=True)
    _write_config(folder, tcfg, command_line)
    summary = _finish(run, {"n_steps": n, "replayed": str(config.log)}, started)
    summary["replayed_log"] = str(config.log)
    summary["same_run"] = same_run
    return summary
