"""store/guard.py and the writers' safety (issue 14): what the HDF5 library does on a damaged file
(crash, hang, huge claimed sizes) becomes one line; results nobody could read are not written;
stale temporary files of killed writers go; an output may not be one of the inputs."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import time

import h5py
import numpy as np
import pytest

from modelac_cli.errors import InputError
from modelac_cli.pipeline.inspect import inspect_file
from modelac_cli.store import guard
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.atomic import remove_stale_temps
from modelac_cli.store.h5io import check_output_path, same_file
from modelac_cli.store.snapshot import read_snapshot, write_snapshot
from tests.h5data import write_random_log


@pytest.fixture()
def log(tmp_path):
    return write_random_log(tmp_path / "log.h5", 50)


@pytest.fixture()
def snapshot(tmp_path):
    """A minimal snapshot, in the older HDF5 format (no metadata checksums): the probe's case."""
    groups = {
        "representation": {"points": np.zeros((1, 12)), "center": np.zeros(12), "scale": np.ones(12), "poses_u": np.zeros((8, 8)), "threshold": 2.0},
        "model": {k: np.zeros(0, np.int64) for k in ("s", "a", "s2", "n")} | {"reward_sum": np.zeros(0), "duration_sum": np.zeros(0), "n_states": 1, "n_actions": 8},
    }
    return write_snapshot(tmp_path / "snapshot.h5", {"config": "{}", "inputs": "[]"}, groups)


def inflate_a_global_heap_string(path) -> None:
    """Add 2048 to the length of the first string in the file's global heap (HDF5's GCOL: 16
    bytes of header, then objects of index u16, references u16, reserved u32, size u64). The
    heap has no checksum even in the newer format; a flipped bit there made mutated logs spin
    inside the library for ever (issue 14, `make fuzz`)."""
    data = bytearray(path.read_bytes())
    size_at = data.index(b"GCOL") + 16 + 8
    (length,) = struct.unpack_from("<Q", data, size_at)
    struct.pack_into("<Q", data, size_at, length + 2048)
    path.write_bytes(bytes(data))


def test_logs_are_checksummed_and_probed_for_their_attributes_snapshots_are_walked_whole(log, snapshot):
    assert guard.metadata_checksummed(log) and not guard.metadata_checksummed(snapshot)


def test_logs_are_probed_too(log, monkeypatch):
    monkeypatch.setattr(guard, "_walk", lambda path: os.kill(os.getpid(), signal.SIGSEGV))
    with pytest.raises(InputError, match="crashed reading it: signal 11"):
        read_log(log)


def test_a_log_with_a_damaged_string_heap_is_one_line_not_a_hang(log, monkeypatch):
    monkeypatch.setattr(guard, "PROBE_TIMEOUT_S", 1.0)
    inflate_a_global_heap_string(log)
    with pytest.raises(InputError, match="hung reading it"):
        read_log(log)
    with pytest.raises(InputError, match="hung reading it"):
        inspect_file(log)


def test_a_string_claiming_gigabytes_is_one_line_without_allocating_them(snapshot):
    """A string attribute is stored as (length u32, global heap collection address u64, object
    index u32); in a snapshot (no checksums) a flipped top bit of the length made the library
    allocate 2 GB, for 3 s, before it failed (issue 14, `make fuzz`). The probe's child has
    PROBE_MEMORY_BYTES more than it started with, so it fails at once and says so."""
    data = bytearray(snapshot.read_bytes())
    heap = data.index(b"GCOL")
    (length,) = struct.unpack_from("<Q", data, heap + 16 + 8)  # the first object's size
    at = data.index(struct.pack("<IQI", length, heap, 1))
    struct.pack_into("<I", data, at, length | 1 << 31)
    snapshot.write_bytes(bytes(data))
    with pytest.raises(InputError, match="more memory than such a file needs"):
        inspect_file(snapshot)


def test_an_attribute_list_that_fails_does_not_hide_a_crash_in_kind(snapshot, monkeypatch):
    """A damaged attribute list made iterating raise, and reading `kind` by name crash (make fuzz)."""
    parent, real_getitem = os.getpid(), guard.h5py.AttributeManager.__getitem__

    def crash_on_kind(self, name):
        if name == "kind":
            if os.getpid() != parent:
                os.kill(os.getpid(), signal.SIGSEGV)
            raise AssertionError("the parent read 'kind' of a file whose probe crashed on it")
        return real_getitem(self, name)

    def listing_fails(self):
        raise RuntimeError("Error iterating over attributes (ran off end of input buffer while decoding)")

    monkeypatch.setattr(guard.h5py.AttributeManager, "__iter__", listing_fails)
    monkeypatch.setattr(guard.h5py.AttributeManager, "__getitem__", crash_on_kind)
    with pytest.raises(InputError, match="crashed reading it: signal 11"):
        inspect_file(snapshot)


