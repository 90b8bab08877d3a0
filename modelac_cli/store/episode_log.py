"""Experience logs: the crash-safe on-disk store of decision steps (DESIGN 3; format in schema.py).

The writer keeps steps in memory and flushes them at least every `flush_interval_s` of wall time.
The file is opened in SWMR mode (HDF5 single-writer/multiple-reader): its metadata is always
consistent on disk, so a writer killed at any moment leaves a file that opens and holds every step
up to the last completed flush (`meta/n_committed`).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from modelac_cli import __version__
from modelac_cli.errors import InputError
from modelac_cli.tasks import task_of
from modelac_cli.store import schema
from modelac_cli.store.guard import checked_attrs, checked_read, probe, reading
from modelac_cli.store.atomic import AtomicFile
from modelac_cli.store.h5io import attr_count, check_kind, json_attr, open_h5, require_finite, to_json

log = logging.getLogger("modelac.store")

CHUNK_ROWS = 1024
DEFAULT_FLUSH_INTERVAL_S = 0.5


@dataclass
class ExperienceLog:
    """A log read into memory: `attrs` the root attributes, `steps` name -> (N, ...) array."""

    path: Path
    attrs: dict
    steps: dict[str, np.ndarray]

    @property
    def n_steps(self) -> int:
        return int(len(self.steps["action"]))

    @property
    def runs(self) -> list[dict]:
        return json_attr(self.attrs, "runs", self.path, [])

    def attr(self, key: str, default=None):
        return self.attrs.get(key, default)


def _create_layout(f: h5py.File, n_joints: int, obs_dim: int) -> None:
    grp = f.create_group(schema.STEPS_GROUP)
    for name, (shape, dtype, meaning) in schema.step_fields(n_joints, obs_dim).items():
        ds = grp.create_dataset(
            name, shape=(0, *shape), maxshape=(None, *shape), chunks=(CHUNK_ROWS, *shape), dtype=dtype
        )
        ds.attrs["meaning"] = meaning
    f.create_dataset(schema.COMMITTED, data=np.zeros(1, dtype=np.int64))


class LogWriter:
    """Append decision steps to a new or existing experience log.

    robot_attrs: RobotSpec.to_attrs(); run: dict with seed, policy, command_line, config (JSON-able).
    With append=True the existing log (same robot and pose set) is rewritten once into a fresh file
    that then receives the new steps; episode ids continue after the log's last one.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        robot_attrs: dict,
        n_joints: int,
        obs_dim: int,
        n_actions: int,
        end_reasons: tuple[str, ...],
        run: dict,
        append: bool = False,
        flush_interval_s: float = DEFAULT_FLUSH_INTERVAL_S,
    ):
        self.path = Path(path)
        self.flush_interval_s = flush_interval_s
        self.fields = schema.step_fields(n_joints, obs_dim)
        self._buffer: dict[str, list] = {name: [] for name in self.fields}
        self._unknown = {name: np.full(self.fields[name][0], np.nan) for name in schema.LATER_STEP_FIELDS}
        self._last_flush = time.monotonic()
        self.first_episode = 0
        base_attrs = {
            "kind": schema.LOG_KIND,
            "schema_version": schema.LOG_SCHEMA_VERSION,
            "modelac_version": __version__,
            **robot_attrs,
            "obs_dim": obs_dim,
            "n_actions": n_actions,
            "end_reasons": ",".join(end_reasons),
        }
        run_entry = {**run, "start_step": 0, "started_utc": _now()}
        if append:
            old = read_log(self.path)
            for key in ("robot", "poses"):
                if old.attrs.get(key) != base_attrs[key]:
                    raise InputError(
                        f"{self.path}: cannot append, the log's {key} is {old.attrs.get(key)!r}, this run's is {base_attrs[key]!r}"
                    )
            if task_of(old.attrs) != task_of(base_attrs):
                raise InputError(f"{self.path}: cannot append, the log's rewards are for the task {task_of(old.attrs)!r}, "
                                 f"this run's for {task_of(base_attrs)!r}")
            run_entry["start_step"] = old.n_steps
            self.first_episode = int(old.steps["episode"].max()) + 1 if old.n_steps else 0
            attrs = dict(old.attrs)
            attrs["runs"] = to_json(old.runs + [run_entry])
            attrs["modelac_version"] = __version__
            self._rewrite(old, attrs, n_joints, obs_dim)
            self._file = h5py.File(self.path, "r+", libver="latest")
        else:
            attrs = {
                **base_attrs,
                "seed": run.get("seed", -1),
                "policy": str(run.get("policy", "")),
                "command_line": str(run.get("command_line", "")),
                "config": to_json(run.get("config", {})),
                "runs": to_json([run_entry]),
                "created_utc": run_entry["started_utc"],
            }
            try:
                self._file = h5py.File(self.path, "w-", libver="latest")
            except OSError as exc:
                raise InputError(f"{self.path}: cannot create the log ({' '.join(str(exc).split())})") from None
            for key, value in attrs.items():
                self._file.attrs[key] = value
            _create_layout(self._file, n_joints, obs_dim)
        self._steps = self._file[schema.STEPS_GROUP]
        self._committed = self._file[schema.COMMITTED]
        self.n_written = int(self._committed[0])
        self._file.flush()
        self._file.swmr_mode = True

    def _rewrite(self, old: ExperienceLog, attrs: dict, n_joints: int, obs_dim: int) -> None:
        """Copy the committed rows of `old` into a fresh file and rename it over the original: the
        result is closed cleanly (SWMR flags clear) and holds exactly what the old log held."""
        with AtomicFile(self.path) as tmp, h5py.File(tmp, "w", libver="latest") as f:
            for key, value in attrs.items():
                f.attrs[key] = value
            _create_layout(f, n_joints, obs_dim)
            n = old.n_steps
            for name in self.fields:
                ds = f[schema.STEPS_GROUP][name]
                ds.resize(n, axis=0)
                ds[:] = old.steps[name]
            f[schema.COMMITTED][0] = n

    def add(self, **row) -> None:
        """One decision step; keys are the step fields of schema.step_fields (those added later,
        schema.LATER_STEP_FIELDS, may be left out: unknown, NaN)."""
        for name in self.fields:
            self._buffer[name].append(row[name] if name in row or name not in schema.LATER_STEP_FIELDS else self._unknown[name])
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self.flush()

    def add_batch(self, **columns) -> None:
        """Many decision steps at once (synthetic or converted data): every step field as an
        (n, ...) array. Buffered rows are written first; the batch is committed at once."""
        self.flush()
        n = len(columns["action"])
        if n:
            self._write({name: columns[name] if name in columns or name not in schema.LATER_STEP_FIELDS
                         else np.broadcast_to(self._unknown[name], (n, *self._unknown[name].shape)) for name in self.fields}, n)

    def flush(self) -> None:
        """Write buffered rows, flush them to disk, then advance meta/n_committed and flush again."""
        pending = len(self._buffer["action"])
        self._last_flush = time.monotonic()
        if pending == 0:
            return
        self._write(self._buffer, pending)
        for rows in self._buffer.values():
            rows.clear()

    def _write(self, columns: dict, pending: int) -> None:
        n0 = self.n_written
        for name, (shape, dtype, _) in self.fields.items():
            ds = self._steps[name]
            ds.resize(n0 + pending, axis=0)
            ds[n0:] = np.asarray(columns[name], dtype=dtype).reshape(pending, *shape)
        self._file.flush()
        self.n_written = n0 + pending
        self._committed[0] = self.n_written
        self._file.flush()
        log.debug("flushed %d steps to %s", self.n_written, self.path)

    def close(self) -> None:
        if getattr(self, "_file", None) is None:
            return
        try:
            self.flush()
        finally:
            self._file.close()
            self._file = None

    def __enter__(self) -> "LogWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _now() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def read_log(path: str | Path, *, obs_dim: int | None = None, n_actions: int | None = None, fields=None) -> ExperienceLog:
    """Read and check an experience log: kind, version, complete datasets, finite values, ranges,
    and (when given) the robot's observation dimension and number of actions. `fields`: read
    only these step fields (and `action`), e.g. to quantise a large log without its poses.
    Any damage gives one InputError line (store/guard.py)."""
    path = Path(path)
    probe(path, "experience log")
    with reading(path, "experience log"), open_h5(path) as f:
        check_kind(f, path, schema.LOG_KIND, schema.LOG_SCHEMA_VERSION, "an experience log")
        attrs, n_joints, steps = _read_steps(f, path, fields)
    file_obs_dim, file_actions = attrs["obs_dim"], attrs["n_actions"]
    if obs_dim is not None and obs_dim != file_obs_dim:
        raise InputError(f"{path}: observations have {file_obs_dim} dimensions, the robot has {obs_dim}")
    if n_actions is not None and n_actions != file_actions:
        raise InputError(f"{path}: log has {file_actions} actions, the pose set has {n_actions}")
    _check_steps(path, attrs, steps)
    return ExperienceLog(path, attrs, steps)


