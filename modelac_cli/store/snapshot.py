"""Snapshots: representation, model, and where present policy, values and learner state (DESIGN 3).

Written to a temporary file in the destination folder and renamed over the destination, so a
snapshot on disk is never half-written. Readers check the kind, version, required groups, that
every float is finite, and that the dimensions agree with each other.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from modelac_cli import __version__
from modelac_cli.errors import InputError
from modelac_cli.store import schema
from modelac_cli.store.guard import checked_attrs, checked_read, probe, reading
from modelac_cli.store.h5io import attr_count, check_kind, json_attr, open_h5, remove_stale_temps, require_finite, temp_path

Group = dict
"""name -> numpy array (a dataset) or python scalar/str (an attribute)."""


@dataclass
class Snapshot:
    path: Path | None
    attrs: dict
    groups: dict[str, Group] = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return int(self.groups["representation"]["points"].shape[0])

    @property
    def n_actions(self) -> int:
        return int(self.groups["model"]["n_actions"])

    def has(self, group: str) -> bool:
        return group in self.groups


def write_snapshot(path: str | Path, attrs: dict, groups: dict[str, Group]) -> Path:
    """Write atomically; attrs gains kind, schema_version, version and creation time. A result
    that no reader would accept (NaN or infinite values) is refused with one line instead."""
    path = Path(path)
    for name, content in groups.items():
        for key, value in content.items():
            if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.isfinite(value).all():
                raise InputError(f"{path}: not written, {name}/{key} came out NaN or infinite (a setting too large?)")
    remove_stale_temps(path)
    tmp = temp_path(path)
    try:
        with h5py.File(tmp, "w") as f:
            full = {
                **attrs,
                "kind": schema.SNAPSHOT_KIND,
                "schema_version": schema.SNAPSHOT_SCHEMA_VERSION,
                "modelac_version": __version__,
                "created_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
            }
            for key, value in full.items():
                f.attrs[key] = value
            for name, content in groups.items():
                grp = f.create_group(name)
                for key, value in content.items():
                    if isinstance(value, np.ndarray):
                        grp.create_dataset(key, data=value, compression="gzip" if value.size > 4096 else None)
                    else:
                        grp.attrs[key] = value
        os.replace(tmp, path)
    except OSError as exc:
        raise InputError(f"{path}: cannot write the snapshot ({' '.join(str(exc).split())})") from None
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def _decode(value):
    if isinstance(value, bytes):
        return value.decode("utf-8")
    if isinstance(value, np.generic):
        return value.item()
    return value


def read_snapshot(path: str | Path) -> Snapshot:
    """Read and check a snapshot; any damage gives one InputError line (store/guard.py)."""
    path = Path(path)
    probe(path, "snapshot")
    with reading(path, "snapshot"):
        with open_h5(path) as f:
            check_kind(f, path, schema.SNAPSHOT_KIND, schema.SNAPSHOT_SCHEMA_VERSION, "a snapshot")
            size = path.stat().st_size
            attrs = {k: _decode(v) for k, v in checked_attrs(f, path, size).items()}
            groups = {}
            for name, grp in f.items():
                if not isinstance(grp, h5py.Group):
                    continue
                content = {k: _decode(v) for k, v in checked_attrs(grp, path, size).items()}
                for key, ds in grp.items():
                    if not isinstance(ds, h5py.Dataset):
                        raise InputError(f"{path}: {name}/{key} is not a dataset")
                    content[key] = checked_read(ds, path)
                groups[name] = content
        snap = Snapshot(path, attrs, groups)
        _check(snap)
    return snap


def _need(snap: Snapshot, group: str, keys: tuple[str, ...]) -> Group:
    if group not in snap.groups:
        raise InputError(f"{snap.path}: snapshot lacks its {group} group")
    content = snap.groups[group]
    for key in keys:
        if key not in content:
            raise InputError(f"{snap.path}: snapshot lacks {group}/{key}")
    return content


def _array(snap: Snapshot, group: str, key: str, ndim: int, kinds: str) -> np.ndarray:
    value = snap.groups[group][key]
    if not isinstance(value, np.ndarray) or value.ndim != ndim or value.dtype.kind not in kinds:
        raise InputError(f"{snap.path}: {group}/{key} is not a {ndim}-D array of {'integers' if kinds == 'iu' else 'numbers'}")
    return value


def _scalar(snap: Snapshot, group: str, key: str, *, positive: bool = False) -> float:
    value = snap.groups[group][key]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value) or (positive and not value > 0):
        raise InputError(f"{snap.path}: {group}/{key} is {value!r}, not a {'positive ' if positive else ''}finite number")
    return float(value)


def _json(snap: Snapshot, group: str, key: str) -> None:
    if key in snap.groups[group]:
        json_attr(snap.groups[group], key, snap.path, None)


def _check(snap: Snapshot) -> None:
    path, size = snap.path, snap.path.stat().st_size if snap.path else 0
    _need(snap, "representation", ("points", "center", "scale", "poses_u", "threshold"))
    model = _need(snap, "model", ("s", "a", "s2", "n", "reward_sum", "duration_sum", "n_states", "n_actions"))
    points = _array(snap, "representation", "points", 2, "f")
    center, scale = (_array(snap, "representation", k, 1, "f") for k in ("center", "scale"))
    poses = _array(snap, "representation", "poses_u", 2, "f")
    _scalar(snap, "representation", "threshold", positive=True)
    if center.shape != (points.shape[1],) or scale.shape != (points.shape[1],):
        raise InputError(f"{path}: representation dimensions disagree (points {points.shape}, center {center.shape})")
    n_states = attr_count(model["n_states"], "model/n_states", path, size)
    n_actions = attr_count(model["n_actions"], "model/n_actions", path, size)
    if n_states != points.shape[0] or poses.shape[0] != n_actions:
        raise InputError(f"{path}: model has {n_states} states x {n_actions} actions, representation {points.shape[0]} x {poses.shape[0]}")
    coo = {k: _array(snap, "model", k, 1, "iu" if k in ("s", "a", "s2", "n") else "f") for k in ("s", "a", "s2", "n", "reward_sum", "duration_sum")}
    if len({v.shape for v in coo.values()}) != 1:
        raise InputError(f"{path}: the model's arrays differ in length")
    for group in snap.groups.values():
        for key, value in group.items():
            if isinstance(value, np.ndarray):
                require_finite(key, value, path)
    for key, bound in (("s", n_states), ("s2", n_states), ("a", n_actions)):
        if coo[key].size and (coo[key].min() < 0 or coo[key].max() >= bound):
            raise InputError(f"{path}: model/{key} out of range [0, {bound})")
    if coo["n"].size and coo["n"].min() < 1:
        raise InputError(f"{path}: model/n holds counts below 1")
    if "policy" in snap.groups:
        _need(snap, "policy", ("theta",))
        theta = _array(snap, "policy", "theta", 2, "f")
        if theta.shape != (n_states, n_actions):
            raise InputError(f"{path}: policy theta is {theta.shape}, expected ({n_states}, {n_actions})")
        if "temperature" in snap.groups["policy"]:
            _scalar(snap, "policy", "temperature", positive=True)
    if "values" in snap.groups:
        for key, shape in (("V", (n_states,)), ("Q", (n_states, n_actions))):
            if key in snap.groups["values"] and getattr(snap.groups["values"][key], "shape", None) != shape:
                raise InputError(f"{path}: values/{key} is not of shape {shape}")
    if "progress" in snap.groups:
        _need(snap, "progress", ("step", "rng_state", "curve"))
        attr_count(snap.groups["progress"]["step"], "progress/step", path, 2**62)
        for key in ("rng_state", "curve", "curve_state"):
            _json(snap, "progress", key)
    if "history" in snap.groups:
        _json(snap, "history", "rounds")
    for key in ("config", "inputs"):
        json_attr(snap.attrs, key, path, None)
