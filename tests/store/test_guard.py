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
    monkeypatch.setattr(guard, "PROBE_CPU_S", 1)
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
    monkeypatch.setattr(guard, "PROBE_CPU_S", 1)
    inflate_a_global_heap_string(log)
    with pytest.raises(InputError, match="hung reading it"):
        guard.probe(log, "experience log")


def test_a_crash_while_walking_the_file_is_one_line(snapshot, monkeypatch):
    monkeypatch.setattr(guard, "_walk", lambda path: os.kill(os.getpid(), signal.SIGSEGV))
    with pytest.raises(InputError, match="crashed reading it: signal 11"):
        read_snapshot(snapshot)


def test_a_hang_while_walking_the_file_is_one_line_within_the_timeout(snapshot, monkeypatch):
    monkeypatch.setattr(guard, "_walk", lambda path: time.sleep(60))
    monkeypatch.setattr(guard, "PROBE_WALL_TIMEOUT_S", 0.5)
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


def _child_pid_gone(pid: int) -> bool:
    """True when no process pid runs (ended, or a zombie waiting for its new parent to reap it)."""
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] == "Z"
    except FileNotFoundError:
        return True


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_command_killed_during_a_stuck_probe_leaves_no_child_behind(snapshot, tmp_path):
    """SIGKILL a process whose probe's child spins (as in a hung HDF5 read) with a CPU limit far
    away: the child ends with its parent (issue 29: one spun under PID 1 for 11 minutes). The
    deadline below only keeps a failing test from hanging; the child goes at once."""
    pid_file = tmp_path / "child.pid"
    code = (
        "import os, sys\n"
        "from modelac_cli.store import guard\n"
        "guard.PROBE_CPU_S = 3600\n"
        f"def spin(path):\n    open({str(pid_file)!r} + '.part', 'w').write(str(os.getpid())); os.rename({str(pid_file)!r} + '.part', {str(pid_file)!r})\n    while True: pass\n"
        "guard._walk = spin\n"
        f"guard.probe({str(snapshot)!r}, 'snapshot')\n"
    )
    from tests.conftest import REPO

    proc = subprocess.Popen([sys.executable, "-c", code], cwd=REPO)
    child = None
    try:
        deadline = time.monotonic() + 120
        while not pid_file.exists():
            assert proc.poll() is None and time.monotonic() < deadline, "the probe's child never started"
            time.sleep(0.02)
        child = int(pid_file.read_text())
        assert not _child_pid_gone(child)
        proc.kill()
        proc.wait()
        deadline = time.monotonic() + 60
        while not _child_pid_gone(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert _child_pid_gone(child), "the probe's child outlived the killed command"
    finally:
        proc.kill()
        proc.wait()
        if child is not None and not _child_pid_gone(child):
            os.kill(child, signal.SIGKILL)


def test_a_child_that_spins_is_stopped_by_its_own_cpu_limit(snapshot, monkeypatch):
    """Without the parent's help (its wall-clock backstop far away), the kernel stops a child that
    spends more than its CPU seconds: a hung read is refused, and an orphan cannot spin for ever."""
    monkeypatch.setattr(guard, "PROBE_CPU_S", 1)
    monkeypatch.setattr(guard, "PROBE_WALL_TIMEOUT_S", 3600.0)

    def spin(path):
        while True:
            pass

    monkeypatch.setattr(guard, "_walk", spin)
    with pytest.raises(InputError, match="hung reading it"):
        read_snapshot(snapshot)


def test_a_probe_slowed_by_a_busy_machine_is_not_called_a_hang(snapshot, log, monkeypatch):
    """A walk that takes 3 s of wall time but no CPU (a machine too busy to run it, issue 29: the
    old limit was 2.5 s of wall time) passes: an intact file is never refused for the clock."""
    real_walk = guard._walk

    def starved(path):
        time.sleep(3.0)
        real_walk(path)

    monkeypatch.setattr(guard, "_walk", starved)
    assert read_snapshot(snapshot).n_states == 1
    assert read_log(log).n_steps == 50


def test_the_cpu_limit_grows_with_the_file():
    assert guard.probe_cpu_limit_s(0) == guard.PROBE_CPU_S
    assert guard.probe_cpu_limit_s(10 * guard.PROBE_BYTES_PER_CPU_S) == guard.PROBE_CPU_S + 10


def _large_snapshot(path, n_states: int = 5000, n_transitions: int = 400_000):
    """A 5,000-state snapshot with a policy and values, in the layout fit-model and train write."""
    rng = np.random.default_rng(0)
    s, a, s2 = rng.integers(n_states, size=n_transitions), rng.integers(8, size=n_transitions), rng.integers(n_states, size=n_transitions)
    groups = {
        "representation": {"points": rng.normal(size=(n_states, 12)), "center": np.zeros(12), "scale": np.ones(12), "poses_u": rng.random((8, 8)), "threshold": 0.3},
        "model": {"s": s, "a": a, "s2": s2, "n": rng.integers(1, 9, size=n_transitions), "reward_sum": rng.normal(size=n_transitions),
                  "duration_sum": rng.random(n_transitions), "n_states": n_states, "n_actions": 8},
        "policy": {"theta": rng.normal(size=(n_states, 8)), "temperature": 1.0},
        "values": {"V": rng.normal(size=n_states), "Q": rng.normal(size=(n_states, 8))},
    }
    return write_snapshot(path, {"config": "{}", "inputs": "[]"}, groups), groups


@pytest.mark.slow  # writes a 360 MB log
def test_large_intact_files_read_correctly_while_two_cpu_hogs_run(tmp_path):
    """A 10^6-step log and a 5,000-state snapshot, read while two processes spin on this machine's
    cores (issue 29: the probe's old wall-clock limit could call an intact file damaged)."""
    log_path = write_random_log(tmp_path / "big.h5", 10**6)
    snap_path, groups = _large_snapshot(tmp_path / "big-snapshot.h5")
    hogs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(2)]
    try:
        for _ in range(3):
            log = read_log(log_path)
            assert log.n_steps == 10**6
            np.testing.assert_array_equal(log.steps["obs"][1:], log.steps["next_obs"][:-1])  # how the fixture chains them
            with h5py.File(log_path, "r") as f:
                np.testing.assert_array_equal(log.steps["reward"], f["steps/reward"][: 10**6])
            del log
            snap = read_snapshot(snap_path)
            assert snap.n_states == 5000
            for name, content in groups.items():
                for key, value in content.items():
                    np.testing.assert_array_equal(snap.groups[name][key], value, err_msg=f"{name}/{key}")
    finally:
        for hog in hogs:
            hog.kill()
            hog.wait()
