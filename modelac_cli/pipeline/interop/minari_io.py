"""`modelac export minari` and `modelac import minari`: experience logs <-> Minari datasets.

Mapping (one Minari episode per run of consecutive steps of one log episode whose observations
chain, i.e. next_obs[i] == obs[i + 1]; a break starts a new Minari episode):

    observations (T + 1, J + 4)  obs of each step, then next_obs of the last one
    actions      (T,)            pose index
    rewards      (T,)            the step's reward for the logs' task, in the dataset's `modelac_reward_unit`
    terminations (T,)            True on a last step that ended FALLEN (the env's one terminal state)
    truncations  (T,)            True on any other last step: the episode was cut by a reset or the log's end
    infos        (T + 1,) each   duration_s, robot_time_s, end_reason, substeps, body_pose (7,),
                                 wall_time, episode (the log's id), start_pose (7,), heading (2,)
                                 (what relabelling needs); row 0 stands for the reset (zeros,
                                 poses NaN), as Minari's DataCollector records it

Dataset metadata (beyond Minari's own): `modelac_robot`, `modelac_poses` (bit patterns in action
order), `modelac_pose_names`, `modelac_reward_unit`, `modelac_robot_attrs` (the logs' robot
attributes, their task among them), `modelac_sources` (path, sha256, steps of each log). `env_spec` and `eval_env_spec`
are the robot's registered Gymnasium env (`modelac/<Robot>-v0` with its kwargs), so
`dataset.recover_environment()` gives a live env (a serial robot's also needs `port=`).

Import reverses the mapping into a log of the dataset's robot (or `--robot` for data recorded
elsewhere, checked against the dataset's spaces); target_u and touch come from the pose set and
the observation. Both directions check every input first and leave no partial output: export
builds the dataset in a hidden folder and renames it into place (the folders a killed export
left are removed by the next one), import writes a temporary file. Minari's dataset folder
(MINARI_DATASETS_PATH) is checked before Minari touches it, and a dataset's HDF5 file is read
through the same guard as modelac's own files (store/guard.py).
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
from modelac_cli.tasks import check_task, task_of
from modelac_cli.pipeline.interop.gym_env import observation_space
from modelac_cli.pipeline.interop.gym_registration import env_id, register_envs
from modelac_cli.pipeline.rollout import open_log
from modelac_cli.store.atomic import AtomicFile, remove_stale
from modelac_cli.store.episode_log import ExperienceLog, read_log
from modelac_cli.store.guard import probe, reading
from modelac_cli.store.h5io import file_sha256
from modelac_cli.store.outputs import check_outputs

INFO_KEYS = ("duration_s", "robot_time_s", "end_reason", "substeps", "body_pose", "wall_time", "episode", "start_pose", "heading")
REQUIRED_INFO_KEYS = ("duration_s", "robot_time_s", "end_reason", "substeps")
STAGE_PREFIX = ".modelac-export-"
"""An export builds its dataset in ROOT/.modelac-export-PID-NS (hidden: Minari lists no dot folders)."""
TRASH_PREFIX = ".modelac-replaced-"
"""...and moves a dataset it replaces (--force) to ROOT/.modelac-replaced-PID-NS before removing it."""
DATASETS_PATH_VAR = "MINARI_DATASETS_PATH"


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
    """One line unless dataset_id is (namespace/)name-vN, the version included (Minari's pattern
    leaves it optional, then fails on it later)."""
    from minari.dataset.minari_dataset import DATASET_ID_RE

    match = DATASET_ID_RE.fullmatch(dataset_id)
    if match is None or match["version"] is None:
        why = "no version -vN at its end" if match is not None else "not of the form (namespace/)name-vN"
        raise InputError(f"dataset id {dataset_id!r}: {why}; expected e.g. modelac/crawler/random-v0 (letters, digits, - and _, namespaces separated by /)")


def datasets_root(*, writing: bool) -> Path:
    """Minari's dataset folder (MINARI_DATASETS_PATH, default ~/.minari/datasets), made if missing
    as Minari would, or one line naming the variable; with `writing`, it must also take a new
    folder. Checked before any Minari call: each of them makes the folder and would raise there."""
    raw = os.environ.get(DATASETS_PATH_VAR)
    if raw is not None and not raw.strip():
        raise InputError(f"{DATASETS_PATH_VAR} is set but empty: give Minari's dataset folder, or unset it for ~/.minari/datasets")
    root = Path(raw).expanduser() if raw is not None else Path.home() / ".minari" / "datasets"
    name = f"{DATASETS_PATH_VAR}={raw}" if raw is not None else f"Minari's dataset folder {root}"
    if root.exists() and not root.is_dir():
        raise InputError(f"{name}: not a folder (Minari keeps its datasets in a folder)")
    try:
        root.mkdir(parents=True, exist_ok=True)
        if writing:
            probe_dir = root / f"{STAGE_PREFIX}{os.getpid()}-{time.monotonic_ns()}"
            probe_dir.mkdir()
            probe_dir.rmdir()
    except OSError as exc:
        raise InputError(f"{name}: cannot {'write Minari datasets' if writing else 'make the dataset folder'} there ({exc.strerror or exc})") from None
    return root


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
                "start_pose": _reset_row(st["start_pose"][sl], np.nan),  # what relabelling needs (pipeline/relabel.py)
                "heading": _reset_row(st["heading"][sl], np.nan),
            }
            yield EpisodeBuffer(
                id=k, observations=obs, actions=st["action"][sl].astype(np.int64), rewards=st["reward"][sl].astype(np.float64),
                terminations=term, truncations=trunc, infos=infos,
            )
            k += 1


def _robot_metadata(logs: list[ExperienceLog], spec: RobotSpec) -> dict:
    attrs = logs[0].attrs
    keep = ("robot", "robot_folder", "robot_digest", "joint_names", "task", "reward_unit", "poses", "pose_names", "pose_margin", "poses_digest", "poses_file", "obs_dim", "n_actions", "end_reasons")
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
    root = datasets_root(writing=True)
    minari = _minari()
    from minari.storage import get_dataset_path

    target = get_dataset_path(config.dataset_id)
    if target.exists() and not config.force:
        raise InputError(f"dataset {config.dataset_id!r} already exists at {target} (use --force to replace it)")
    for prefix in (STAGE_PREFIX, TRASH_PREFIX):  # what killed exports left behind
        remove_stale(root, prefix)
    register_envs()
    buffers = list(episode_buffers(logs))
    policies = sorted({str(log.attrs.get("policy", "")) for log in logs})
    stage = root / f"{STAGE_PREFIX}{os.getpid()}-{time.monotonic_ns()}"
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
            dataset.storage.update_metadata({**_robot_metadata(logs, spec), "env_spec": _env_spec_json(spec)})
        _publish(stage / config.dataset_id, target, config.dataset_id, root)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return {
        "dataset_id": config.dataset_id, "path": str(target), "robot": spec.name, "episodes": len(buffers),
        "steps": int(sum(len(b.rewards) for b in buffers)), "logs": [str(log.path) for log in logs],
    }


def _env_spec_json(spec: RobotSpec) -> str:
    """The robot's registered Gymnasium env (id, entry point, kwargs, step limit) as Minari stores
    an env spec: given to Minari afterwards, since given as `env` Minari would build the env (a
    serial robot's needs its port)."""
    import gymnasium as gym

    return gym.spec(env_id(spec.name)).to_json()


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
    trash = root / f"{TRASH_PREFIX}{os.getpid()}-{time.monotonic_ns()}"
    if target.exists():
        os.rename(target, trash)
    os.rename(built, target)
    shutil.rmtree(trash, ignore_errors=True)


def _main_data(dataset_id: str) -> Path:
    from minari.storage import get_dataset_path

    return get_dataset_path(dataset_id) / "data" / "main_data.hdf5"


def _load_dataset(dataset_id: str):
    minari = _minari()
    from minari.storage import get_dataset_path

    _check_id(dataset_id)
    datasets_root(writing=False)
    if not get_dataset_path(dataset_id).is_dir():
        raise InputError(f"no local Minari dataset {dataset_id!r} ({DATASETS_PATH_VAR}={os.environ.get(DATASETS_PATH_VAR, '~/.minari/datasets')})")
    main = _main_data(dataset_id)
    if main.is_file():  # an HDF5 dataset: read as guardedly as modelac's own files
        probe(main, "Minari dataset file")
    try:
        return minari.load_dataset(dataset_id)
    except Exception as exc:  # Minari's own checks raise every kind; its metadata.json may be damaged too
        detail = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise InputError(f"dataset {dataset_id!r} at {get_dataset_path(dataset_id)}: cannot be read ({detail})") from None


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
        "start_pose": info("start_pose", [np.nan] * 7, np.float64), "heading": info("heading", [np.nan] * 2, np.float64),
    }


def import_minari(config: ImportConfig, *, command_line: str = "") -> dict:
    """Write a local Minari dataset of a modelac robot as an experience log; returns a summary."""
    out = check_outputs({"--out": config.out}, force=config.force)["--out"]
    dataset = _load_dataset(config.dataset_id)
    spec = _dataset_robot(dataset, config)
    stored = json.loads(dataset.storage.metadata.get("modelac_robot_attrs", "{}") or "{}")
    spec = spec.with_task(check_task(task_of(stored), f"dataset {config.dataset_id!r}'s task"))  # what its rewards were paid for
    unit = dataset.storage.metadata.get("modelac_reward_unit")
    if unit is not None and unit != spec.reward_unit:
        raise InputError(f"dataset {config.dataset_id!r} has rewards in {unit}, robot {spec.name!r} in {spec.reward_unit}")
    with reading(_main_data(config.dataset_id), "Minari dataset file"):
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
