"""Between in-memory learning objects and snapshot files: what a snapshot holds and how it
comes back (the layout: store/schema.py SNAPSHOT_GROUPS)."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import numpy as np

from modelac_cli.backends.spec import RobotSpec, load_robot, load_robot_of
from modelac_cli.core import Quantizer, TransitionModel, learner_from_state_dict
from modelac_cli.lab import stored_composite, stored_extensions
from modelac_cli.errors import InputError
from modelac_cli.tasks import task_of
from modelac_cli.pipeline.representation import Representation
from modelac_cli.store.guard import file_kind, reading
from modelac_cli.store.h5io import file_sha256, to_json
from modelac_cli.store.snapshot import Snapshot, read_snapshot, write_snapshot


def input_record(path: str | Path) -> dict:
    path = Path(path)
    return {"path": str(path), "sha256": file_sha256(path), "kind": file_kind(path)}


def representation_group(rep: Representation, spec: RobotSpec) -> dict:
    return {
        "points": rep.quantizer.points,
        "center": rep.center,
        "scale": rep.scale,
        "poses_u": spec.poses.targets_u,
        "threshold": rep.quantizer.threshold,
        "init": rep.init,
        "prev_pose": int(rep.prev_pose),
    }


def model_group(model: TransitionModel) -> dict:
    s, a, s2, n, rsum, dsum = model.to_coo()
    return {
        "s": np.asarray(s, dtype=np.int64),
        "a": np.asarray(a, dtype=np.int64),
        "s2": np.asarray(s2, dtype=np.int64),
        "n": np.asarray(n, dtype=np.int64),
        "reward_sum": np.asarray(rsum, dtype=np.float64),
        "duration_sum": np.asarray(dsum, dtype=np.float64),
        "n_states": model.n_states,
        "n_actions": model.n_actions,
        "untried": model.untried,
        "prior_count": model.prior_count,
        "optimistic_reward": np.nan if model.optimistic_reward is None else model.optimistic_reward,
    }


def learner_group(state: dict) -> dict:
    """A learner's state_dict as a snapshot group: arrays become datasets, the rest attributes."""
    return {k: (np.asarray(v) if isinstance(v, np.ndarray) else v) for k, v in state.items()}


def load_representation(snap: Snapshot) -> Representation:
    rep = snap.groups["representation"]
    with reading(snap.path, "snapshot"):
        return Representation(Quantizer(rep["points"], float(rep["threshold"])), rep["center"], rep["scale"], str(rep.get("init", "")),
                              prev_pose=bool(int(rep.get("prev_pose", 0))))


def require_plain_states(snap: Snapshot, what: str) -> None:
    """Refuse a snapshot whose states carry the previous pose (train --prev-pose) where `what`
    works on the representation's points alone."""
    if int(snap.groups["representation"].get("prev_pose", 0)):
        raise InputError(f"{snap.path}: its states carry the previous pose (train --prev-pose); {what} works on plain states only")


def load_model(snap: Snapshot, **rule) -> TransitionModel:
    """The snapshot's model; `rule` (untried, prior_count, optimistic_reward) overrides its own,
    and must have been checked by the caller: what fails here is the file's."""
    m = snap.groups["model"]
    with reading(snap.path, "snapshot"):
        opt = float(m.get("optimistic_reward", np.nan))
        kwargs = {
            "untried": str(m.get("untried", "optimistic")),
            "prior_count": float(m.get("prior_count", 1.0)),
            "optimistic_reward": None if np.isnan(opt) else opt,
        }
        kwargs.update({k: v for k, v in rule.items() if v is not None})
        return TransitionModel.from_coo(
            int(m["n_states"]), int(m["n_actions"]), m["s"], m["a"], m["s2"], m["n"], m["reward_sum"], m["duration_sum"], **kwargs
        )


def load_learner(snap: Snapshot):
    if "learner" not in snap.groups:
        raise InputError(f"{snap.path}: snapshot holds no learner state (written by {snap.attrs.get('stage')})")
    with reading(snap.path, "snapshot"):
        return learner_from_state_dict(snap.groups["learner"], stored_extensions, stored_composite)


def robot_of(snap: Snapshot, robot: str | RobotSpec | None = None) -> RobotSpec:
    """The robot a snapshot belongs to (by name or by its recorded folder), or `robot` (a name, a
    folder or a loaded spec, kept as it is) when given; a spec it loads is paid for the snapshot's task
    (tasks.task_of). Checked to be the same robot, unchanged (the digest of its robot.toml and
    URDF), and with the same pose set."""
    name = str(snap.attrs.get("robot", ""))
    if isinstance(robot, RobotSpec):
        spec = robot
    else:  # the robot as it is, paid for the task the snapshot learned
        spec = (load_robot_of(snap.attrs) if robot is None else load_robot(robot)).with_task(task_of(snap.attrs))
    if spec.name != name:
        raise InputError(f"{snap.path}: snapshot is of robot {name!r}, not {spec.name!r}")
    digest = str(snap.attrs.get("robot_digest", ""))
    if digest and digest != spec.digest:
        raise InputError(f"{snap.path}: robot {name!r} changed since the snapshot was made "
                         f"(digest {digest}, its folder {spec.folder} now {spec.digest}): refit on logs of the robot as it is")
    check_poses(snap, spec)
    return spec


def check_poses(snap: Snapshot, spec: RobotSpec) -> None:
    poses = snap.groups["representation"]["poses_u"]
    if poses.shape != spec.poses.targets_u.shape or not np.allclose(poses, spec.poses.targets_u):
        raise InputError(f"{snap.path}: snapshot's poses differ from robot {spec.name!r}'s pose set")
    if snap.groups["representation"]["points"].shape[1] != spec.obs_dim:
        raise InputError(f"{snap.path}: snapshot's points have {snap.groups['representation']['points'].shape[1]} dimensions, robot {spec.name!r} has {spec.obs_dim}")


def save(
    path: str | Path,
    *,
    stage: str,
    spec: RobotSpec,
    config,
    seed: int,
    command_line: str,
    inputs: list[dict],
    groups: dict,
) -> Path:
    attrs = {
        **spec.to_attrs(),
        "stage": stage,
        "seed": seed,
        "command_line": command_line,
        "config": to_json(asdict(config) if hasattr(config, "__dataclass_fields__") else config),
        "inputs": to_json(inputs),
    }
    return write_snapshot(path, attrs, groups)


def read(path: str | Path) -> Snapshot:
    return read_snapshot(path)
