"""The real4leg serial protocol (robots/real4leg/PROTOCOL.md): framing, CRC, messages, calibration.

Pure functions and small value classes, no I/O: the driver (`real4leg`) and the emulator
(`emulator`) both build on this module, so the two ends cannot drift apart.

Frame (all multi-byte fields little-endian):

    SOF 0xA5 | LEN u8 | SEQ u8 | TYPE u8 | BODY (LEN bytes) | CRC u16

CRC-16/CCITT-FALSE (polynomial 0x1021, init 0xFFFF, no reflection, no final xor; check value
0x29B1 for b"123456789") over LEN, SEQ, TYPE and BODY.
"""

from __future__ import annotations

import binascii
import math
import struct
from dataclasses import dataclass

import numpy as np

from modelac_cli.backends.settings import STOP_MODE_NAMES, SerialCalibration, SerialSafety

PROTOCOL_VERSION = 1
SOF = 0xA5
HEADER_BYTES = 4  # SOF, LEN, SEQ, TYPE
CRC_BYTES = 2
MAX_BODY = 64
"""Longest body any message has; a LEN above it marks a corrupted header at once."""
N_JOINTS = 8

# host -> robot
HEARTBEAT = 0x01
SET_TARGETS = 0x02
READ_STATE = 0x03
STOP = 0x04
# robot -> host
HEARTBEAT_REPLY = 0x81
STATE = 0x82
STOPPED = 0x84
ERROR = 0xEE

MESSAGE_NAMES = {
    HEARTBEAT: "heartbeat",
    SET_TARGETS: "set-targets",
    READ_STATE: "read-state",
    STOP: "stop",
    HEARTBEAT_REPLY: "heartbeat-reply",
    STATE: "state",
    STOPPED: "stopped",
    ERROR: "error",
}

# STOP modes
STOP_HOLD, STOP_RELAX = 0, 1
STOP_MODES = dict(zip(STOP_MODE_NAMES, (STOP_HOLD, STOP_RELAX)))

# STATE status bits
STATUS_RELAXED = 0x01
"""Servo torque is off (after STOP relax or the firmware watchdog)."""
STATUS_HOLDING = 0x02
"""Servos hold the pose they had when STOP hold arrived."""
STATUS_WATCHDOG = 0x04
"""Latched: the firmware watchdog relaxed the robot since the last SET_TARGETS."""
STATUS_FAULT = 0x08
"""A hardware fault (over-temperature, brown-out); the robot is relaxed."""

# ERROR codes
ERR_UNKNOWN_TYPE = 1
ERR_BAD_LENGTH = 2
ERR_TARGET_OUT_OF_RANGE = 3
ERR_FAULT = 4
ERROR_NAMES = {
    ERR_UNKNOWN_TYPE: "unknown message type",
    ERR_BAD_LENGTH: "wrong body length",
    ERR_TARGET_OUT_OF_RANGE: "target out of the calibrated range",
    ERR_FAULT: "hardware fault",
}

_STATE_FMT = "<I8HBBii"  # time_us, 8 positions, touch, status, wheel left, wheel right
STATE_BODY = struct.calcsize(_STATE_FMT)  # 30
_TARGETS_FMT = "<8H"
TARGETS_BODY = struct.calcsize(_TARGETS_FMT)  # 16
_HEARTBEAT_REPLY_FMT = "<BBBBI"  # protocol version, joints, status, reserved, time_us
HEARTBEAT_REPLY_BODY = struct.calcsize(_HEARTBEAT_REPLY_FMT)  # 8

BODY_LENGTHS = {
    HEARTBEAT: 0,
    SET_TARGETS: TARGETS_BODY,
    READ_STATE: 0,
    STOP: 1,
    HEARTBEAT_REPLY: HEARTBEAT_REPLY_BODY,
    STATE: STATE_BODY,
    STOPPED: 1,
    ERROR: 2,
}


class ProtocolError(ValueError):
    """A frame that parsed but whose body does not fit its message type."""


def crc16(data: bytes, crc: int = 0xFFFF) -> int:
    """CRC-16/CCITT-FALSE of data: polynomial 0x1021, init 0xFFFF, MSB first, no final xor.

    The standard library's CRC-CCITT (binascii.crc_hqx) with the initial value 0xFFFF."""
    return binascii.crc_hqx(data, crc)


@dataclass(frozen=True)
class Frame:
    seq: int
    type: int
    body: bytes

    @property
    def name(self) -> str:
        return MESSAGE_NAMES.get(self.type, f"0x{self.type:02x}")


