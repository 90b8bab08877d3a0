"""Fuzzing of our readers and the serial frame parser (issue 14): the mutations, the checks, and
the long run of `make fuzz`.

The property tests (`tests/store/test_fuzz_readers.py`, `tests/backends/test_protocol_fuzz.py`)
draw inputs with hypothesis and check them with the functions here; the long run draws the same
kinds of input from a seeded numpy generator, input i of each kind from its own generator
`default_rng([seed, kind, i])`, so any one input can be rebuilt without the others.

    .venv/bin/python -m tests.fuzzing --files 33334 --streams 1000000 --out runs/fuzz
    .venv/bin/python -m tests.fuzzing --replay runs/fuzz/failures

Files (a log, a fit-model snapshot and a plan, `--files` of each) are damaged as the property test
damages them: up to 12 bytes overwritten and up to 12 bits flipped, half of them in the first
HEADER_BYTES, and half of the files cut short. A worker subprocess reads each through `inspect`'s
readers and answers `result`, `error` (one `InputError` line) or a traceback. A worker that dies
(a segmentation fault in the HDF5 library) is a crash; one that has not answered after
READ_TIMEOUT_S is a hang and is killed with its process group. Either way the input is counted,
a new worker is started and the run goes on. Byte streams (`--streams` of each property) are
checked in this process, each under its own READ_TIMEOUT_S alarm: the parser is pure Python, so a
hang raises here and is counted. Every failing input is saved in `OUT/failures` (`--replay` reads
them again) and the counts in `OUT/summary.json`.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import select
import signal
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

import numpy as np

from modelac_cli.backends import protocol as P

REPO = Path(__file__).resolve().parents[1]
READ_TIMEOUT_S = 30.0
"""The longest a read of one damaged file (or a check of one stream) may take: well past the
probe's own bound (guard.PROBE_CPU_S of CPU, which a loaded machine stretches in wall time)."""
HEADER_BYTES = 4096
"""HDF5 keeps the superblock and the root group's metadata near the start: mutations favour it."""
MAX_EDITS = 12
FILE_KINDS = ("log", "model", "plan")
STREAM_KINDS = ("any-stream", "framed-stream")
FAILURES = ("traceback", "hang", "crash")
PLURALS = {"traceback": "tracebacks", "hang": "hangs", "crash": "crashes"}
WORKER_START_TIMEOUT_S = 120.0

# ---------------------------------------------------------------- damaged files


def write_originals(folder: Path) -> dict[str, bytes]:
    """The undamaged files: a 120-step log, a 13-state model fitted to it, its plan."""
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model
    from modelac_cli.pipeline.plan import PlanConfig, plan
    from tests.h5data import write_random_log

    folder.mkdir(parents=True, exist_ok=True)
    write_random_log(folder / "log.h5", 120)
    fit_model(FitConfig(logs=(str(folder / "log.h5"),), out=str(folder / "model.h5"), states=13))
    plan(PlanConfig(model=str(folder / "model.h5"), out=str(folder / "plan.h5")))
    return {name: (folder / f"{name}.h5").read_bytes() for name in FILE_KINDS}


def mutate(data: bytes, mutation) -> bytes:
    """mutation = (edits, flips, cut): (offset, new byte) pairs, (offset, bit) flips, then the
    file cut to `cut` bytes (None: not cut)."""
    edits, flips, cut = mutation
    out = bytearray(data)
    for i, value in edits:
        out[i] = value
    for i, bit in flips:
        out[i] ^= 1 << bit
    return bytes(out if cut is None else out[:cut])


def draw_mutation(rng: np.random.Generator, size: int):
    """A mutation of a file of `size` bytes, of the kinds the property test draws."""
    def offsets(n: int) -> list[int]:
        head = rng.random(n) < 0.5
        return np.where(head, rng.integers(0, min(size, HEADER_BYTES), n), rng.integers(0, size, n)).tolist()

    n_edits, n_flips = rng.integers(0, MAX_EDITS + 1, 2)
    edits = list(zip(offsets(n_edits), rng.integers(0, 256, n_edits).tolist()))
    flips = list(zip(offsets(n_flips), rng.integers(0, 8, n_flips).tolist()))
    cut = int(rng.integers(0, size + 1)) if rng.random() < 0.5 else None
    return edits, flips, cut


def read_damaged(path) -> str:
    """Read a damaged file as `inspect` does: 'result', or 'error' for one InputError line;
    anything else raises."""
    from modelac_cli.errors import InputError
    from modelac_cli.pipeline.inspect import inspect_file

    try:
        inspect_file(path)
    except InputError as exc:
        assert "\n" not in str(exc), f"an error of more than one line: {exc!r}"
        return "error"
    return "result"


