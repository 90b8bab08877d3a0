"""`modelac export minari` and `modelac import minari`: experience logs <-> Minari datasets.

Mapping (one Minari episode per run of consecutive steps of one log episode whose observations
chain, i.e. next_obs[i] == obs[i + 1]; a break starts a new Minari episode):

    observations (T + 1, J + 4)  obs of each step, then next_obs of the last one
    actions      (T,)            pose index
    rewards      (T,)            forward travel per step in the dataset's `modelac_reward_unit`
    terminations (T,)            True on a last step that ended FALLEN (the env's one terminal state)
    truncations  (T,)            True on any other last step: the episode was cut by a reset or the log's end
    infos        (T + 1,) each   duration_s, robot_time_s, end_reason, substeps, body_pose (7,),
                                 wall_time, episode (the log's id); row 0 stands for the reset
                                 (zeros, body_pose NaN), as Minari's DataCollector records it

Dataset metadata (beyond Minari's own): `modelac_robot`, `modelac_poses` (bit patterns in action
order), `modelac_pose_names`, `modelac_reward_unit`, `modelac_robot_attrs` (the logs' robot
attributes), `modelac_sources` (path, sha256, steps of each log). `eval_env_spec` is the robot's
Gymnasium id, so `dataset.recover_environment(eval_env=True)` gives a live env.

Import reverses the mapping into a log of the dataset's robot (or `--robot` for data recorded
elsewhere, checked against the dataset's spaces); target_u and touch come from the pose set and
the observation. Both directions check every input first and leave no partial output: export
builds the dataset in a hidden folder and renames it into place, import writes a temporary file.
"""

from __future__ import annotations

import json
import os
import shutil
import time
import warnings
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from gymnasium.spaces import Discrete

from modelac_cli import __version__
from modelac_cli.backends.base import FALLEN
from modelac_cli.backends.spec import N_TOUCH, RobotSpec, load_robot, load_robot_of
from modelac_cli.errors import InputError
from modelac_cli.pipeline.interop.gym_env import observation_space
from modelac_cli.pipeline.interop.gym_registration import env_id, register_envs
from modelac_cli.pipeline.rollout import open_log
from modelac_cli.store.atomic import AtomicFile
from modelac_cli.store.episode_log import ExperienceLog, read_log
from modelac_cli.store.h5io import file_sha256
from modelac_cli.store.outputs import check_outputs

INFO_KEYS = ("duration_s", "robot_time_s", "end_reason", "substeps", "body_pose", "wall_time", "episode")
REQUIRED_INFO_KEYS = ("duration_s", "robot_time_s", "end_reason", "substeps")


@dataclass(frozen=True)
class ExportConfig:
    """Settings of `modelac export minari`."""

    logs: tuple[str, ...] = ()
    """Experience logs of one robot and pose set, in order."""
    dataset_id: str = "modelac/crawler/random-v0"
    """Minari id: (namespace/)(env_name/)name-vN."""
    force: bool = False
    """Replace a local dataset of the same id."""
    author: str | None = None
    """Author stored in the dataset metadata."""


