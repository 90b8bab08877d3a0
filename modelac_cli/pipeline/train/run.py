"""One train run in memory and on disk.

Run folder (DESIGN 3): config.json (resolved config and command line), log.h5 (the training log,
the same format as `collect`), checkpoints/step-NNNNNNN.h5 (snapshots with the learner state and
the random generator), snapshot.h5 (the final one), curve.csv and curve.png (learning curve).
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import numpy as np

from modelac_cli.backends.spec import RobotSpec
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.controllers import HeldPose, LearningController
from modelac_cli.pipeline.pictures.curve import CurveRecorder, plot_curve
from modelac_cli.pipeline.inspect import task_speed
from modelac_cli.tasks import DEFAULT_TASK, task_info
from modelac_cli.pipeline.train.learner_setup import input_records, learner_groups, new_learner
from modelac_cli.pipeline.representation import Representation
from modelac_cli.pipeline.train.config import TrainConfig, config_from_dict, temperature_at
from modelac_cli.store.atomic import write_text_atomic
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.h5io import check_writable_folder


class TrainRun:
    """Everything one training run holds in memory while it goes: the learner behind its
    controller, the learning curve, the steps taken, and where it saves."""

    def __init__(self, config: TrainConfig, spec: RobotSpec, controller: LearningController, curve: CurveRecorder, *,
                 inputs: list[dict], command_line: str, folder: Path, step: int = 0):
        self.config, self.spec, self.controller, self.curve = config, spec, controller, curve
        self.inputs, self.command_line, self.folder = inputs, command_line, folder
        self.step = step
        self.episode = controller.episode
        """Episode id of the last step taken (the log's numbering)."""

    @classmethod
    def start(cls, config: TrainConfig, spec: RobotSpec, *, command_line: str, folder: Path, first_inputs: tuple[dict, ...] = ()) -> "TrainRun":
        """A new run: the learner from the config and its input snapshots (recorded after
        `first_inputs`), the generator from the seed."""
        learner, rep = new_learner(config, spec)
        controller = _controller(learner, rep, np.random.default_rng(config.seed), config, spec, episode=0)
        return cls(config, spec, controller, CurveRecorder(config.curve_every), inputs=[*first_inputs, *input_records(config)],
                   command_line=command_line, folder=folder)

    @classmethod
    def restore(cls, checkpoint: Path, config: TrainConfig, spec: RobotSpec, *, command_line: str, folder: Path) -> "TrainRun":
        """The run as it was at a checkpoint: learner, representation, generator, curve and the
        input files it began from."""
        snap = snapshots.read(checkpoint)
        progress = snap.groups["progress"]
        rng = np.random.default_rng()
        rng.bit_generator.state = json.loads(progress["rng_state"])
        controller = _controller(snapshots.load_learner(snap), snapshots.load_representation(snap), rng, config, spec, episode=int(progress["episode"]))
        if controller.prev is not None:
            last = int(progress.get("last_pose", -1))
            if not 0 <= last <= controller.prev.n_actions:
                raise InputError(f"{checkpoint}: a --prev-pose checkpoint needs progress/last_pose in [0, {controller.prev.n_actions}]")
            controller.prev.last = last
        step = int(progress["step"])
        curve = CurveRecorder.restore(config.curve_every, json.loads(progress["curve"]), json.loads(progress.get("curve_state", "null")))
        curve.step = step
        return cls(config, spec, controller, curve, inputs=json.loads(snap.attrs.get("inputs", "[]")), command_line=command_line, folder=folder, step=step)

    @property
    def learner(self):
        return self.controller.learner

    @property
    def n_states(self) -> int:
        return self.controller.rep.quantizer.n_states

    def follow_schedule(self) -> None:
        """Settings that follow the run's progress, set before each step's action (online and
        in replay alike) and once more before the final snapshot: the actor's temperature under
        --temperature-end."""
        if self.config.temperature_end and self.config.method != "rnd-dp":  # rnd-dp has no actor
            self.learner.set_temperature(temperature_at(self.config, self.step, self.curve.robot_time))

    def record(self, reward: float, duration_s: float, episode: int) -> None:
        """One step taken: count it and add it to the learning curve."""
        self.step += 1
        self.episode = episode
        self.curve.add(reward, duration_s, self.n_states)

    def groups(self) -> dict:
        groups = learner_groups(self.learner, self.controller.rep, self.spec, self.config.method)
        groups["progress"] = {
            "step": self.step,
            "episode": self.episode,
            "rng_state": json.dumps(self.controller.rng.bit_generator.state),
            "robot_time_s": self.curve.robot_time,
            "curve": json.dumps(self.curve.rows),
            "curve_state": json.dumps(self.curve.state()),
        }
        if self.controller.prev is not None:
            groups["progress"]["last_pose"] = self.controller.prev.last
        return groups

    def save(self, path: Path) -> None:
        snapshots.save(path, stage="train", spec=self.spec, config=self.config, seed=self.config.seed,
                       command_line=self.command_line, inputs=self.inputs, groups=self.groups())

    def checkpoint(self) -> None:
        """checkpoints/step-NNNNNNN.h5 and curve.csv; the caller flushes the log first, so a
        checkpoint never runs ahead of it."""
        folder = self.folder / "checkpoints"
        folder.mkdir(exist_ok=True)
        self.save(folder / f"step-{self.step:07d}.h5")
        self.curve.write_csv(self.folder / "curve.csv")

    def finish(self, session: dict, wall_time_s: float) -> dict:
        """Write curve.csv, snapshot.h5 and curve.png; the run's summary."""
        self.follow_schedule()  # the stored policy at the temperature the run ended at
        return finish_run(self.folder, self.config, self.spec, self.curve, steps=self.step, n_states=self.n_states, save=self.save,
                          session=session, wall_time_s=wall_time_s)

    def summary(self, session: dict, wall_time_s: float) -> dict:
        """The summary of a finished run as its folder holds it, writing nothing."""
        png = self.folder / "curve.png"
        return run_summary(self.folder, self.config, self.curve, steps=self.step, n_states=self.n_states, session=session,
                           wall_time_s=wall_time_s, curve_png=png if png.is_file() else None)


def finish_run(folder: Path, config: TrainConfig, spec: RobotSpec, curve: CurveRecorder, *, steps: int, n_states: int, save,
               session: dict, wall_time_s: float) -> dict:
    """The end of a train run (modelac's learners or SB3's): curve.csv, snapshot.h5 (written by
    `save(path)`) and curve.png; returns the run's summary."""
    curve.write_csv(folder / "curve.csv")
    save(folder / "snapshot.h5")
    plotted = plot_curve(curve.rows, folder / "curve.png", f"{config.method} on {spec.name}, seed {config.seed}", window_steps=config.curve_every, reward_unit=spec.reward_unit)
    return run_summary(folder, config, curve, steps=steps, n_states=n_states, session=session, wall_time_s=wall_time_s,
                       curve_png=folder / "curve.png" if plotted else None)


SPEEDS_MEASURED = ("during training (the policy sampling as it learned); the task's speed (forward speed, backward speed, "
                   "turn rate) from the logged body poses; "
                   "last_window: the last train_window_steps steps; `modelac evaluate` measures the learned policy")
"""What the speeds of train's summary measured (the summary says so next to them)."""


def run_summary(folder: Path, config: TrainConfig, curve: CurveRecorder, *, steps: int, n_states: int, session: dict,
                wall_time_s: float, curve_png: Path | None) -> dict:
    """A train run's summary. It leads with the forward speed over the last curve window of
    training (the figure to hold against `evaluate`'s, which measures the stored policy on fresh
    robots), then the reward per second of that window and both over the whole run; reward per
    second (the learning signal, the learning curve's quantity) and forward speed (travel along
    the reset heading per second) are different figures with different keys."""
    window = config.curve_every
    last_row = int(curve.rows[-1]["step"]) if curve.rows else 0
    log_path = folder / "log.h5"
    whole = last = None
    task = config.task or DEFAULT_TASK
    if log_path.is_file():
        log = read_log(log_path)
        whole = task_speed(log.steps, task)
        last = task_speed({k: v[max(0, last_row - window):last_row] for k, v in log.steps.items()}, task) if last_row else None
    key = "train_" + task_info(task).speed_key  # forward: train_forward_speed_mm_s
    return {
        "out": str(folder),
        "method": config.method,
        "seed": config.seed,
        "task": task,
        f"{key}_last_window": last,
        "train_reward_per_s_last_window": curve.window_speed if curve.rows else None,
        "train_window_steps": window,
        key: whole,
        "train_reward_per_s": curve.travel / curve.robot_time if curve.robot_time > 0 else 0.0,
        "speeds_measured": SPEEDS_MEASURED,
        "steps": steps,
        "robot_time_s": curve.robot_time,
        "n_states": n_states,
        "snapshot": str(folder / "snapshot.h5"),
        "curve_png": str(curve_png) if curve_png is not None else None,
        "this_session": session,
        "wall_time_s": round(wall_time_s, 3),
    }


def _controller(learner, rep: Representation, rng: np.random.Generator, config: TrainConfig, spec: RobotSpec, *, episode: int) -> LearningController:
    return LearningController(learner, rep, rng, freeze_states=config.freeze_states, held=HeldPose.of(spec, config.held_pose), episode=episode)


def prepare_folder(out: Path, allowed=()) -> None:
    """Refuse a run folder that cannot be made, or holds something already (but the names in `allowed`)."""
    parent = out.parent if str(out.parent) else Path(".")
    if parent.exists() and not parent.is_dir():
        raise InputError(f"{out}: {parent} is not a folder")
    if not parent.is_dir():
        raise InputError(f"{out}: folder {parent} does not exist")
    if out.exists() and (not out.is_dir() or any(p.name not in allowed for p in out.iterdir())):
        raise InputError(f"{out}: already exists and is not empty (use --resume to continue that run, or choose another folder)")
    check_writable_folder(parent, out)


def write_config(folder: Path, config: TrainConfig, command_line: str, extra: dict | None = None) -> None:
    """config.json: the resolved config and the command line (and `extra`'s keys: what made the run's inputs)."""
    write_text_atomic(folder / "config.json", json.dumps({"config": asdict(config), "command_line": command_line, **(extra or {})}, indent=2) + "\n")


def read_run_config(folder: Path) -> TrainConfig:
    path = folder / "config.json"
    if not path.is_file():
        raise InputError(f"{folder}: not a train run folder (no config.json)")
    from modelac_cli.pipeline.train.run_config import check_stored

    try:
        data = json.loads(path.read_text())
        stored = data["config"]
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: damaged run config ({exc})") from None
    check_stored(stored, path)
    try:
        return config_from_dict(stored)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{path}: damaged run config ({exc})") from None


def latest_checkpoint(folder: Path, max_step: int) -> Path | None:
    """The newest checkpoint at or before `max_step` (the steps the log holds), or None."""
    found = []
    for path in (folder / "checkpoints").glob("step-*.h5"):
        try:
            step = int(path.stem.split("-")[1])
        except ValueError:
            continue
        if step <= max_step:
            found.append((step, path))
    return max(found)[1] if found else None
