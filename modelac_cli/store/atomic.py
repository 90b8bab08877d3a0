"""Writing a file all at once: filled under a temporary name beside it, then renamed over it, so a
reader sees the old file or the whole new one, never a part of it (DESIGN 3: crash safety). Every
file modelac writes whole (snapshots, rewritten logs, imports, curves, videos, run and experiment
state) goes through AtomicFile."""

from __future__ import annotations

import glob
import itertools
import os
import re
import shutil
from pathlib import Path

_serial = itertools.count()
"""Tells apart the temporary files of one process (threads of one experiment writing one cache)."""


def temp_path(path: Path, suffix: str = "") -> Path:
    """A fresh temporary file beside `path`: .NAME.PID.K.tmp (then `suffix`, for writers that
    choose the format by extension)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{next(_serial)}.tmp{suffix}")


def process_gone(pid: int) -> bool:
    """True when no process `pid` exists (a writer that was killed); False for a live one, ours
    or another user's."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except PermissionError:  # alive, another user's
        return False
    return False


def remove_stale(folder: Path, prefix: str, tail: str = "") -> list[Path]:
    """Remove what killed writers left in `folder`: the files and folders named PREFIX<PID><sep>...
    (matching the glob PREFIX*TAIL) whose process PID is gone. Returns what was removed."""
    removed = []
    for entry in folder.glob(glob.escape(prefix) + "*" + tail):
        digits = re.match(r"\d+", entry.name[len(prefix) :])
        if digits is None or len(digits[0]) == len(entry.name) - len(prefix):
            continue
        pid = int(digits[0])
        if pid == os.getpid() or not process_gone(pid):
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry, ignore_errors=True)
        else:
            entry.unlink(missing_ok=True)
        removed.append(entry)
    return removed


def remove_stale_temps(path: Path) -> None:
    """Remove the temporary files of writers of `path` that were killed (their process is gone)."""
    remove_stale(path.parent, f".{path.name}.", ".tmp*")


class AtomicFile:
    """`path` written whole: fill `tmp`, then `commit()` renames it over `path`; `discard()` drops
    it. As a context manager it yields `tmp` and commits when the block ends without an exception
    (and discards otherwise). Temporary files of killed writers of `path` are removed first."""

    def __init__(self, path: str | Path, *, suffix: str = ""):
        self.path = Path(path)
        remove_stale_temps(self.path)
        self.tmp = temp_path(self.path, suffix)

    def commit(self) -> None:
        os.replace(self.tmp, self.path)

    def discard(self) -> None:
        self.tmp.unlink(missing_ok=True)

    def __enter__(self) -> Path:
        return self.tmp

    def __exit__(self, exc_type, exc, tb) -> None:
        try:
            if exc_type is None:
                self.commit()
        finally:
            self.discard()


def write_text_atomic(path: str | Path, text: str) -> None:
    """`path` holds `text`, or what it held before: never a part of it."""
    with AtomicFile(path) as tmp:
        tmp.write_text(text)