class TimeLimit:
    """Raise TimeoutError in this thread when the block outlives seconds (SIGALRM; main thread)."""

    def __init__(self, seconds: float):
        self.seconds = seconds

    def __enter__(self):
        def expire(signum, frame):
            raise TimeoutError(f"over {self.seconds} s")

        self._old = signal.signal(signal.SIGALRM, expire)
        signal.setitimer(signal.ITIMER_REAL, self.seconds)

    def __exit__(self, *exc):
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, self._old)


# ---------------------------------------------------------------- byte streams

MAX_PENDING = P.HEADER_BYTES + P.MAX_BODY + P.CRC_BYTES
DECODERS = {P.STATE: P.decode_state, P.SET_TARGETS: P.decode_targets, P.HEARTBEAT_REPLY: P.decode_heartbeat_reply, P.ERROR: P.decode_error}
FRAME_TYPES = sorted(P.MESSAGE_NAMES) + [0x55]
"""Every message type, and one that is none."""


def feed_in_pieces(parser: P.FrameParser, stream: bytes, cuts: list[int]) -> list[P.Frame]:
    """Feed the stream in pieces ending at the cuts; the parser never holds more than a frame."""
    out, last = [], 0
    for cut in sorted({min(c, len(stream)) for c in cuts} | {len(stream)}):
        out += parser.feed(stream[last:cut])
        assert parser.pending <= MAX_PENDING
        last = cut
    return out


def decode(frame: P.Frame) -> None:
    """A frame's decoder returns or raises ProtocolError, nothing else."""
    try:
        P.check_body(frame)
        if frame.type in DECODERS:
            DECODERS[frame.type](frame.body)
    except P.ProtocolError:
        pass


def check_any_stream(stream: bytes, cuts: list[int]) -> None:
    """Whatever arrives, in whatever pieces: only frames whose CRC holds, each decodable."""
    for frame in feed_in_pieces(P.FrameParser(), stream, cuts):
        assert P.encode_frame(frame.seq, frame.type, frame.body)  # re-encodable: length within MAX_BODY
        decode(frame)


def check_framed_stream(chunks: list[tuple[bytes, bytes]], cuts: list[int]) -> None:
    """Valid frames, each after garbage that holds no start byte, all come out in order."""
    got = feed_in_pieces(P.FrameParser(), b"".join(g + f for g, f in chunks), cuts)
    assert [P.encode_frame(f.seq, f.type, f.body) for f in got] == [f for _, f in chunks]


def _bytes(rng: np.random.Generator, most: int) -> bytes:
    return rng.integers(0, 256, int(rng.integers(0, most + 1)), dtype=np.uint8).tobytes()


def _frame(rng: np.random.Generator) -> bytes:
    seq, t = rng.integers(0, 256), FRAME_TYPES[rng.integers(0, len(FRAME_TYPES))]
    return P.encode_frame(int(seq), t, _bytes(rng, P.MAX_BODY))


def _cuts(rng: np.random.Generator) -> list[int]:
    return rng.integers(0, 401, int(rng.integers(0, 9))).tolist()


def draw_any_stream(rng: np.random.Generator) -> dict:
    """Up to 12 pieces, each random bytes (up to 40) or a frame; up to 6 bytes overwritten in the
    first 400; up to 8 cuts."""
    stream = bytearray(b"".join(_frame(rng) if rng.random() < 0.5 else _bytes(rng, 40) for _ in range(rng.integers(0, 13))))
    for _ in range(rng.integers(0, 7)):
        i, value = rng.integers(0, 401), rng.integers(0, 256)
        if i < len(stream):
            stream[i] = value
    return {"stream": bytes(stream), "cuts": _cuts(rng)}


def draw_framed_stream(rng: np.random.Generator) -> dict:
    """1 to 6 frames, each after up to 80 bytes of garbage without a start byte; up to 8 cuts."""
    chunks = [(_bytes(rng, 80).replace(bytes((P.SOF,)), b""), _frame(rng)) for _ in range(rng.integers(1, 7))]
    return {"chunks": chunks, "cuts": _cuts(rng)}


STREAMS = {"any-stream": (draw_any_stream, check_any_stream), "framed-stream": (draw_framed_stream, check_framed_stream)}


def _stream_to_json(case: dict) -> dict:
    out = {"cuts": case["cuts"]}
    if "stream" in case:
        out["stream"] = case["stream"].hex()
    else:
        out["chunks"] = [[g.hex(), f.hex()] for g, f in case["chunks"]]
    return out


