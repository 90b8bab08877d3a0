"""Property tests on damaged files (issue 14): a log, a fit-model snapshot and a plan, mutated by
hypothesis (bytes overwritten, bits flipped, the file cut short), read through `inspect`'s
readers. Every outcome is a result or one `InputError`; nothing else is raised, nothing hangs
(each read must end within READ_TIMEOUT_S) and nothing crashes (a crash would end the test run).

`make test` runs MODELAC_FUZZ_FILES examples per file kind (default 100). The long run (`make fuzz`,
10^5 files) draws the same mutations from a seeded numpy generator and reads each file in a worker
process, where a crash or a hang is counted rather than ending the run: `tests/fuzzing.py`.
"""

from __future__ import annotations

import os

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from modelac_cli.pipeline.inspect import inspect_file
from tests.fuzzing import HEADER_BYTES, MAX_EDITS, READ_TIMEOUT_S, TimeLimit, mutate, read_damaged, write_originals

EXAMPLES = int(os.environ.get("MODELAC_FUZZ_FILES", "100"))


@pytest.fixture(scope="module")
def originals(tmp_path_factory) -> dict[str, bytes]:
    return write_originals(tmp_path_factory.mktemp("fuzz"))


@st.composite
def mutations(draw, size: int):
    """A list of edits: (offset, new byte) pairs, bit flips, and perhaps a cut."""
    offset = st.one_of(st.integers(0, min(size, HEADER_BYTES) - 1), st.integers(0, size - 1))
    edits = draw(st.lists(st.tuples(offset, st.integers(0, 255)), min_size=0, max_size=MAX_EDITS))
    flips = draw(st.lists(st.tuples(offset, st.integers(0, 7)), min_size=0, max_size=MAX_EDITS))
    cut = draw(st.one_of(st.none(), st.integers(0, size)))
    return edits, flips, cut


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
        with TimeLimit(READ_TIMEOUT_S):
            read_damaged(path)

    check()


def test_the_undamaged_files_read(originals, tmp_path):
    for kind, data in originals.items():
        path = tmp_path / f"{kind}.h5"
        path.write_bytes(data)
        assert inspect_file(path)["kind"] in ("experience-log", "snapshot")
