"""`modelac inspect`: what a modelac file holds, as a dict of plain numbers and strings."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.store import schema
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.guard import file_kind, probed_once, reading
from modelac_cli.store.h5io import file_sha256, json_attr
from modelac_cli.store.snapshot import read_snapshot
from modelac_cli.tasks import BACKWARD, FORWARD, TURN_LEFT, task_info, task_of

INSPECTORS = {}


def inspector(kind: str):
    def register(fn):
        INSPECTORS[kind] = fn
        return fn

    return register


def forward_speed(steps: dict) -> float | None:
    """mm/s along each episode's initial heading from the logged body poses (the first step of an
    episode, whose start pose is not logged, is left out), or None where the log holds no poses
    (a robot that cannot know its pose, real4leg) or no step to measure."""
    pose = steps["body_pose"]
    if not len(pose) or not np.isfinite(pose).all():
        return None
    x, y, z, w = pose[:, 3], pose[:, 4], pose[:, 5], pose[:, 6]
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    episode = steps["episode"]
    first = np.r_[True, episode[1:] != episode[:-1]]
    start = np.flatnonzero(first)
    heading = yaw[start][np.cumsum(first) - 1]
    d = np.diff(pose[:, :2], axis=0, prepend=pose[:1, :2])
    travel = 1000.0 * (d[:, 0] * np.cos(heading) + d[:, 1] * np.sin(heading))
    time_s = float(steps["duration_s"][~first].sum())
    return float(travel[~first].sum()) / time_s if time_s > 0 else 0.0


def task_speed(steps: dict, task: str) -> float | None:
    """The speed of `task` from the logged body poses, in its speed unit (tasks.TASKS), measured as
    forward_speed is (each episode's first step left out): forward and backward speed in mm/s along
    (against) each episode's initial heading; the turn tasks' turn rate in deg/s, the heading
    change between consecutive logged poses (counter-clockwise positive for turn-left, clockwise
    for turn-right). None where the log holds no poses or no step to measure."""
    if task == FORWARD:
        return forward_speed(steps)
    if task == BACKWARD:
        speed = forward_speed(steps)
        return None if speed is None else -speed
    pose = steps["body_pose"]
    if not len(pose) or not np.isfinite(pose).all():
        return None
    x, y, z, w = pose[:, 3], pose[:, 4], pose[:, 5], pose[:, 6]
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    episode = steps["episode"]
    first = np.r_[True, episode[1:] != episode[:-1]]
    turn = np.remainder(np.diff(yaw, prepend=yaw[:1]) + np.pi, 2.0 * np.pi) - np.pi  # rad, counter-clockwise
    time_s = float(steps["duration_s"][~first].sum())
    sign = 1.0 if task == TURN_LEFT else -1.0
    mrad_per_s = sign * 1000.0 * float(turn[~first].sum()) / time_s if time_s > 0 else 0.0
    return mrad_per_s * task_info(task).speed_per_progress


def _forward_speed(steps: dict, reward: float, robot_time: float) -> float:
    """Speed along each episode's initial heading from the logged body poses (the measure of
    `collect` and `evaluate`; forward_speed), or reward per second where the robot cannot know
    its pose (real4leg)."""
    speed = forward_speed(steps)
    if speed is None:
        return reward / robot_time if robot_time > 0 else 0.0
    return speed


def _speeds(steps: dict, task: str, unit: str, reward: float, robot_time: float) -> dict:
    """A log's speeds: forward speed (forward_speed_mm_s, as it always was), and for a log of
    another task that task's speed under its own name (tasks.TASKS), from the logged poses."""
    if task == FORWARD:
        return {f"forward_speed_{unit}_s": _forward_speed(steps, reward, robot_time)}
    return {"forward_speed_mm_s": forward_speed(steps), task_info(task).speed_key: task_speed(steps, task)}