def encode_frame(seq: int, msg_type: int, body: bytes = b"") -> bytes:
    """One wire frame: SOF, LEN, SEQ, TYPE, BODY, CRC (little-endian)."""
    if len(body) > MAX_BODY:
        raise ValueError(f"body of {len(body)} bytes exceeds {MAX_BODY}")
    inner = bytes((len(body), seq & 0xFF, msg_type & 0xFF)) + body
    return bytes((SOF,)) + inner + struct.pack("<H", crc16(inner))


class FrameParser:
    """Incremental decoder: feed bytes as they arrive, get whole frames with a valid CRC.

    Bytes before a start byte are skipped. A frame with a bad CRC or an impossible length is
    counted in `bad_frames` and only its start byte is dropped, so a real frame hidden inside a
    damaged one is still found.
    """

    def __init__(self) -> None:
        self._buf = bytearray()
        self.bad_frames = 0

    def reset(self) -> None:
        """Forget buffered bytes (after a timeout: a damaged LEN may promise bytes that never come)."""
        self._buf.clear()

    @property
    def pending(self) -> int:
        return len(self._buf)

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf.extend(data)
        frames = []
        while True:
            start = buf.find(SOF)
            if start < 0:
                buf.clear()
                break
            if start:
                del buf[:start]
            if len(buf) < 2:
                break
            length = buf[1]
            if length > MAX_BODY:
                self.bad_frames += 1
                del buf[:1]
                continue
            total = HEADER_BYTES + length + CRC_BYTES
            if len(buf) < total:
                break
            inner = bytes(buf[1 : HEADER_BYTES + length])
            (crc,) = struct.unpack_from("<H", buf, HEADER_BYTES + length)
            if crc16(inner) != crc:
                self.bad_frames += 1
                del buf[:1]
                continue
            frames.append(Frame(seq=buf[2], type=buf[3], body=bytes(buf[HEADER_BYTES : HEADER_BYTES + length])))
            del buf[:total]
        return frames


def check_body(frame: Frame) -> None:
    """Raise ProtocolError unless the frame's body has its type's length."""
    want = BODY_LENGTHS.get(frame.type)
    if want is None:
        raise ProtocolError(f"unknown message type 0x{frame.type:02x}")
    if len(frame.body) != want:
        raise ProtocolError(f"{frame.name} body has {len(frame.body)} bytes, expected {want}")


# ---------------------------------------------------------------- messages


@dataclass(frozen=True)
class State:
    """One STATE reply. time_us: firmware clock (wraps at 2**32); positions: (8,) servo counts;
    touch: bit k = foot k touching (FL, FR, BL, BR); wheels: encoder counts (int32, wrap)."""

    time_us: int
    positions: tuple[int, ...]
    touch: int
    status: int
    wheel_left: int
    wheel_right: int


def encode_state(s: State) -> bytes:
    return struct.pack(_STATE_FMT, s.time_us & 0xFFFFFFFF, *s.positions, s.touch, s.status, s.wheel_left, s.wheel_right)


def decode_state(body: bytes) -> State:
    if len(body) != STATE_BODY:
        raise ProtocolError(f"state body has {len(body)} bytes, expected {STATE_BODY}")
    t, *rest = struct.unpack(_STATE_FMT, body)
    pos, (touch, status, wl, wr) = rest[:N_JOINTS], rest[N_JOINTS:]
    return State(t, tuple(pos), touch, status, wl, wr)


def encode_targets(counts) -> bytes:
    counts = [int(c) for c in counts]
    if len(counts) != N_JOINTS or min(counts) < 0 or max(counts) > 0xFFFF:
        raise ValueError(f"targets must be {N_JOINTS} counts in [0, 65535], got {counts}")
    return struct.pack(_TARGETS_FMT, *counts)


def decode_targets(body: bytes) -> tuple[int, ...]:
    if len(body) != TARGETS_BODY:
        raise ProtocolError(f"set-targets body has {len(body)} bytes, expected {TARGETS_BODY}")
    return struct.unpack(_TARGETS_FMT, body)


@dataclass(frozen=True)
class HeartbeatReply:
    version: int
    n_joints: int
    status: int
    time_us: int


def encode_heartbeat_reply(h: HeartbeatReply) -> bytes:
    return struct.pack(_HEARTBEAT_REPLY_FMT, h.version, h.n_joints, h.status, 0, h.time_us & 0xFFFFFFFF)


def decode_heartbeat_reply(body: bytes) -> HeartbeatReply:
    if len(body) != HEARTBEAT_REPLY_BODY:
        raise ProtocolError(f"heartbeat reply body has {len(body)} bytes, expected {HEARTBEAT_REPLY_BODY}")
    version, n, status, _, t = struct.unpack(_HEARTBEAT_REPLY_FMT, body)
    return HeartbeatReply(version, n, status, t)