def test_inspect_probes_a_file_once(snapshot, log, monkeypatch):
    waits = []
    real_wait = guard._wait
    monkeypatch.setattr(guard, "_wait", lambda pid, timeout_s: waits.append(pid) or real_wait(pid, timeout_s))
    for path in (snapshot, log):
        inspect_file(path)
    assert len(waits) == 2  # file_kind and the reader share one probe of each file
    read_snapshot(snapshot)
    assert len(waits) == 3  # outside inspect, a reader probes for itself


def test_an_exception_early_in_the_walk_does_not_hide_a_hang_later(log, monkeypatch):
    real_attrs, seen = guard.h5py.AttributeManager.__getitem__, []

    def first_attribute_raises(self, name):
        seen.append(name)
        if len(seen) == 1:
            raise OSError("damaged")
        return real_attrs(self, name)

    monkeypatch.setattr(guard.h5py.AttributeManager, "__getitem__", first_attribute_raises)
    monkeypatch.setattr(guard, "PROBE_TIMEOUT_S", 1.0)
    inflate_a_global_heap_string(log)
    with pytest.raises(InputError, match="hung reading it"):
        guard.probe(log, "experience log")


def test_a_crash_while_walking_the_file_is_one_line(snapshot, monkeypatch):
    monkeypatch.setattr(guard, "_walk", lambda path: os.kill(os.getpid(), signal.SIGSEGV))
    with pytest.raises(InputError, match="crashed reading it: signal 11"):
        read_snapshot(snapshot)


def test_a_hang_while_walking_the_file_is_one_line_within_the_timeout(snapshot, monkeypatch):
    monkeypatch.setattr(guard, "_walk", lambda path: time.sleep(60))
    monkeypatch.setattr(guard, "PROBE_TIMEOUT_S", 0.5)
    started = time.monotonic()
    with pytest.raises(InputError, match="hung"):
        read_snapshot(snapshot)
    assert time.monotonic() - started < 5


def test_a_walk_that_raises_leaves_the_message_to_the_reader(snapshot, monkeypatch):
    monkeypatch.setattr(guard, "_walk", lambda path: 1 / 0)
    assert read_snapshot(snapshot).n_states == 1


def test_a_dataset_claiming_more_rows_than_the_file_holds_is_refused(log):
    with h5py.File(log, "r+") as f:
        f["steps/obs"].resize(10**9, axis=0)  # unallocated chunks: the header claims 96 GB
        f["meta/n_committed"][0] = 10**9
    with pytest.raises(InputError, match="more than the file holds"):
        read_log(log)


@pytest.mark.parametrize("edit,needle", [
    (lambda f: f["meta/n_committed"].__setitem__(0, -5), "negative"),
    (lambda f: f["steps/end_reason"].__setitem__(0, 99), "end reason"),
    (lambda f: f.attrs.__setitem__("n_actions", -1), "n_actions"),
    (lambda f: f.attrs.__setitem__("runs", "[{"), "runs"),
])
def test_edited_log_metadata_is_one_line(log, edit, needle):
    with h5py.File(log, "r+") as f:
        edit(f)
    with pytest.raises(InputError, match=needle):
        read_log(log).runs


def test_a_snapshot_with_nan_is_not_written(tmp_path):
    out = tmp_path / "s.h5"
    with pytest.raises(InputError, match="NaN or infinite"):
        write_snapshot(out, {}, {"values": {"V": np.array([1.0, np.inf])}})
    assert list(tmp_path.iterdir()) == []


def test_stale_temporary_files_of_dead_writers_are_removed(tmp_path):
    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True, text=True)
    pid_dead = int(dead.stdout)
    out = tmp_path / "snapshot.h5"
    stale = tmp_path / f".snapshot.h5.{pid_dead}.tmp"
    alive = tmp_path / f".snapshot.h5.{os.getppid()}.tmp"  # a live writer's file stays
    other = tmp_path / f".other.h5.{pid_dead}.tmp"
    for p in (stale, alive, other):
        p.write_bytes(b"partial")
    write_snapshot(out, {}, {"values": {"V": np.zeros(2)}})
    assert out.is_file() and not stale.exists() and alive.exists() and other.exists()
    remove_stale_temps(tmp_path / "other.h5")
    assert not other.exists()


def test_same_file_sees_hard_links_and_spelled_differently_paths(tmp_path, monkeypatch):
    a = tmp_path / "a.h5"
    a.write_bytes(b"x")
    os.link(a, tmp_path / "b.h5")
    monkeypatch.chdir(tmp_path)
    assert same_file(a, "b.h5") and same_file(a, "./sub/../a.h5")
    assert not same_file(a, tmp_path / "missing.h5")
    with pytest.raises(InputError, match="also an input"):
        check_output_path(tmp_path / "b.h5", overwrite=True, inputs=[str(a)])



def test_probing_while_other_threads_read_never_hangs(snapshot):
    import threading

    errors, stop = [], threading.Event()

    def keep_reading():
        try:
            while not stop.is_set():
                read_snapshot(snapshot)
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=keep_reading) for _ in range(2)]
    for t in threads:
        t.start()
    try:
        for _ in range(30):
            read_snapshot(snapshot)
    finally:
        stop.set()
        for t in threads:
            t.join()
    assert errors == []
