"""Reading files that may be damaged: every failure becomes one `InputError` line.

Three layers, cheapest first:
- `reading(path, what)`: a context around a reader that turns what the HDF5 library and our own
  decoding raise on damage (OSError, KeyError, RuntimeError, TypeError, ValueError incl. JSON and
  UTF-8 errors, IndexError, MemoryError, OverflowError) into "PATH: damaged WHAT (...)".
- `checked_read(ds, path)`: a dataset's size, as its header claims, bounded by the file's own size
  before reading (an unfiltered dataset cannot hold more bytes than the file; a compressed one at
  most MAX_DEFLATE_RATIO times more), so an edited shape cannot make a read run for ever.
- `probe(path)`: the HDF5 library itself can crash (segmentation fault) or spin on a damaged
  file, and no exception can be caught there, so a forked child walks the file first. A child
  that dies by a signal means a damaged file; the parent then reads only a file whose structure
  the library got through once. A hang is told by the CPU time the walk spends, never by the wall
  clock (a loaded machine or a large file must not make an intact file look damaged, issue 29):
  the kernel stops a child that used more than `probe_cpu_limit_s(size)` seconds of CPU (a hung
  read spins at full speed), and the parent gives up on a child that spent PROBE_WALL_TIMEOUT_S
  without ending, which only a child blocked outside the CPU reaches. The child dies with the
  process that forked it (PR_SET_PDEATHSIG on Linux; its own alarm and CPU limit elsewhere), so a
  killed command leaves no child spinning behind. Our snapshots use HDF5's older
  format, whose metadata carry no checksums: the child touches everything a reader will (the
  file's and groups' attributes, every dataset's header and whole chunk index, walked by the
  library in C, and the whole content of small datasets). Our logs use the newer format, where
  every piece of metadata carries a checksum that the library checks before using it, except the
  global heap that holds string attributes (one flipped bit in a string's length there made 20 of
  33,334 mutated logs spin for ever, issue 14): the child reads only the attributes of the file
  and its groups, which keeps the probe of a large log at a few milliseconds. Either walk goes on
  past whatever raises, so that an early exception cannot hide a later crash or hang. The child
  may use PROBE_MEMORY_BYTES more than it started with (and the file's size): a damaged length
  can make the library allocate gigabytes, slowly, before it fails (2 GB and 3 s for one string
  attribute, issue 14), and a child that runs out of that memory means a damaged file too.
  `probed_once(path)` probes once for a block of several reads of the same file (`inspect`).
"""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import faulthandler
import math
import os
import resource
import select
import signal
import time
from pathlib import Path

import h5py
import numpy as np
from h5py._objects import phil as h5py_lock

from modelac_cli.errors import InputError
from modelac_cli.store.h5io import attr_str, open_h5

MAX_DEFLATE_RATIO = 1100
"""zlib cannot expand data by more than about 1032:1, so no gzip dataset holds more."""
PROBE_CPU_S = 2
"""CPU seconds the probe's child may spend on a file of any size: the walk of an intact snapshot
or log takes milliseconds of CPU, a hung read spins until the kernel stops it (SIGXCPU)."""
PROBE_BYTES_PER_CPU_S = 64 << 20
"""And one CPU second more per 64 MB of file: what the walk reads grows with the file (chunk
indexes, small datasets), so the bound follows what it reads, not the wall clock."""
PROBE_WALL_TIMEOUT_S = 120.0
"""Wall seconds after which the parent kills a child that has neither ended nor been stopped for
its CPU time: only a child blocked outside the CPU gets there (a loaded machine slows an intact
walk by a factor of a few, not from milliseconds to minutes)."""
PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal the kernel sends a process when the thread that forked it ends."""
PROBE_MEMORY_BYTES = 1 << 28
"""Memory the probe's child may take beyond its own and the file's size (256 MB): far more than
a walk of an intact file needs."""
READ_BY_NAME = ("kind", "schema_version")
"""Root attributes that readers read by name (`file_kind`, `check_kind`): the walk reads them so
too, also when listing the attributes fails (a damaged list can hide one the library crashes on)."""
PROBE_OUT_OF_MEMORY = 3
"""The child's exit code when the library ran out of that memory."""
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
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
    """Most bytes the dataset can hold, given the file's size."""
    filtered = isinstance(obj, h5py.Dataset) and obj.id.get_create_plist().get_nfilters() > 0
    return file_size * (MAX_DEFLATE_RATIO if filtered else 1)