@dataclass(frozen=True)
class ImportConfig:
    """Settings of `modelac import minari`."""

    dataset_id: str = ""
    """Minari id of a local dataset."""
    out: str = "data/imported.h5"
    """Experience log to write."""
    robot: str | None = None
    """Robot the data belongs to; default: the dataset's `modelac_robot`."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""


def _minari():
    import minari

    return minari


def _check_id(dataset_id: str) -> None:
    from minari.dataset.minari_dataset import parse_dataset_id

    try:
        parse_dataset_id(dataset_id)
    except Exception as exc:  # minari raises ValueError or its own error types
        raise InputError(f"dataset id {dataset_id!r}: {exc} (use (namespace/)name-vN, e.g. modelac/crawler/random-v0)") from None


def _read_logs(paths: tuple[str, ...]) -> tuple[list[ExperienceLog], RobotSpec]:
    if not paths:
        raise InputError("give at least one experience log")
    logs = [read_log(p) for p in paths]
    first = logs[0]
    for log in logs[1:]:
        for key in ("robot", "poses", "obs_dim", "reward_unit"):
            if log.attrs.get(key) != first.attrs.get(key):
                raise InputError(f"{log.path}: {key} is {log.attrs.get(key)!r}, {first.path} has {first.attrs.get(key)!r}: export logs of one robot and pose set")
    spec = load_robot_of(first.attrs)
    if ",".join(spec.poses.patterns()) != first.attrs["poses"] or int(first.attrs["obs_dim"]) != spec.obs_dim:
        raise InputError(f"{first.path}: its poses or dimensions differ from robot {spec.name!r}'s folder")
    if sum(log.n_steps for log in logs) == 0:
        raise InputError("the logs hold no steps")
    return logs, spec


def episode_slices(steps: dict) -> list[slice]:
    """Runs [start, stop) of one episode id whose observations chain step to step."""
    n = len(steps["action"])
    if n == 0:
        return []
    cut = np.flatnonzero((steps["episode"][1:] != steps["episode"][:-1]) | np.any(steps["next_obs"][:-1] != steps["obs"][1:], axis=1)) + 1
    bounds = [0, *cut.tolist(), n]
    return [slice(a, b) for a, b in zip(bounds[:-1], bounds[1:])]


def _reset_row(value: np.ndarray, fill: float) -> np.ndarray:
    return np.concatenate([np.full((1, *value.shape[1:]), fill, dtype=value.dtype), value])


def episode_buffers(logs: list[ExperienceLog]):
    from minari.data_collector import EpisodeBuffer

    k = 0
    for log in logs:
        st = log.steps
        for sl in episode_slices(st):
            T = sl.stop - sl.start
            obs = np.concatenate([st["obs"][sl], st["next_obs"][sl.stop - 1][None]])
            term, trunc = np.zeros(T, dtype=bool), np.zeros(T, dtype=bool)
            fell = int(st["end_reason"][sl.stop - 1]) == FALLEN
            term[-1], trunc[-1] = fell, not fell
            infos = {
                "duration_s": _reset_row(st["duration_s"][sl], 0.0),
                "robot_time_s": _reset_row(st["robot_time_s"][sl], 0.0),
                "end_reason": _reset_row(st["end_reason"][sl].astype(np.int64), -1),
                "substeps": _reset_row(st["substeps"][sl].astype(np.int64), 0),
                "body_pose": _reset_row(st["body_pose"][sl], np.nan),
                "wall_time": _reset_row(st["wall_time"][sl], np.nan),
                "episode": _reset_row(st["episode"][sl].astype(np.int64), int(st["episode"][sl.start])),
            }
            yield EpisodeBuffer(
                id=k, observations=obs, actions=st["action"][sl].astype(np.int64), rewards=st["reward"][sl].astype(np.float64),
                terminations=term, truncations=trunc, infos=infos,
            )
            k += 1


def _robot_metadata(logs: list[ExperienceLog], spec: RobotSpec) -> dict:
    attrs = logs[0].attrs
    keep = ("robot", "robot_folder", "robot_digest", "joint_names", "reward_unit", "poses", "pose_names", "pose_margin", "poses_digest", "poses_file", "obs_dim", "n_actions", "end_reasons")
    return {
        "modelac_robot": spec.name,
        "modelac_poses": str(attrs["poses"]).split(","),
        "modelac_pose_names": str(attrs.get("pose_names", "")).split(","),
        "modelac_reward_unit": str(attrs.get("reward_unit", "mm")),
        "modelac_robot_attrs": json.dumps({k: (v.item() if isinstance(v, np.generic) else v) for k, v in attrs.items() if k in keep}),
        "modelac_sources": json.dumps([{"path": str(log.path), "sha256": file_sha256(log.path), "steps": log.n_steps} for log in logs]),
        "modelac_version": __version__,
    }


def export_minari(config: ExportConfig, *, command_line: str = "") -> dict:
    """Write the logs as one local Minari dataset; returns a summary."""
    _check_id(config.dataset_id)
    logs, spec = _read_logs(config.logs)
    minari = _minari()
    from minari.storage import get_dataset_path

    target = get_dataset_path(config.dataset_id)
    if target.exists() and not config.force:
        raise InputError(f"dataset {config.dataset_id!r} already exists at {target} (use --force to replace it)")
    register_envs()
    buffers = list(episode_buffers(logs))
    policies = sorted({str(log.attrs.get("policy", "")) for log in logs})
    root = get_dataset_path()
    stage = root / f".modelac-export-{os.getpid()}-{time.monotonic_ns()}"  # hidden: Minari lists no dot folders
    try:
        with _datasets_path(stage), warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # Minari warns for every metadata field left empty
            dataset = minari.create_dataset_from_buffers(
                config.dataset_id, buffers, env=None, eval_env=env_id(spec.name),
                algorithm_name="modelac " + "+".join(policies), author=config.author,
                code_permalink=f"modelac {__version__}",
                action_space=Discrete(spec.poses.n_actions), observation_space=observation_space(spec),
                description=f"modelac experience of robot {spec.name}: {sum(log.n_steps for log in logs)} decision steps from {len(logs)} log(s). {command_line}".strip(),
                data_format="hdf5",
            )
            dataset.storage.update_metadata(_robot_metadata(logs, spec))
        _publish(stage / config.dataset_id, target, config.dataset_id, root)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return {
        "dataset_id": config.dataset_id, "path": str(target), "robot": spec.name, "episodes": len(buffers),
        "steps": int(sum(len(b.rewards) for b in buffers)), "logs": [str(log.path) for log in logs],
    }


@contextmanager
def _datasets_path(path: Path):
    """Minari's root folder (MINARI_DATASETS_PATH, read at every call) set to `path` for a while."""
    saved = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if saved is None:
            del os.environ["MINARI_DATASETS_PATH"]
        else:
            os.environ["MINARI_DATASETS_PATH"] = saved


