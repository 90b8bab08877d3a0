"""Property tests of the serial frame parser on arbitrary and damaged byte streams (issue 14).

Whatever arrives, in whatever pieces: the parser raises nothing, keeps at most one frame's worth
of bytes, returns only frames whose CRC holds, and a decoder given such a frame returns or
raises `ProtocolError`, nothing else. Valid frames between garbage that holds no start byte all
come out, in order. `make test` runs MODELAC_FUZZ_STREAMS examples (default 300).
"""

from __future__ import annotations

import os

from hypothesis import given, settings
from hypothesis import strategies as st

from modelac_cli.backends import protocol as P

EXAMPLES = int(os.environ.get("MODELAC_FUZZ_STREAMS", "300"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, derandomize=EXAMPLES <= 1000, database=None)

DECODERS = {P.STATE: P.decode_state, P.SET_TARGETS: P.decode_targets, P.HEARTBEAT_REPLY: P.decode_heartbeat_reply, P.ERROR: P.decode_error}
MAX_PENDING = P.HEADER_BYTES + P.MAX_BODY + P.CRC_BYTES

frames = st.builds(P.encode_frame, st.integers(0, 255), st.sampled_from(sorted(P.MESSAGE_NAMES) + [0x55]), st.binary(max_size=P.MAX_BODY))
garbage = st.binary(max_size=80).map(lambda b: b.replace(bytes((P.SOF,)), b""))


def feed_in_pieces(parser: P.FrameParser, stream: bytes, cuts: list[int]) -> list[P.Frame]:
    out, last = [], 0
    for cut in sorted({min(c, len(stream)) for c in cuts} | {len(stream)}):
        out += parser.feed(stream[last:cut])
        assert parser.pending <= MAX_PENDING
        last = cut
    return out


def decode(frame: P.Frame) -> None:
    try:
        P.check_body(frame)
        if frame.type in DECODERS:
            DECODERS[frame.type](frame.body)
    except P.ProtocolError:
        pass


@FUZZ
@given(st.lists(st.one_of(st.binary(max_size=40), frames), max_size=12), st.lists(st.integers(0, 400), max_size=8),
       st.lists(st.tuples(st.integers(0, 400), st.integers(0, 255)), max_size=6))
def test_any_stream_gives_only_valid_frames(pieces, cuts, edits):
    stream = bytearray(b"".join(pieces))
    for i, value in edits:
        if i < len(stream):
            stream[i] = value
    for frame in feed_in_pieces(P.FrameParser(), bytes(stream), cuts):
        assert P.encode_frame(frame.seq, frame.type, frame.body)  # re-encodable: length within MAX_BODY
        decode(frame)


@FUZZ
@given(st.lists(st.tuples(garbage, frames), min_size=1, max_size=6), st.lists(st.integers(0, 400), max_size=8))
def test_frames_between_garbage_all_come_out_in_order(chunks, cuts):
    stream = b"".join(g + f for g, f in chunks)
    got = feed_in_pieces(P.FrameParser(), stream, cuts)
    assert [P.encode_frame(f.seq, f.type, f.body) for f in got] == [f for _, f in chunks]
