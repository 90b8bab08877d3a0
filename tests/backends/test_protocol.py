"""The real4leg wire protocol: CRC, framing, message round trips, calibration (pure, no I/O)."""

from __future__ import annotations

import numpy as np
import pytest

from modelac_cli.backends import protocol as P
from modelac_cli.backends.spec import load_robot

SPEC = load_robot("real4leg")
CAL = P.Calibration.from_settings(SPEC.serial.calibration, SPEC.serial.safety)
STATE = P.State(time_us=4_000_000_123, positions=(0, 1, 2048, 4095, 65535, 17, 300, 2222), touch=0b1010,
                status=P.STATUS_HOLDING, wheel_left=-123456, wheel_right=2**31 - 1)


def test_crc_is_ccitt_false_with_its_published_check_value():
    assert P.crc16(b"123456789") == 0x29B1
    assert P.crc16(b"") == 0xFFFF


def _crc_bitwise(data: bytes) -> int:
    """CRC-16/CCITT-FALSE by its definition, one bit at a time (the oracle for binascii.crc_hqx)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def test_crc_matches_the_bitwise_definition_on_frames_and_random_bytes():
    rng = np.random.default_rng(0)
    vectors = [bytes(range(256)), b"\x00", b"\xff" * 9, P.encode_frame(3, P.STATE, bytes(30))[1:-2]]
    vectors += [rng.integers(0, 256, int(n), dtype=np.uint8).tobytes() for n in rng.integers(0, 70, 300)]
    assert all(P.crc16(v) == _crc_bitwise(v) for v in vectors)


def test_frame_layout_is_sof_len_seq_type_body_crc_little_endian():
    wire = P.encode_frame(7, P.SET_TARGETS, bytes(range(16)))
    assert wire[0] == 0xA5 and wire[1] == 16 and wire[2] == 7 and wire[3] == P.SET_TARGETS
    assert wire[4:20] == bytes(range(16))
    assert int.from_bytes(wire[20:22], "little") == P.crc16(wire[1:20])
    assert len(P.encode_frame(0, P.READ_STATE)) == 6


@pytest.mark.parametrize(
    "msg_type, body",
    [
        (P.HEARTBEAT, b""),
        (P.READ_STATE, b""),
        (P.SET_TARGETS, P.encode_targets([0, 1, 2, 3, 4000, 65535, 2048, 7])),
        (P.STOP, bytes((P.STOP_RELAX,))),
        (P.STATE, P.encode_state(STATE)),
        (P.HEARTBEAT_REPLY, P.encode_heartbeat_reply(P.HeartbeatReply(1, 8, 3, 99))),
        (P.STOPPED, bytes((P.STOP_HOLD,))),
        (P.ERROR, P.encode_error(P.ERR_TARGET_OUT_OF_RANGE, P.SET_TARGETS)),
    ],
)
def test_every_message_round_trips_through_the_parser(msg_type, body):
    assert len(body) == P.BODY_LENGTHS[msg_type]
    (frame,) = P.FrameParser().feed(P.encode_frame(200, msg_type, body))
    assert (frame.seq, frame.type, frame.body) == (200, msg_type, body)
    P.check_body(frame)


def test_state_and_targets_decode_to_what_was_encoded():
    assert P.decode_state(P.encode_state(STATE)) == STATE
    assert P.decode_targets(P.encode_targets(range(8))) == tuple(range(8))
    assert P.STATE_BODY == 30 and P.TARGETS_BODY == 16 and P.HEARTBEAT_REPLY_BODY == 8
    with pytest.raises(ValueError):
        P.encode_targets([70000] * 8)
    with pytest.raises(P.ProtocolError):
        P.decode_state(P.encode_state(STATE)[:-1])


def test_frames_split_at_every_byte_boundary_and_glued_together_are_all_found():
    wires = [P.encode_frame(i, P.STATE, P.encode_state(STATE)) for i in range(5)]
    stream = b"\x00\xa5\x13junk" + b"".join(wires)
    for cut in range(len(stream)):
        parser = P.FrameParser()
        frames = parser.feed(stream[:cut]) + parser.feed(stream[cut:])
        assert [f.seq for f in frames] == [0, 1, 2, 3, 4], cut


def test_every_single_bit_flip_is_rejected_and_the_next_frame_still_parses():
    wire = P.encode_frame(9, P.STATE, P.encode_state(STATE))
    good = P.encode_frame(10, P.READ_STATE)
    for i in range(len(wire)):
        for bit in range(8):
            bad = bytearray(wire)
            bad[i] ^= 1 << bit
            parser = P.FrameParser()
            frames = parser.feed(bytes(bad))
            frames += parser.feed(good)
            # a damaged LEN may swallow the next frame's bytes; once the damaged data is
            # flushed out the parser finds frames again
            if not any(f.seq == 10 for f in frames):
                parser.reset()
                frames += parser.feed(good)
            assert [f.seq for f in frames] == [10], (i, bit, frames)


def test_truncated_frames_yield_nothing_and_wait_for_the_rest():
    wire = P.encode_frame(3, P.STATE, P.encode_state(STATE))
    for n in range(len(wire)):
        parser = P.FrameParser()
        assert parser.feed(wire[:n]) == []
    parser = P.FrameParser()
    parser.feed(wire[:-1])
    assert parser.feed(wire[-1:])[0].seq == 3


def test_an_impossible_length_is_rejected_at_once():
    parser = P.FrameParser()
    assert parser.feed(bytes((0xA5, P.MAX_BODY + 1, 0, 0))) == []
    assert parser.bad_frames == 1 and parser.pending == 0


def test_wrong_body_length_for_its_type_is_a_protocol_error():
    (frame,) = P.FrameParser().feed(P.encode_frame(1, P.STATE, b"\x00" * 5))
    with pytest.raises(P.ProtocolError):
        P.check_body(frame)
    (frame,) = P.FrameParser().feed(P.encode_frame(1, 0x55, b""))
    with pytest.raises(P.ProtocolError):
        P.check_body(frame)


def test_wrapping_counters_difference():
    assert P.wrap_diff(5, 2**32 - 5, 32) == 10
    assert P.wrap_diff(2**32 - 5, 5, 32) == -10
    assert P.wrap_diff(-(2**31), 2**31 - 1, 32) == 1


def test_calibration_round_trips_angles_and_clamps_to_the_limits():
    q = SPEC.u_to_angle(SPEC.poses.targets_u)  # (8 poses, 8 joints)
    for row in q:
        counts = CAL.safe_counts(row)
        assert np.all(CAL.in_limits(counts))
        np.testing.assert_allclose(CAL.counts_to_angle(counts), row, atol=1.0 / 651.0)
    lo, hi = CAL.count_limits()
    wild = CAL.safe_counts(np.array([50.0, -50.0, np.nan, 1e9, -1e9, 3.0, -3.0, 0.0]))
    assert np.all((wild >= lo) & (wild <= hi))
    # mirrored servos: the right hips' counts fall as the angle rises
    assert CAL.angle_to_counts(np.full(8, 0.1))[2] < CAL.zero_counts[2]
    # the limits in radians become the same limits in counts
    np.testing.assert_allclose(np.sort([CAL.counts_to_angle(lo), CAL.counts_to_angle(hi)], axis=0),
                               [CAL.limit_lo_rad, CAL.limit_hi_rad], atol=1.0 / 651.0)