def _publish(built: Path, target: Path, dataset_id: str, root: Path) -> None:
    """Move a complete dataset folder into place with renames: a reader (or a kill) sees the old
    dataset or the new one, never a half-written one. An old one (--force) goes via a hidden folder."""
    from minari.dataset.minari_dataset import parse_dataset_id
    from minari.namespace import create_namespace, list_local_namespaces

    namespace = parse_dataset_id(dataset_id)[0]
    if namespace is not None and namespace not in list_local_namespaces():
        create_namespace(namespace)
    target.parent.mkdir(parents=True, exist_ok=True)
    trash = root / f".modelac-replaced-{os.getpid()}-{time.monotonic_ns()}"
    if target.exists():
        os.rename(target, trash)
    os.rename(built, target)
    shutil.rmtree(trash, ignore_errors=True)


def _load_dataset(dataset_id: str):
    minari = _minari()
    from minari.storage import get_dataset_path

    _check_id(dataset_id)
    if not get_dataset_path(dataset_id).is_dir():
        raise InputError(f"no local Minari dataset {dataset_id!r} (MINARI_DATASETS_PATH={os.environ.get('MINARI_DATASETS_PATH', '~/.minari/datasets')})")
    try:
        return minari.load_dataset(dataset_id)
    except Exception as exc:
        raise InputError(f"dataset {dataset_id!r} cannot be read: {exc}") from None


def _dataset_robot(dataset, config: ImportConfig) -> RobotSpec:
    import gymnasium as gym

    meta = dataset.storage.metadata
    named = meta.get("modelac_robot")
    if config.robot is not None and named is not None and config.robot != named:
        raise InputError(f"dataset {config.dataset_id!r} is of robot {named!r}, not {config.robot!r}")
    name = config.robot or named
    if name is None:
        raise InputError(f"dataset {config.dataset_id!r} does not say which robot it is of: give --robot")
    spec = load_robot(str(name))
    if "modelac_poses" in meta and list(meta["modelac_poses"]) != spec.poses.patterns():
        raise InputError(f"dataset {config.dataset_id!r} was recorded with other poses than robot {spec.name!r}'s pose set")
    act, obs = dataset.action_space, dataset.observation_space
    if not isinstance(act, gym.spaces.Discrete) or int(act.n) != spec.poses.n_actions:
        raise InputError(f"dataset {config.dataset_id!r}: action space {act} is not Discrete({spec.poses.n_actions}), robot {spec.name!r}'s poses")
    if not isinstance(obs, gym.spaces.Box) or obs.shape != (spec.obs_dim,):
        raise InputError(f"dataset {config.dataset_id!r}: observation space {obs} is not a Box of shape ({spec.obs_dim},) for robot {spec.name!r}")
    return spec


