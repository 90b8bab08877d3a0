"""Opening modelac's HDF5 files with one clear error for anything that is not one of ours."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import h5py
import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.store.outputs import check_output, check_writable_folder, same_file  # noqa: F401  (kept importable from here)


def open_h5(path: str | Path) -> h5py.File:
    """Open an HDF5 file read-only. A log whose writer was killed is still flagged as open for
    writing; SWMR read mode opens it as of its last flush."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"{path}: no such file")
    if path.is_dir():
        raise InputError(f"{path}: is a folder, not a file")
    if path.stat().st_size == 0:
        raise InputError(f"{path}: empty file, not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except OSError as exc:
        msg = str(exc)
        if "already open for write" in msg or "consistency flags" in msg:
            try:
                return h5py.File(path, "r", swmr=True)
            except OSError as exc2:
                msg = str(exc2)
        if "signature" in msg:
            raise InputError(f"{path}: not an HDF5 file") from None
        if "truncated" in msg or "eof" in msg:
            raise InputError(f"{path}: truncated or damaged HDF5 file") from None
        raise InputError(f"{path}: cannot open as HDF5 ({msg.splitlines()[0]})") from None


def attr_str(f: h5py.File | h5py.Group, key: str, default: str | None = None) -> str | None:
    value = f.attrs.get(key, default)
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return None if value is None else str(value)


def attr_count(value, key: str, path: str | Path, most: int) -> int:
    """An attribute that counts something: a whole number in [0, most] (most: a bound the file
    implies, e.g. its size), or one line naming the attribute."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or not 0 <= int(value) <= most:
        raise InputError(f"{path}: attribute {key!r} is {value!r}, not a count")
    return int(value)


def json_attr(attrs: dict, key: str, path: str | Path | None, default):
    """A JSON attribute decoded, or one line naming the attribute."""
    value = attrs.get(key)
    if value is None:
        return default
    try:
        return json.loads(value)
    except (TypeError, ValueError):
        raise InputError(f"{path}: attribute {key!r} is not valid JSON") from None


def check_kind(f: h5py.File, path: str | Path, kind: str, version: int, what: str) -> None:
    """Raise one line unless the file is `kind` at schema `version`."""
    found = attr_str(f, "kind")
    if found is None:
        raise InputError(f"{path}: an HDF5 file but not a modelac file (no 'kind' attribute)")
    if found != kind:
        raise InputError(f"{path}: is a modelac {found}, not {what}")
    try:
        found_version = int(f.attrs.get("schema_version", -1))
    except (TypeError, ValueError):
        found_version = -1
    if found_version != version:
        raise InputError(f"{path}: {what} schema version {found_version}, this modelac reads version {version}")


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def require_finite(name: str, array: np.ndarray, path: str | Path) -> None:
    if array.dtype.kind == "f" and not np.all(np.isfinite(array)):
        bad = int(np.argmax((~np.isfinite(array.reshape(len(array), -1))).any(axis=1))) if array.ndim else 0
        raise InputError(f"{path}: {name} holds NaN or infinite values (first at row {bad})")


def to_json(value) -> str:
    return json.dumps(value, sort_keys=True, default=str)


def check_output_path(out: str | Path, *, overwrite: bool = False, hint: str = "choose another name", inputs=()) -> Path:
    """One output file by the rule of store/outputs.py (overwrite: as --force)."""
    return check_output(out, force=overwrite, hint=hint, inputs=inputs)
