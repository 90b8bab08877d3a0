"""Relabelling: a log's steps scored for another task from its logged body poses, without the robot.

Every step of a log written by a pybullet robot keeps the body pose at its start (`start_pose`)
and end (`body_pose`), its duration, its end reason and the episode's heading state at its start
(`heading`: the heading at reset, the fading net turn). `tasks.score` of those is the reward the
robot would have paid for the task: the very function the backend pays with, so a forward log
relabelled for forward gives back its own rewards to the float (tests/pipeline/test_relabel.py).

A log without them (a robot that cannot measure its pose, real4leg; a log written before start
poses were logged) can be read for the task it was paid for only: asking it for another is one
line (InputError) before any work.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from modelac_cli.backends.base import FALLEN
from modelac_cli.backends.spec import RobotSpec
from modelac_cli.errors import InputError
from modelac_cli.tasks import Heading, Rules, score, task_of

RELABEL_KEYS = ("start_pose", "body_pose", "heading", "duration_s", "end_reason", "reward")
"""The step fields a relabelling reads."""


def check_relabel(path: Path, attrs: dict, steps: dict, task: str) -> None:
    """Refuse (one line) a log whose steps lack what scoring them for `task` needs; a log of
    `task` itself needs nothing."""
    own = task_of(attrs)
    if own == task or not len(steps["action"]):
        return
    why = f"so its rewards (paid for {own}) cannot be scored for the task {task}"
    if not np.isfinite(steps["body_pose"]).all():
        raise InputError(f"{path}: the log holds no body poses (robot {attrs.get('robot')!r} does not measure them), {why}")
    if not (np.isfinite(steps["start_pose"]).all() and np.isfinite(steps["heading"]).all()):
        raise InputError(f"{path}: the log does not keep each step's start pose (written before modelac logged it), {why}; "
                         "collect it again")


def relabelled_rewards(steps: dict, spec: RobotSpec, task: str) -> np.ndarray:
    """(N,) float64 reward of every step for `task` under the robot's [reward] rules, from its
    logged poses (tasks.score, step by step in Python floats, as the backend computes it)."""
    rules = Rules.of(spec.reward)
    start, end, heading = steps["start_pose"].tolist(), steps["body_pose"].tolist(), steps["heading"].tolist()
    duration, fell = steps["duration_s"].tolist(), (steps["end_reason"] == FALLEN).tolist()
    out = np.empty(len(start), dtype=np.float64)
    for i in range(len(start)):
        out[i] = score(task, rules, start[i], end[i], duration[i], fell[i], Heading(*heading[i])).reward
    return out


def rewards_for(path: Path, attrs: dict, steps: dict, spec: RobotSpec, task: str) -> np.ndarray:
    """The log's rewards for `task`: its own where it was paid for `task`, else relabelled
    (check_relabel first)."""
    if task_of(attrs) == task:
        return steps["reward"]
    check_relabel(path, attrs, steps, task)
    return relabelled_rewards(steps, spec, task)