def _episode_columns(ep, spec: RobotSpec, episode_default: int) -> dict:
    obs = np.asarray(ep.observations, dtype=np.float64)
    T = len(ep.rewards)
    if obs.shape != (T + 1, spec.obs_dim):
        raise InputError(f"episode {ep.id}: observations have shape {obs.shape}, expected ({T + 1}, {spec.obs_dim})")
    infos = ep.infos or {}
    missing = [k for k in REQUIRED_INFO_KEYS if k not in infos]
    if missing:
        raise InputError(f"episode {ep.id}: infos lack {', '.join(missing)} (a modelac log needs each step's robot time and end reason)")

    def info(key, fill, dtype):
        if key not in infos:
            return np.full(T, fill, dtype=dtype) if np.ndim(fill) == 0 else np.tile(np.asarray(fill, dtype=dtype), (T, 1))
        value = np.asarray(infos[key], dtype=dtype)
        return value[1:] if len(value) == T + 1 else value

    actions = np.asarray(ep.actions, dtype=np.int64).reshape(T)
    return {
        "obs": obs[:-1], "next_obs": obs[1:], "action": actions, "target_u": spec.poses.targets_u[actions],
        "reward": np.asarray(ep.rewards, dtype=np.float64), "duration_s": info("duration_s", 0.0, np.float64),
        "end_reason": info("end_reason", 0, np.int64), "touch": np.rint(obs[1:, -N_TOUCH:]).astype(np.int8),
        "body_pose": info("body_pose", [np.nan] * 7, np.float64), "wall_time": info("wall_time", 0.0, np.float64),
        "robot_time_s": info("robot_time_s", 0.0, np.float64), "episode": info("episode", episode_default, np.int64),
        "substeps": info("substeps", 0, np.int64),
    }


def import_minari(config: ImportConfig, *, command_line: str = "") -> dict:
    """Write a local Minari dataset of a modelac robot as an experience log; returns a summary."""
    out = check_outputs({"--out": config.out}, force=config.force)["--out"]
    dataset = _load_dataset(config.dataset_id)
    spec = _dataset_robot(dataset, config)
    unit = dataset.storage.metadata.get("modelac_reward_unit")
    if unit is not None and unit != spec.reward.unit:
        raise InputError(f"dataset {config.dataset_id!r} has rewards in {unit}, robot {spec.name!r} in {spec.reward.unit}")
    episodes = [_episode_columns(ep, spec, k) for k, ep in enumerate(dataset.iterate_episodes())]
    columns = {name: np.concatenate([e[name] for e in episodes]) for name in episodes[0]} if episodes else None
    if columns is None or len(columns["action"]) == 0:
        raise InputError(f"dataset {config.dataset_id!r} holds no steps")
    if not np.all(np.isfinite(columns["obs"])) or columns["action"].min() < 0 or columns["action"].max() >= spec.poses.n_actions:
        raise InputError(f"dataset {config.dataset_id!r}: non-finite observations or actions out of range")
    run = {"seed": -1, "policy": f"minari:{config.dataset_id}", "command_line": command_line, "config": asdict(config)}
    with AtomicFile(out) as tmp, open_log(tmp, spec, run) as writer:
        writer.add_batch(**columns)
    return {"out": str(out), "dataset_id": config.dataset_id, "robot": spec.name, "episodes": len(episodes), "n_steps": int(len(columns["action"]))}