def _stream_from_json(saved: dict) -> dict:
    case = {"cuts": saved["cuts"]}
    if "stream" in saved:
        case["stream"] = bytes.fromhex(saved["stream"])
    else:
        case["chunks"] = [(bytes.fromhex(g), bytes.fromhex(f)) for g, f in saved["chunks"]]
    return case


def check_stream(kind: str, case: dict) -> tuple[str, str]:
    """('ok', '') or ('traceback' | 'hang', what was raised)."""
    try:
        with TimeLimit(READ_TIMEOUT_S):
            STREAMS[kind][1](**case)
    except TimeoutError:
        return "hang", f"over {READ_TIMEOUT_S} s"
    except Exception:  # noqa: BLE001 - counted and saved, the run goes on
        return "traceback", traceback.format_exc()
    return "ok", ""


# ---------------------------------------------------------------- the reading worker


def worker_main(reader_name: str) -> None:
    """Read the paths arriving on stdin, one a line; answer each with one line on stdout."""
    module, _, name = reader_name.partition(":")
    reader = getattr(importlib.import_module(module), name)
    replies = os.fdopen(os.dup(1), "w", buffering=1)
    os.dup2(2, 1)  # anything printed by a reader goes to stderr, not into the replies
    replies.write("ready\n")
    for line in sys.stdin:
        try:
            reply = reader(line.rstrip("\n"))
        except Exception:  # noqa: BLE001 - the parent counts it
            reply = "traceback " + json.dumps(traceback.format_exc())
        replies.write(reply + "\n")


class ReadWorker:
    """A subprocess that reads files with `reader` ("module:function") and is restarted when it
    crashes or hangs."""

    def __init__(self, reader: str = "tests.fuzzing:read_damaged", timeout_s: float = READ_TIMEOUT_S):
        self.reader, self.timeout_s, self.starts = reader, timeout_s, 0
        self._start()

    def _start(self) -> None:
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [str(REPO), os.environ.get("PYTHONPATH")]))}
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.fuzzing", "--worker", self.reader], cwd=REPO, env=env,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     bufsize=0, start_new_session=True)
        self.starts += 1
        if self._reply(WORKER_START_TIMEOUT_S) != "ready":
            self.close()
            raise RuntimeError(f"the fuzz worker ({self.reader}) did not start")

    def _reply(self, timeout_s: float) -> str | None:
        """The worker's next line; '' if it died, None if it did not answer within timeout_s."""
        if not select.select([self.proc.stdout], [], [], timeout_s)[0]:
            return None
        return self.proc.stdout.readline().decode().rstrip("\n")

    def read(self, path: Path) -> tuple[str, str]:
        """(outcome, detail): 'result' | 'error' | 'traceback' | 'hang' | 'crash'."""
        try:
            self.proc.stdin.write(f"{path}\n".encode())
            reply = self._reply(self.timeout_s)
        except BrokenPipeError:
            reply = ""
        if reply is None:
            self.close()
            self._start()
            return "hang", f"no answer within {self.timeout_s} s"
        if reply == "":
            code = self.proc.wait()
            self.close()
            self._start()
            return "crash", f"the worker died: {'signal ' + str(-code) if code < 0 else 'exit ' + str(code)}"
        outcome, _, detail = reply.partition(" ")
        return outcome, json.loads(detail) if detail else ""

    def close(self) -> None:
        """Kill the worker and whatever it forked (a probe child that hangs)."""
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        self.proc.wait()
        for pipe in (self.proc.stdin, self.proc.stdout):
            pipe.close()


# ---------------------------------------------------------------- the long run


class Tally:
    """Counts per kind and outcome; saves every failing input."""

    def __init__(self, failures: Path):
        self.failures, self.counts, self.slowest = failures, {}, {}

    def add(self, kind: str, index: int, outcome: str, seconds: float, detail: str, save) -> None:
        counts = self.counts.setdefault(kind, {})
        counts[outcome] = counts.get(outcome, 0) + 1
        self.slowest[kind] = max(self.slowest.get(kind, 0.0), seconds)
        if outcome in FAILURES:
            self.failures.mkdir(parents=True, exist_ok=True)
            stem = self.failures / f"{kind}-{index:07d}-{outcome}"
            save(stem)
            stem.with_suffix(".txt").write_text(f"{detail}\n")

    def n_failures(self) -> int:
        return sum(n for counts in self.counts.values() for outcome, n in counts.items() if outcome in FAILURES)

    def line(self, kind: str) -> str:
        counts = self.counts.get(kind, {})
        shown = ", ".join(f"{counts.get(o, 0):,} {PLURALS[o]}" for o in FAILURES)
        rest = ", ".join(f"{n:,} {o}" for o, n in sorted(counts.items()) if o not in FAILURES)
        return f"{kind}: {sum(counts.values()):,} inputs ({rest}); {shown}; slowest {self.slowest.get(kind, 0.0):.3f} s"