def checked_read(ds: h5py.Dataset, path: str | Path, rows: int | None = None) -> np.ndarray:
    """ds[()] (or its first `rows` rows), refused when the header claims more than the file holds."""
    shape = ds.shape if rows is None else (rows, *ds.shape[1:])
    nbytes = int(np.prod(shape, dtype=np.float64) * ds.dtype.itemsize)
    if nbytes > _limit(ds, Path(path).stat().st_size):
        raise InputError(f"{path}: damaged file ({ds.name} claims {nbytes} bytes, more than the file holds)")
    return ds[()] if rows is None else ds[:rows]


def _attr_nbytes(aid) -> int:
    """Bytes an attribute claims (its shape times its item size, as its header says)."""
    return int(np.prod(aid.shape or (), dtype=np.float64) * aid.dtype.itemsize)


def checked_attrs(obj, path: str | Path, file_size: int) -> dict:
    """All of obj's attributes, each refused when its header claims more bytes than the file holds."""
    attrs, out = obj.attrs, {}
    for key in attrs:
        if _attr_nbytes(attrs.get_id(key)) > file_size:
            raise InputError(f"{path}: damaged file (attribute {key!r} claims more bytes than the file holds)")
        out[key] = attrs[key]
    return out


class _OutOfMemory(Exception):
    """The library could not allocate what a damaged length asked for."""


@contextlib.contextmanager
def _skip():
    """Go on past what raises on damage, but not past running out of memory."""
    try:
        yield
    except (*DAMAGE, InputError) as exc:
        if isinstance(exc, MemoryError) or "memory allocation failed" in str(exc):
            raise _OutOfMemory from None


def _walk(path: Path) -> None:
    """Touch what a reader will: the file's and groups' attributes (our readers never read a
    dataset's) and, in a file of the older format, dataset headers, chunk indexes and small
    datasets. What raises is skipped, except running out of memory."""
    size, datasets = path.stat().st_size, not metadata_checksummed(path)
    with open_h5(path) as f:
        objects = [f]
        with _skip():
            f.visititems(lambda name, obj: objects.append(obj))
        for obj in objects:
            with _skip():
                if isinstance(obj, h5py.Dataset):
                    if datasets:
                        _walk_dataset(obj, size)
                    continue
                attrs, keys = obj.attrs, []
                with _skip():
                    keys = list(attrs)
                for key in keys + list(READ_BY_NAME if obj is f else ()):
                    with _skip():
                        if key in attrs and _attr_nbytes(attrs.get_id(key)) <= size:
                            attrs[key]


