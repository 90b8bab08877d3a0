"""Writing a file all at once: filled under a temporary name beside it, then renamed over it, so a
reader sees the old file or the whole new one, never a part of it (DESIGN 3: crash safety). Every
file modelac writes whole (snapshots, rewritten logs, imports, curves, videos, run and experiment
state) goes through AtomicFile."""

from __future__ import annotations

import glob
import itertools
import os
from pathlib import Path

_serial = itertools.count()
"""Tells apart the temporary files of one process (threads of one experiment writing one cache)."""


def temp_path(path: Path, suffix: str = "") -> Path:
    """A fresh temporary file beside `path`: .NAME.PID.K.tmp (then `suffix`, for writers that
    choose the format by extension)."""
    return path.with_name(f".{path.name}.{os.getpid()}.{next(_serial)}.tmp{suffix}")


def remove_stale_temps(path: Path) -> None:
    """Remove the temporary files of writers of `path` that were killed (their process is gone)."""
    for tmp in path.parent.glob(f".{glob.escape(path.name)}.*.tmp*"):
        pid = tmp.name[len(path.name) + 2 :].split(".", 1)[0]
        if not pid.isdigit() or int(pid) == os.getpid():
            continue
        try:
            os.kill(int(pid), 0)
        except ProcessLookupError:
            tmp.unlink(missing_ok=True)
        except PermissionError:  # alive, another user's
            pass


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
