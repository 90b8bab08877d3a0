"""Reading files that may be damaged: every failure becomes one `InputError` line.

Three layers, cheapest first:
- `reading(path, what)`: a context around a reader that turns what the HDF5 library and our own
  decoding raise on damage (OSError, KeyError, RuntimeError, TypeError, ValueError incl. JSON and
  UTF-8 errors, IndexError, MemoryError, OverflowError) into "PATH: damaged WHAT (...)".
- `checked_read(ds, path)`: a dataset's size, as its header claims, bounded by the file's own size
  before reading (an unfiltered dataset cannot hold more bytes than the file; a compressed one at
  most MAX_DEFLATE_RATIO times more), so an edited shape cannot make a read run for ever.
- `probe(path)`: the HDF5 library itself can crash (segmentation fault) or spin on a damaged file,
  where no exception can be caught. A forked child walks the file first: every attribute, every
  dataset's header and chunk index (each chunk inside the file), and the whole content of small
  datasets. A child that dies by a signal or outlives PROBE_TIMEOUT_S means a damaged file; the
  parent then reads only a file whose structure the library got through once.
"""

from __future__ import annotations

import contextlib
import os
import signal
import time
from pathlib import Path

import h5py
import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.store.h5io import attr_str, open_h5

MAX_DEFLATE_RATIO = 1100
"""zlib cannot expand data by more than about 1032:1, so no gzip dataset holds more."""
PROBE_TIMEOUT_S = 4.0
"""The probe of any intact modelac file takes milliseconds; one that runs longer is stuck."""
PROBE_FULL_READ_BYTES = 1 << 20
"""Datasets up to this size are read whole by the probe (all of a snapshot, all of a small log)."""

DAMAGE = (OSError, KeyError, RuntimeError, TypeError, ValueError, IndexError, MemoryError, OverflowError)


@contextlib.contextmanager
def reading(path: str | Path, what: str):
    """Turn a damaged file's exceptions into one line naming the file."""
    try:
        yield
    except InputError:
        raise
    except DAMAGE as exc:
        detail = " ".join(str(exc).split())[:160] or type(exc).__name__
        raise InputError(f"{path}: damaged {what} ({detail})") from None


def file_kind(path: str | Path) -> str:
    """The `kind` attribute of a modelac file, or one line for anything else."""
    probe(path, "HDF5 file")
    with reading(path, "HDF5 file"), open_h5(path) as f:
        kind = attr_str(f, "kind")
    if kind is None:
        raise InputError(f"{path}: an HDF5 file but not a modelac file (no 'kind' attribute)")
    return kind


def _limit(obj, file_size: int) -> int:
    """Most bytes the dataset or attribute can hold, given the file's size."""
    filtered = isinstance(obj, h5py.Dataset) and obj.id.get_create_plist().get_nfilters() > 0
    return file_size * (MAX_DEFLATE_RATIO if filtered else 1)


def checked_read(ds: h5py.Dataset, path: str | Path, rows: int | None = None) -> np.ndarray:
    """ds[()] (or its first `rows` rows), refused when the header claims more than the file holds."""
    shape = ds.shape if rows is None else (rows, *ds.shape[1:])
    nbytes = int(np.prod(shape, dtype=np.float64) * ds.dtype.itemsize)
    if nbytes > _limit(ds, Path(path).stat().st_size):
        raise InputError(f"{path}: damaged file ({ds.name} claims {nbytes} bytes, more than the file holds)")
    return ds[()] if rows is None else ds[:rows]


def checked_attr(obj, key: str, path: str | Path, file_size: int):
    """obj.attrs[key], refused when its header claims more bytes than the file holds."""
    aid = obj.attrs.get_id(key)
    if int(np.prod(aid.shape or (), dtype=np.float64) * aid.dtype.itemsize) > file_size:
        raise InputError(f"{path}: damaged file (attribute {key!r} claims more bytes than the file holds)")
    return obj.attrs[key]


def _walk(path: Path) -> None:
    """Touch everything a reader will: attributes, dataset headers, chunk indexes, small datasets."""
    size = path.stat().st_size
    with open_h5(path) as f:
        objects = [f]
        f.visititems(lambda name, obj: objects.append(obj))
        for obj in objects:
            for key in obj.attrs:
                checked_attr(obj, key, path, size)
            if not isinstance(obj, h5py.Dataset):
                continue
            nbytes = obj.size * obj.dtype.itemsize
            if nbytes > _limit(obj, size):
                raise InputError("too large")
            if obj.chunks is not None:
                def check_chunk(info):
                    if info.byte_offset + info.size > size:
                        raise InputError("chunk outside the file")
                obj.id.chunk_iter(check_chunk)
            if nbytes <= PROBE_FULL_READ_BYTES:
                obj[()]


def probe(path: str | Path, what: str) -> None:
    """Walk the file in a forked child; raise one line if the walk crashed or hung. A walk that
    ended with an ordinary exception passes: the parent's own read then reports it precisely."""
    path = Path(path)
    pid = os.fork()
    if pid == 0:  # the child: never return into the caller's code
        code = 0
        try:
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            _walk(path)
        except BaseException:  # noqa: BLE001 - the parent's read says what went wrong
            code = 1
        finally:
            os._exit(code)
    status = _wait(pid, PROBE_TIMEOUT_S)
    if status is None:
        raise InputError(f"{path}: damaged {what} (the HDF5 library hung reading it)")
    if os.WIFSIGNALED(status):
        raise InputError(f"{path}: damaged {what} (the HDF5 library crashed reading it: signal {os.WTERMSIG(status)})")


def _wait(pid: int, timeout_s: float) -> int | None:
    """The child's exit status, or None after killing a child that outlived timeout_s."""
    deadline = time.monotonic() + timeout_s
    delay = 0.0005
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return status
            if time.monotonic() > deadline:
                break
            time.sleep(delay)
            delay = min(delay * 2, 0.02)
    except BaseException:  # Ctrl-C while waiting: leave no child behind
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        raise
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return None