def _walk_dataset(ds: h5py.Dataset, file_size: int) -> None:
    nbytes = ds.size * ds.dtype.itemsize
    if nbytes > _limit(ds, file_size):
        return
    if ds.chunks is not None:  # walks the whole chunk index, in C
        most = np.prod([-(-n // c) for n, c in zip(ds.shape, ds.chunks)], dtype=np.float64)
        if ds.id.get_num_chunks() > most:
            return
    if nbytes <= PROBE_FULL_READ_BYTES:
        ds[()]


def metadata_checksummed(path: Path) -> bool:
    """True for a file in HDF5's newer format (superblock version 2 or 3, as `libver="latest"`
    writes: our logs), whose metadata, apart from the global heap, carry checksums."""
    try:
        with open(path, "rb") as fh:
            head = fh.read(9)
    except OSError:
        return False
    return len(head) == 9 and head[:8] == HDF5_SIGNATURE and head[8] >= 2


_PROBED: contextvars.ContextVar[Path | None] = contextvars.ContextVar("probed", default=None)


@contextlib.contextmanager
def probed_once(path: str | Path, what: str):
    """Probe path, then let the reads of it inside the block skip their own probes."""
    probe(path, what)
    token = _PROBED.set(Path(path).resolve())
    try:
        yield
    finally:
        _PROBED.reset(token)


def _limit_memory(extra_bytes: int) -> None:
    """Cap this process's address space at its present size plus extra_bytes (Linux; elsewhere
    no cap)."""
    try:
        with open("/proc/self/status") as fh:
            vm_kb = next(int(line.split()[1]) for line in fh if line.startswith("VmSize:"))
    except (OSError, StopIteration, ValueError):
        return
    hard = resource.getrlimit(resource.RLIMIT_AS)[1]
    soft = vm_kb * 1024 + extra_bytes
    resource.setrlimit(resource.RLIMIT_AS, (soft if hard == resource.RLIM_INFINITY else min(soft, hard), hard))


def probe_cpu_limit_s(file_size: int) -> int:
    """CPU seconds the probe of a file of file_size bytes may take (whole seconds: RLIMIT_CPU)."""
    return PROBE_CPU_S + math.ceil(file_size / PROBE_BYTES_PER_CPU_S)


_prctl = None
"""libc's prctl, looked up in the parent (never in a forked child: the dynamic loader is not safe
to enter after fork in a threaded process); False where there is none."""


def _find_prctl():
    global _prctl
    if _prctl is None:
        try:
            _prctl = ctypes.CDLL(None, use_errno=True).prctl
        except (OSError, AttributeError):  # not Linux
            _prctl = False
    return _prctl


def _bound_child(parent: int, cpu_s: int, prctl) -> None:
    """In the probe's child: end with the parent, and within cpu_s CPU seconds of its own."""
    if prctl:
        prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent ended before prctl took effect
        os._exit(1)
    for sig in (signal.SIGXCPU, signal.SIGALRM):
        signal.signal(sig, signal.SIG_DFL)  # both end the process, also inside the library's C code
    resource.setrlimit(resource.RLIMIT_CORE, (0, 0))  # an expected crash writes no core file
    hard = resource.getrlimit(resource.RLIMIT_CPU)[1]
    soft = cpu_s if hard == resource.RLIM_INFINITY else min(cpu_s, hard)
    resource.setrlimit(resource.RLIMIT_CPU, (soft, soft + 1 if hard == resource.RLIM_INFINITY else hard))  # SIGXCPU, then SIGKILL
    signal.alarm(math.ceil(PROBE_WALL_TIMEOUT_S) + 5)  # without prctl: an orphan blocked outside the CPU ends too


def probe(path: str | Path, what: str) -> None:
    """Walk the file in a forked child; raise one line if the walk crashed, hung or ran out of
    memory. A walk that ended with an ordinary exception passes: the parent's own read then
    reports it precisely."""
    path = Path(path)
    if _PROBED.get() == path.resolve():
        return
    parent, prctl = os.getpid(), _find_prctl()
    try:
        cpu_s = probe_cpu_limit_s(path.stat().st_size)
    except OSError:  # the child's walk fails at once; the parent's read says why
        cpu_s = PROBE_CPU_S
    with h5py_lock:  # no other thread of ours is inside HDF5 while we fork (a dask worker runs several)
        pid = os.fork()
    if pid == 0:  # the child: never return into the caller's code
        code = 0
        try:
            _bound_child(parent, cpu_s, prctl)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            faulthandler.disable()  # a crash here is the expected answer, not a report for the user
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 2)
            _limit_memory(PROBE_MEMORY_BYTES + path.stat().st_size)
            _walk(path)
        except _OutOfMemory:
            code = PROBE_OUT_OF_MEMORY
        except BaseException:  # noqa: BLE001 - the parent's read says what went wrong
            code = 1
        finally:
            os._exit(code)
    status = _wait(pid, PROBE_WALL_TIMEOUT_S)
    if status is None or (os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGXCPU):
        raise InputError(f"{path}: damaged {what} (the HDF5 library hung reading it)")
    if os.WIFSIGNALED(status):
        raise InputError(f"{path}: damaged {what} (the HDF5 library crashed reading it: signal {os.WTERMSIG(status)})")
    if os.WEXITSTATUS(status) == PROBE_OUT_OF_MEMORY:
        raise InputError(f"{path}: damaged {what} (reading it, the HDF5 library asked for more memory than such a file needs)")


def _wait(pid: int, timeout_s: float) -> int | None:
    """The child's exit status, or None after killing a child that outlived timeout_s. Sleeps on
    the child's pidfd (woken the moment it ends) where the system has one, else polls."""
    deadline = time.monotonic() + timeout_s
    try:
        fd = os.pidfd_open(pid) if hasattr(os, "pidfd_open") else None
    except OSError:
        fd = None
    try:
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                return status
            left = deadline - time.monotonic()
            if left <= 0:
                break
            if fd is not None:
                select.select([fd], [], [], left)
            else:
                time.sleep(min(0.005, left))
    except BaseException:  # Ctrl-C while waiting: leave no child behind
        os.kill(pid, signal.SIGKILL)
        os.waitpid(pid, 0)
        raise
    finally:
        if fd is not None:
            os.close(fd)
    os.kill(pid, signal.SIGKILL)
    os.waitpid(pid, 0)
    return None
