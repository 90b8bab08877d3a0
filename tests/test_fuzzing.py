"""The long fuzz run's own machinery (`tests/fuzzing.py`, `make fuzz`): a reader that crashes,
hangs or raises is counted and the run goes on; inputs are rebuilt from (seed, kind, index)."""

from __future__ import annotations

import json
import os
import signal
import time
from pathlib import Path

import numpy as np

from tests import fuzzing
from tests.fuzzing import ReadWorker


def toy_reader(path) -> str:
    """Does what the file says: crash, hang, raise, or answer."""
    word = Path(path).read_text()
    if word == "crash":
        os.kill(os.getpid(), signal.SIGSEGV)
    if word == "hang":
        time.sleep(60)
    if word == "raise":
        raise RuntimeError("raised")
    return word


def test_a_crash_a_hang_and_a_traceback_are_counted_and_the_worker_goes_on(tmp_path):
    words = ["result", "crash", "result", "hang", "raise", "error"]
    worker = ReadWorker("tests.test_fuzzing:toy_reader", timeout_s=1.0)
    try:
        outcomes = []
        for i, word in enumerate(words):
            (tmp_path / str(i)).write_text(word)
            outcomes.append(worker.read(tmp_path / str(i)))
    finally:
        worker.close()
    assert [o for o, _ in outcomes] == ["result", "crash", "result", "hang", "traceback", "error"]
    assert "signal 11" in outcomes[1][1] and "RuntimeError: raised" in outcomes[4][1]
    assert worker.starts == 3  # the first, and one after the crash and the hang


def test_an_input_is_rebuilt_from_seed_kind_and_index():
    def draw(i):
        return fuzzing.draw_mutation(np.random.default_rng([0, 1, i]), 5000)

    assert draw(7) == draw(7) and draw(7) != draw(8)
    edits, flips, cut = draw(7)
    assert all(0 <= i < 5000 for i, _ in edits + flips) and len(edits) <= fuzzing.MAX_EDITS
    stream = fuzzing.draw_any_stream(np.random.default_rng([0, 3, 7]))
    assert stream == fuzzing.draw_any_stream(np.random.default_rng([0, 3, 7]))


def test_a_failing_stream_is_saved_and_replayed(tmp_path, monkeypatch, capsys):
    tally = fuzzing.Tally(tmp_path / "failures")
    monkeypatch.setitem(fuzzing.STREAMS, "framed-stream", (fuzzing.draw_framed_stream, lambda chunks, cuts: 1 / 0))
    fuzzing.fuzz_streams(tally, 3, 0, lambda *a: None)
    assert tally.counts["framed-stream"] == {"traceback": 3} and tally.counts["any-stream"] == {"ok": 3}
    saved = sorted((tmp_path / "failures").glob("*.json"))
    assert [p.name for p in saved] == [f"framed-stream-000000{i}-traceback.json" for i in range(3)]
    assert "ZeroDivisionError" in saved[0].with_suffix(".txt").read_text()
    assert json.loads(saved[0].read_text())["kind"] == "framed-stream"
    assert fuzzing.replay(tmp_path / "failures") == 3
    monkeypatch.undo()
    assert fuzzing.replay(tmp_path / "failures") == 0  # with the real check, the saved streams pass


def test_a_short_run_reads_every_kind_and_writes_a_summary(tmp_path, capsys):
    assert fuzzing.main(["--files", "3", "--streams", "4", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {k: sum(c.values()) for k, c in summary["counts"].items()} == {"log": 3, "model": 3, "plan": 3, "any-stream": 4, "framed-stream": 4}
    assert summary["failures"] == 0 and not (tmp_path / "failures").exists()
    assert "0 failing inputs" in capsys.readouterr().out