def _read_steps(f: h5py.File, path: Path, fields) -> tuple[dict, int, dict]:
    size = path.stat().st_size
    attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in checked_attrs(f, path, size).items()}
    for key in ("obs_dim", "n_actions", "robot", "poses", "joint_names", "end_reasons"):
        if key not in attrs:
            raise InputError(f"{path}: experience log lacks the attribute {key!r}")
    for key in ("robot", "poses", "joint_names", "end_reasons"):
        if not isinstance(attrs[key], str):
            raise InputError(f"{path}: experience log attribute {key!r} is not a string")
    for key in ("obs_dim", "n_actions"):
        attrs[key] = attr_count(attrs[key], key, path, size)
    n_joints = len(attrs["joint_names"].split(","))
    if schema.STEPS_GROUP not in f or schema.COMMITTED not in f:
        raise InputError(f"{path}: experience log lacks its steps")
    committed = f[schema.COMMITTED]
    if committed.shape != (1,) or committed.dtype.kind not in "iu":
        raise InputError(f"{path}: {schema.COMMITTED} is not one integer")
    n = int(committed[0])
    if n < 0:
        raise InputError(f"{path}: {schema.COMMITTED} is negative ({n})")
    steps = {}
    wanted = None if fields is None else {"action", *fields}
    group = f[schema.STEPS_GROUP]
    for name, (shape, dtype, _) in schema.step_fields(n_joints, attrs["obs_dim"]).items():
        if wanted is not None and name not in wanted:
            continue
        if name in schema.LATER_STEP_FIELDS and name not in group:
            steps[name] = np.full((n, *shape), np.nan, dtype=dtype)
            continue
        if name not in group or not isinstance(group[name], h5py.Dataset):
            raise InputError(f"{path}: experience log lacks steps/{name}")
        ds = group[name]
        if ds.shape[1:] != shape or ds.shape[0] < n or ds.dtype.kind != dtype.kind:
            raise InputError(f"{path}: steps/{name} is {ds.dtype} {ds.shape}, expected {dtype} ({n}, {', '.join(map(str, shape))})")
        steps[name] = checked_read(ds, path, rows=n)
    return attrs, n_joints, steps


def _check_steps(path: Path, attrs: dict, steps: dict) -> None:
    for name in ("obs", "next_obs", "reward", "duration_s", "target_u"):
        if name in steps:
            require_finite(name, steps[name], path)
    n = len(steps["action"])
    file_actions = attrs["n_actions"]
    if n and (steps["action"].min() < 0 or steps["action"].max() >= file_actions):
        raise InputError(f"{path}: action index out of range [0, {file_actions})")
    if n and "duration_s" in steps and steps["duration_s"].min() < 0:
        raise InputError(f"{path}: negative step duration")
    n_reasons = len(attrs["end_reasons"].split(","))
    if n and "end_reason" in steps and (steps["end_reason"].min() < 0 or steps["end_reason"].max() >= n_reasons):
        raise InputError(f"{path}: end reason out of range [0, {n_reasons})")
    if n and "episode" in steps and steps["episode"].min() < 0:
        raise InputError(f"{path}: negative episode id")
