"""Property tests on damaged files (issue 14): a log, a fit-model snapshot and a plan, mutated by
hypothesis (bytes overwritten, bits flipped, the file cut short), read through `inspect`'s
readers. Every outcome is a result or one `InputError`; nothing else is raised, nothing hangs
(each read must end within READ_TIMEOUT_S) and nothing crashes (a crash would end the test run).

`make test` runs MODELAC_FUZZ_FILES examples per file kind (default 100); `make fuzz` the long run.
"""

from __future__ import annotations

import os
import signal

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modelac_cli.errors import InputError
from modelac_cli.pipeline.inspect import inspect_file
from tests.h5data import write_random_log

EXAMPLES = int(os.environ.get("MODELAC_FUZZ_FILES", "100"))
READ_TIMEOUT_S = 5
HEADER_BYTES = 4096
"""HDF5 keeps the superblock and the root group's metadata near the start: mutations favour it."""


@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> dict[str, bytes]:
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model
    from modelac_cli.pipeline.plan import PlanConfig, plan

    d = tmp_path_factory.mktemp("fuzz")
    write_random_log(d / "log.h5", 120)
    fit_model(FitConfig(logs=(str(d / "log.h5"),), out=str(d / "model.h5"), states=13))
    plan(PlanConfig(model=str(d / "model.h5"), out=str(d / "plan.h5")))
    return {name: (d / f"{name}.h5").read_bytes() for name in ("log", "model", "plan")}


@st.composite
def mutations(draw, size: int):
    """A list of edits: (offset, new byte) pairs, bit flips, and perhaps a cut."""
    offset = st.one_of(st.integers(0, min(size, HEADER_BYTES) - 1), st.integers(0, size - 1))
    edits = draw(st.lists(st.tuples(offset, st.integers(0, 255)), min_size=0, max_size=12))
    flips = draw(st.lists(st.tuples(offset, st.integers(0, 7)), min_size=0, max_size=12))
    cut = draw(st.one_of(st.none(), st.integers(0, size)))
    return edits, flips, cut


def mutate(data: bytes, mutation) -> bytes:
    edits, flips, cut = mutation
    out = bytearray(data)
    for i, value in edits:
        out[i] = value
    for i, bit in flips:
        out[i] ^= 1 << bit
    return bytes(out if cut is None else out[:cut])


def _timeout(signum, frame):
    raise TimeoutError(f"a damaged file took over {READ_TIMEOUT_S} s to read")


def read_damaged(path) -> None:
    old = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(READ_TIMEOUT_S)
    try:
        inspect_file(path)
    except InputError as exc:
        assert "\n" not in str(exc)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 1000, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow, HealthCheck.data_too_large])


@pytest.mark.parametrize("kind", ["log", "model", "plan"])
def test_damaged_file_gives_a_result_or_one_line(kind, originals, tmp_path):
    data = originals[kind]
    path = tmp_path / f"damaged-{kind}.h5"

    @FUZZ
    @given(mutations(len(data)))
    def check(mutation):
        path.write_bytes(mutate(data, mutation))
        read_damaged(path)

    check()


def test_the_undamaged_files_read(originals, tmp_path):
    for kind, data in originals.items():
        path = tmp_path / f"{kind}.h5"
        path.write_bytes(data)
        assert inspect_file(path)["kind"] in ("experience-log", "snapshot")