def encode_error(code: int, request_type: int) -> bytes:
    return bytes((code & 0xFF, request_type & 0xFF))


def decode_error(body: bytes) -> tuple[int, int]:
    if len(body) != 2:
        raise ProtocolError(f"error body has {len(body)} bytes, expected 2")
    return body[0], body[1]


def describe_error(body: bytes) -> str:
    code, req = decode_error(body)
    return f"{ERROR_NAMES.get(code, f'error {code}')} (request {MESSAGE_NAMES.get(req, hex(req))})"


def wrap_diff(new: int, old: int, bits: int) -> int:
    """new - old of a counter that wraps at 2**bits (signed result)."""
    half = 1 << (bits - 1)
    return ((new - old + half) % (1 << bits)) - half


# ------------------------------------------------------------- calibration


@dataclass(frozen=True)
class Calibration:
    """Servo counts <-> joint angles, calibrated joint limits and wheel geometry.

    zero_counts: (J,) count at joint angle 0; counts_per_rad: (J,) signed, counts per radian;
    limit_lo_rad, limit_hi_rad: (J,) calibrated safe range of each joint, radians;
    wheel_radius_m, wheel_counts_per_rev: measuring wheels, encoder counts per wheel turn;
    track_width_m: distance between the two wheels.
    """

    zero_counts: np.ndarray
    counts_per_rad: np.ndarray
    limit_lo_rad: np.ndarray
    limit_hi_rad: np.ndarray
    wheel_radius_m: float
    wheel_counts_per_rev: int
    track_width_m: float

    @classmethod
    def from_settings(cls, cal: SerialCalibration, safety: SerialSafety) -> Calibration:
        """The calibration of a serial robot's [calibration] and [safety] tables.

        Raises ValueError when a limit is not below its partner or maps outside the servo counts."""
        lo, hi = np.asarray(safety.limit_lo_rad, dtype=np.float64), np.asarray(safety.limit_hi_rad, dtype=np.float64)
        if np.any(lo >= hi):
            raise ValueError("every limit_lo_rad must be below its limit_hi_rad")
        c = cls(
            zero_counts=np.asarray(cal.zero_counts, dtype=np.float64),
            counts_per_rad=np.asarray(cal.counts_per_rad, dtype=np.float64),
            limit_lo_rad=lo,
            limit_hi_rad=hi,
            wheel_radius_m=cal.wheel_radius_m,
            wheel_counts_per_rev=cal.wheel_counts_per_rev,
            track_width_m=cal.track_width_m,
        )
        lo_c, hi_c = c.count_limits()
        if np.any(lo_c < 0) or np.any(hi_c > 0xFFFF) or np.any(lo_c > hi_c):
            raise ValueError("the calibrated limits map outside the servo count range 0..65535")
        return c

    def angle_to_counts(self, q: np.ndarray) -> np.ndarray:
        """(J,) radians -> (J,) int64 servo counts (rounded, not clamped)."""
        return np.rint(self.zero_counts + np.asarray(q, dtype=np.float64) * self.counts_per_rad).astype(np.int64)

    def counts_to_angle(self, counts) -> np.ndarray:
        return (np.asarray(counts, dtype=np.float64) - self.zero_counts) / self.counts_per_rad

    def count_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) (J,) int64: the servo counts inside the calibrated limits (inclusive)."""
        a = self.zero_counts + self.limit_lo_rad * self.counts_per_rad
        b = self.zero_counts + self.limit_hi_rad * self.counts_per_rad
        lo = np.ceil(np.minimum(a, b) - 1e-9).astype(np.int64)
        hi = np.floor(np.maximum(a, b) + 1e-9).astype(np.int64)
        return lo, hi

    def safe_counts(self, q: np.ndarray) -> np.ndarray:
        """Target angles (J,) -> servo counts clamped to the calibrated limits (the only way targets are encoded)."""
        q = np.clip(np.nan_to_num(np.asarray(q, dtype=np.float64), nan=0.0), self.limit_lo_rad, self.limit_hi_rad)
        lo, hi = self.count_limits()
        return np.clip(self.angle_to_counts(q), lo, hi)

    def in_limits(self, counts) -> np.ndarray:
        lo, hi = self.count_limits()
        c = np.asarray(counts, dtype=np.int64)
        return (c >= lo) & (c <= hi)

    @property
    def mm_per_wheel_count(self) -> float:
        return 1000.0 * 2.0 * math.pi * self.wheel_radius_m / self.wheel_counts_per_rev