@inspector(schema.LOG_KIND)
def inspect_log(path: Path) -> dict:
    log = read_log(path)
    steps = log.steps
    names = str(log.attr("end_reasons", "")).split(",")
    counts = np.bincount(steps["end_reason"].astype(np.int64), minlength=len(names)) if log.n_steps else np.zeros(len(names), int)
    robot_time = float(steps["duration_s"].sum())
    reward = float(steps["reward"].sum())
    unit = str(log.attr("reward_unit", "mm"))
    return {
        "kind": schema.LOG_KIND,
        "schema_version": int(log.attr("schema_version")),
        "path": str(path),
        "sha256": file_sha256(path),
        "robot": str(log.attr("robot")),
        "modelac_version": str(log.attr("modelac_version", "")),
        "n_steps": log.n_steps,
        "n_episodes": int(len(np.unique(steps["episode"]))),
        "n_runs": len(log.runs),
        "task": task_of(log.attrs),
        "reward_unit": unit,
        "seed": int(log.attr("seed", -1)),
        "policy": str(log.attr("policy", "")),
        "command_line": str(log.attr("command_line", "")),
        "created_utc": str(log.attr("created_utc", "")),
        "poses": str(log.attr("poses", "")).split(","),
        "end_reasons": {name: int(c) for name, c in zip(names, counts)},
        "robot_time_s": robot_time,
        "mean_step_s": robot_time / log.n_steps if log.n_steps else 0.0,
        f"reward_total_{unit}": reward,
        f"reward_per_s_{unit}": reward / robot_time if robot_time > 0 else 0.0,
        **_speeds(steps, task_of(log.attrs), unit, reward, robot_time),
        "action_counts": np.bincount(steps["action"], minlength=int(log.attr("n_actions"))).tolist(),
    }


@inspector(schema.SNAPSHOT_KIND)
def inspect_snapshot(path: Path) -> dict:
    snap = read_snapshot(path)
    model = snap.groups["model"]
    S, A = snap.n_states, snap.n_actions
    visits = np.bincount(model["s"], weights=model["n"], minlength=S).astype(np.int64) if S else np.zeros(0, np.int64)
    info = {
        "kind": schema.SNAPSHOT_KIND,
        "schema_version": int(snap.attrs.get("schema_version")),
        "path": str(path),
        "sha256": file_sha256(path),
        "stage": str(snap.attrs.get("stage", "")),
        "robot": str(snap.attrs.get("robot", "")),
        "task": task_of(snap.attrs),
        "modelac_version": str(snap.attrs.get("modelac_version", "")),
        "n_states": S,
        "n_actions": A,
        "threshold": float(snap.groups["representation"]["threshold"]),
        "init": str(snap.groups["representation"].get("init", "")),
        "prev_pose": bool(int(snap.groups["representation"].get("prev_pose", 0))),
        "learner_states": int(model["n_states"]),
        "untried": str(model.get("untried", "")),
        "n_transitions": int(model["n"].sum()),
        "visits": visits.tolist(),
        "tried_pairs": int(len(set(zip(model["s"].tolist(), model["a"].tolist())))),
        "has_policy": "policy" in snap.groups or "sb3" in snap.groups,
        **({"sb3_algo": snap.groups["sb3"].get("algo")} if "sb3" in snap.groups else {}),
        "has_values": "values" in snap.groups,
        "has_learner": "learner" in snap.groups,
        "seed": int(snap.attrs.get("seed", -1)),
        "command_line": str(snap.attrs.get("command_line", "")),
        "created_utc": str(snap.attrs.get("created_utc", "")),
        "inputs": json_attr(snap.attrs, "inputs", path, []),
    }
    if "policy" in snap.groups:
        info["greedy_actions"] = np.argmax(snap.groups["policy"]["theta"], axis=1).tolist()
    if "progress" in snap.groups:
        info["train_step"] = int(snap.groups["progress"]["step"])
        info["robot_time_s"] = float(snap.groups["progress"]["robot_time_s"])
    if "history" in snap.groups:
        info["history"] = json_attr(snap.groups["history"], "rounds", path, [])
    return info


def inspect_file(path: str | Path) -> dict:
    """Dispatch on the file's kind; one clear error for anything else."""
    path = Path(path)
    with probed_once(path, "HDF5 file"):
        kind = file_kind(path)
        if kind not in INSPECTORS:
            raise InputError(f"{path}: modelac file of unknown kind {kind!r}")
        with reading(path, kind):
            return json.loads(json.dumps(INSPECTORS[kind](path)))
