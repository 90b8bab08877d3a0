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
from modelac_cli.store.h5io import check_kind, open_h5, require_finite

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
    """Write atomically; attrs gains kind, schema_version, version and creation time."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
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
    path = Path(path)
    with open_h5(path) as f:
        check_kind(f, path, schema.SNAPSHOT_KIND, schema.SNAPSHOT_SCHEMA_VERSION, "a snapshot")
        attrs = {k: _decode(v) for k, v in f.attrs.items()}
        groups = {}
        for name, grp in f.items():
            if not isinstance(grp, h5py.Group):
                continue
            content = {k: _decode(v) for k, v in grp.attrs.items()}
            for key, ds in grp.items():
                content[key] = ds[()]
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


def _check(snap: Snapshot) -> None:
    path = snap.path
    rep = _need(snap, "representation", ("points", "center", "scale", "poses_u", "threshold"))
    model = _need(snap, "model", ("s", "a", "s2", "n", "reward_sum", "duration_sum", "n_states", "n_actions"))
    points = np.asarray(rep["points"])
    if points.ndim != 2 or rep["center"].shape != (points.shape[1],) or rep["scale"].shape != (points.shape[1],):
        raise InputError(f"{path}: representation dimensions disagree (points {points.shape}, center {rep['center'].shape})")
    n_states, n_actions = int(model["n_states"]), int(model["n_actions"])
    if n_states != points.shape[0] or rep["poses_u"].shape[0] != n_actions:
        raise InputError(f"{path}: model has {n_states} states x {n_actions} actions, representation {points.shape[0]} x {rep['poses_u'].shape[0]}")
    for group in snap.groups.values():
        for key, value in group.items():
            if isinstance(value, np.ndarray):
                require_finite(key, value, path)
    for key in ("s", "s2"):
        if model[key].size and (model[key].min() < 0 or model[key].max() >= n_states):
            raise InputError(f"{path}: model/{key} out of range [0, {n_states})")
    if model["a"].size and (model["a"].min() < 0 or model["a"].max() >= n_actions):
        raise InputError(f"{path}: model/a out of range [0, {n_actions})")
    if "policy" in snap.groups:
        theta = _need(snap, "policy", ("theta",))["theta"]
        if theta.shape != (n_states, n_actions):
            raise InputError(f"{path}: policy theta is {theta.shape}, expected ({n_states}, {n_actions})")