def fuzz_files(tally: Tally, originals: dict[str, bytes], n: int, seed: int, scratch: Path, progress) -> int:
    """Damage and read n files of each kind; returns the worker's restarts."""
    worker = ReadWorker()
    try:
        for k, kind in enumerate(FILE_KINDS):
            data, path = originals[kind], scratch / f"damaged-{kind}.h5"
            for i in range(n):
                damaged = mutate(data, draw_mutation(np.random.default_rng([seed, k, i]), len(data)))
                path.write_bytes(damaged)
                t0 = time.perf_counter()
                outcome, detail = worker.read(path)
                tally.add(kind, i, outcome, time.perf_counter() - t0, detail, lambda stem: stem.with_suffix(".h5").write_bytes(damaged))
                progress(kind, i + 1, n)
        return worker.starts - 1
    finally:
        worker.close()


def fuzz_streams(tally: Tally, n: int, seed: int, progress) -> None:
    for k, kind in enumerate(STREAM_KINDS):
        draw = STREAMS[kind][0]
        for i in range(n):
            case = draw(np.random.default_rng([seed, len(FILE_KINDS) + k, i]))
            t0 = time.perf_counter()
            outcome, detail = check_stream(kind, case)
            tally.add(kind, i, outcome, time.perf_counter() - t0, detail,
                      lambda stem: stem.with_suffix(".json").write_text(json.dumps({"kind": kind, **_stream_to_json(case)})))
            progress(kind, i + 1, n)


def replay(folder: Path) -> int:
    """Read every saved failing input again; print each outcome. Returns how many still fail."""
    worker, failing = ReadWorker(), 0
    try:
        for saved in sorted(folder.glob("*.h5")) + sorted(folder.glob("*.json")):
            if saved.suffix == ".h5":
                outcome, detail = worker.read(saved)
            else:
                case = json.loads(saved.read_text())
                outcome, detail = check_stream(case.pop("kind"), _stream_from_json(case))
            failing += outcome in FAILURES
            print(f"{saved.name}: {outcome}" + (f"\n{detail}" if outcome in FAILURES else ""), flush=True)
    finally:
        worker.close()
    print(f"{failing} of the saved inputs still fail")
    return failing


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--files", type=int, default=33334, help="damaged files of each kind (log, model, plan)")
    parser.add_argument("--streams", type=int, default=1_000_000, help="byte streams of each property")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path, default=REPO / "runs" / "fuzz", help="summary.json and failures/ go here")
    parser.add_argument("--every", type=int, default=5000, help="a progress line every this many inputs")
    parser.add_argument("--replay", type=Path, default=None, help="read the saved inputs in this folder again")
    parser.add_argument("--worker", metavar="READER", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker_main(args.worker)
        return 0
    if args.replay:
        return 1 if replay(args.replay) else 0

    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(128 + signum))  # the worker is killed on the way out
    args.out.mkdir(parents=True, exist_ok=True)
    tally, t_start = Tally(args.out / "failures"), time.perf_counter()

    def progress(kind: str, done: int, n: int) -> None:
        if done % args.every == 0 or done == n:
            print(f"[{time.perf_counter() - t_start:7.0f} s] {tally.line(kind)}", flush=True)

    with tempfile.TemporaryDirectory() as tmp:
        originals = write_originals(Path(tmp) / "originals")
        restarts = fuzz_files(tally, originals, args.files, args.seed, Path(tmp), progress)
    fuzz_streams(tally, args.streams, args.seed, progress)
    elapsed = time.perf_counter() - t_start
    summary = {"seed": args.seed, "files_per_kind": args.files, "streams_per_kind": args.streams, "counts": tally.counts,
               "slowest_s": tally.slowest, "worker_restarts": restarts, "failures": tally.n_failures(), "elapsed_s": round(elapsed, 1)}
    (args.out / "summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    print(f"\nfuzz, seed {args.seed}, {elapsed / 60:.1f} min:")
    for kind in FILE_KINDS + STREAM_KINDS:
        print("  " + tally.line(kind))
    print(f"{tally.n_failures()} failing inputs" + (f", saved in {tally.failures}" if tally.n_failures() else ""))
    return 1 if tally.n_failures() else 0


if __name__ == "__main__":
    sys.exit(main())
