"""Property tests of the serial frame parser on arbitrary and damaged byte streams (issue 14).

Whatever arrives, in whatever pieces: the parser raises nothing, keeps at most one frame's worth
of bytes, returns only frames whose CRC holds, and a decoder given such a frame returns or
raises `ProtocolError`, nothing else. Valid frames between garbage that holds no start byte all
come out, in order (the checks: `tests/fuzzing.py`). `make test` runs MODELAC_FUZZ_STREAMS examples
(default 300); `make fuzz` checks 10^6 streams of each kind, drawn from a seeded numpy generator.
"""

from __future__ import annotations

import os

from hypothesis import given, settings
from hypothesis import strategies as st

from modelac_cli.backends import protocol as P
from tests.fuzzing import FRAME_TYPES, check_any_stream, check_framed_stream

EXAMPLES = int(os.environ.get("MODELAC_FUZZ_STREAMS", "300"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 1000, database=None)

frames = st.builds(P.encode_frame, st.integers(0, 255), st.sampled_from(FRAME_TYPES), st.binary(max_size=P.MAX_BODY))
garbage = st.binary(max_size=80).map(lambda b: b.replace(bytes((P.SOF,)), b""))


@FUZZ
@given(st.lists(st.one_of(st.binary(max_size=40), frames), max_size=12), st.lists(st.integers(0, 400), max_size=8),
       st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)), max_size=6))
def test_any_stream_gives_only_valid_frames(pieces, cuts, edits):
    stream = bytearray(b"".join(pieces))
    for i, value in edits:
        if i < len(stream):
            stream[i] = value
    check_any_stream(bytes(stream), cuts)


@FUZZ
@given(st.lists(st.tuples(garbage, frames), min_size=1, max_size=6), st.lists(st.integers(0, 400), max_size=8))
def test_frames_between_garbage_all_come_out_in_order(chunks, cuts):
    check_framed_stream(chunks, cuts)
