"""Snapshots: representation, model, and where present policy, values and learner state (DESIGN 3).

Written to a temporary file in the destination folder and renamed over the destination, so a
snapshot on disk is never half-written. Readers check the kind, version, required groups, that
every float is finite, and that the dimensions agree with each other.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import h5py
import numpy as np

from modelac_cli import __version__
from modelac_cli.errors import InputError
from modelac_cli.store import schema
from modelac_cli.store.guard import checked_attrs, checked_read, probe, reading
from modelac_cli.store.atomic import AtomicFile
from modelac_cli.store.h5io import attr_count, check_kind, json_attr, open_h5, require_finite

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


def write_snapshot(path: str | Path, attrs: dict, groups: dict[str, Group]) -> Path:
    """Write atomically; attrs gains kind, schema_version, version and creation time. A result
    that no reader would accept (NaN or infinite values) is refused with one line instead."""
    path = Path(path)
    for name, content in groups.items():
        for key, value in content.items():
            if isinstance(value, np.ndarray) and value.dtype.kind == "f" and not np.isfinite(value).all():
                raise InputError(f"{path}: not written, {name}/{key} came out NaN or infinite (a setting too large?)")
    _check_listed(groups)
    try:
        with AtomicFile(path) as tmp, h5py.File(tmp, "w") as f:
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
    except OSError as exc:
        raise InputError(f"{path}: cannot write the snapshot ({' '.join(str(exc).split())})") from None
    return path


def _check_listed(groups: dict[str, Group]) -> None:
    """Every group and member a writer hands over is one schema.SNAPSHOT_GROUPS lists, and each
    listed dataset is an array: anything else is a bug in the writer (ValueError)."""
    for name, content in groups.items():
        layout = schema.SNAPSHOT_GROUPS.get(name)
        if layout is None:
            raise ValueError(f"snapshot group {name!r} is not in store/schema.py SNAPSHOT_GROUPS")
        for key, value in content.items():
            member = layout.members.get(key)
            if member is None and not layout.open:
                raise ValueError(f"snapshot member {name}/{key} is not in store/schema.py SNAPSHOT_GROUPS")
            if member is not None and (member.kind == "array") != isinstance(value, np.ndarray):
                raise ValueError(f"snapshot member {name}/{key}: store/schema.py has it as {member.kind}")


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


def _array(snap: Snapshot, group: str, key: str, ndim: int, kinds: str) -> np.ndarray:
    value = snap.groups[group][key]
    if not isinstance(value, np.ndarray) or value.ndim != ndim or value.dtype.kind not in kinds:
        raise InputError(f"{snap.path}: {group}/{key} is not a {ndim}-D array of {'integers' if kinds in ('iu', 'u') else 'numbers'}")
    return value


def _scalar(snap: Snapshot, group: str, key: str, *, positive: bool = False) -> float:
    value = snap.groups[group][key]
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, float, np.integer, np.floating)) or not np.isfinite(value) or (positive and not value > 0):
        raise InputError(f"{snap.path}: {group}/{key} is {value!r}, not a {'positive ' if positive else ''}finite number")
    return float(value)


def _member(snap: Snapshot, group: str, key: str, member: schema.Member, size: int) -> None:
    """One member against its entry in schema.SNAPSHOT_GROUPS."""
    value, name = snap.groups[group][key], f"{group}/{key}"
    if member.kind == "array":
        _array(snap, group, key, member.ndim, member.dtypes)
    elif member.kind in ("number", "positive"):
        _scalar(snap, group, key, positive=member.kind == "positive")
    elif member.kind in ("count", "step", "flag"):
        attr_count(value, name, snap.path, {"count": size, "step": 2**62, "flag": 1}[member.kind])
    elif member.kind == "json":
        json_attr(snap.groups[group], key, snap.path, None)
    elif member.kind == "text" and not isinstance(value, str):
        raise InputError(f"{snap.path}: attribute {name!r} is {value!r}, not text")
    elif member.kind == "any" and isinstance(value, np.ndarray):
        raise InputError(f"{snap.path}: {name} is a dataset, not an attribute")


def _check_members(snap: Snapshot, size: int) -> None:
    """Every group and member schema.SNAPSHOT_GROUPS lists: the required ones there (all of them
    first), then each of the right kind."""
    for name, layout in schema.SNAPSHOT_GROUPS.items():
        if name not in snap.groups:
            if layout.required:
                raise InputError(f"{snap.path}: snapshot lacks its {name} group")
            continue
        for key, member in layout.members.items():
            if member.required and key not in snap.groups[name]:
                raise InputError(f"{snap.path}: snapshot lacks {name}/{key}")
    for name, layout in schema.SNAPSHOT_GROUPS.items():
        for key, member in layout.members.items():
            if key in snap.groups.get(name, {}):
                _member(snap, name, key, member, size)


def _check(snap: Snapshot) -> None:
    """The layout (schema.SNAPSHOT_GROUPS), then what the table cannot say: dimensions that agree
    with each other, finite values, indices in range."""
    path, size = snap.path, snap.path.stat().st_size if snap.path else 0
    _check_members(snap, size)
    rep, model = snap.groups["representation"], snap.groups["model"]
    points, center, scale, poses = rep["points"], rep["center"], rep["scale"], rep["poses_u"]
    if center.shape != (points.shape[1],) or scale.shape != (points.shape[1],):
        raise InputError(f"{path}: representation dimensions disagree (points {points.shape}, center {center.shape})")
    n_states, n_actions = int(model["n_states"]), int(model["n_actions"])
    per_point = poses.shape[0] + 1 if int(rep.get("prev_pose", 0)) else 1  # train --prev-pose: a state per point and previous pose
    if n_states != points.shape[0] * per_point or poses.shape[0] != n_actions:
        raise InputError(f"{path}: model has {n_states} states x {n_actions} actions, representation {points.shape[0]} x {poses.shape[0]}"
                         + (" (x the previous pose)" if per_point > 1 else ""))
    coo = {k: model[k] for k in ("s", "a", "s2", "n", "reward_sum", "duration_sum")}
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
    if "policy" in snap.groups and snap.groups["policy"]["theta"].shape != (n_states, n_actions):
        raise InputError(f"{path}: policy theta is {snap.groups['policy']['theta'].shape}, expected ({n_states}, {n_actions})")
    values = snap.groups.get("values", {})
    for key, shape in (("V", (n_states,)), ("Q", (n_states, n_actions)), ("greedy", (n_states,))):
        if key in values and values[key].shape != shape:
            raise InputError(f"{path}: values/{key} is not of shape {shape}")
    support = snap.groups.get("support", {})
    for key in ("visits", "supported", "penalty_applied"):
        if key in support and support[key].shape != (n_states, n_actions):
            raise InputError(f"{path}: support/{key} is not of shape {(n_states, n_actions)}")
    for key in ("config", "inputs"):
        json_attr(snap.attrs, key, path, None)
