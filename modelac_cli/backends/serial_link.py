"""The serial link to a robot's firmware: one request, one reply, resent until it gets through.

`SerialLink` opens the port through pyserial's `serial_for_url` (a device path, a pty path or
`socket://host:port`), frames requests (robots/real4leg/PROTOCOL.md, backends/protocol.py) and
waits for the reply with the same sequence number. A reply that does not come within
`reply_timeout_s`, or comes damaged (bad CRC), makes it resend, `max_retries` times at most; then
the request fails with `LinkFailure`, as does an ERROR reply or a lost port. A heartbeat thread
keeps the firmware watchdog fed while nobody else talks. The link knows nothing of steps or
joints: the robot (backends/real4leg.py) decides what to ask.
"""

from __future__ import annotations

import logging
import threading
import time

import serial

from modelac_cli.backends import protocol as P
from modelac_cli.backends.settings import SerialLinkSettings
from modelac_cli.errors import InputError

log = logging.getLogger("modelac.serial_link")

READ_CHUNK_TIMEOUT_S = 0.005
"""pyserial read timeout: the granularity at which the link checks its deadlines."""
WRITE_TIMEOUT_S = 0.5
"""Wall seconds a write may block before the link counts as lost."""


class LinkFailure(Exception):
    """A request could not be completed (no valid reply, an ERROR reply, the port lost)."""


class SerialLink:
    """A request/retry link on `port`. Thread-safe: one request at a time (an RLock)."""

    def __init__(self, port: str, settings: SerialLinkSettings):
        self.port = port
        self.settings = settings
        self.lost = False
        """The port failed (unplugged, closed by the other side): nothing more can be sent."""
        self.retries = 0
        """Requests resent so far (bad CRC, lost reply): a measure of link quality."""
        self._lock = threading.RLock()
        self._parser = P.FrameParser()
        self._seq = 0
        self._last_traffic = time.monotonic()
        self._heartbeat_on = False
        try:
            self._ser = serial.serial_for_url(
                port, baudrate=settings.baud, bytesize=8, parity="N", stopbits=1,
                timeout=READ_CHUNK_TIMEOUT_S, write_timeout=WRITE_TIMEOUT_S,
            )
        except (serial.SerialException, ValueError, OSError) as exc:
            raise InputError(f"cannot open the serial port {port!r}: {exc}") from None
        try:
            self._ser.reset_input_buffer()
        except BaseException:
            self._ser.close()
            raise

    @property
    def is_open(self) -> bool:
        return self._ser.is_open

    def _write(self, frame: bytes) -> None:
        try:
            self._ser.write(frame)
        except (serial.SerialException, OSError) as exc:
            self.lost = True
            raise LinkFailure(f"serial link lost: {exc}") from None

    def _await_reply(self, seq: int, until: float) -> P.Frame | None:
        """The first valid frame answering `seq` before the monotonic time `until`, else None."""
        ser, parser = self._ser, self._parser
        bad_before = parser.bad_frames
        while True:
            try:
                waiting = ser.in_waiting
                data = ser.read(waiting if waiting else 1)
            except (serial.SerialException, OSError) as exc:
                self.lost = True
                raise LinkFailure(f"serial link lost: {exc}") from None
            if data:
                for frame in parser.feed(data):
                    if frame.seq == seq:
                        return frame
                    log.debug("discarded a stale %s (seq %d, waiting for %d)", frame.name, frame.seq, seq)
                if parser.bad_frames > bad_before and parser.pending == 0:
                    return None  # the one reply to this request arrived damaged: resend now
            if time.monotonic() >= until:
                return None

    def call(self, msg_type: int, body: bytes, reply_type: int, *, deadline: float | None = None) -> P.Frame:
        """Send one request and return its reply, resending up to `max_retries` times.

        Raises LinkFailure when every try failed (bad CRC, no reply), the firmware answered with
        an ERROR, or the monotonic `deadline` passed."""
        s = self.settings
        name = P.MESSAGE_NAMES[msg_type]
        corrupted = timeouts = malformed = 0
        with self._lock:
            for attempt in range(s.max_retries + 1):
                if attempt:
                    self.retries += 1
                self._seq = (self._seq + 1) & 0xFF
                seq = self._seq
                bad_before = self._parser.bad_frames
                self._write(P.encode_frame(seq, msg_type, body))
                until = time.monotonic() + s.reply_timeout_s
                if deadline is not None:
                    until = min(until, deadline)
                reply = self._await_reply(seq, until)
                corrupted += self._parser.bad_frames - bad_before
                self._last_traffic = time.monotonic()
                if reply is None:
                    timeouts += 1
                    self._parser.reset()
                    if deadline is not None and time.monotonic() >= deadline:
                        break
                    continue
                if reply.type == P.ERROR:
                    try:
                        what = P.describe_error(reply.body)
                    except P.ProtocolError:
                        what = "a malformed error reply"
                    raise LinkFailure(f"the robot refused {name}: {what}")
                try:
                    if reply.type != reply_type:
                        raise P.ProtocolError(f"{name} answered by {reply.name}")
                    P.check_body(reply)
                except P.ProtocolError as exc:
                    malformed += 1
                    log.debug("bad reply: %s", exc)
                    continue
                if attempt:
                    log.debug("%s needed %d resends (%d corrupted frames, %d timeouts)", name, attempt, corrupted, timeouts)
                return reply
        tries = attempt + 1
        raise LinkFailure(
            f"no valid reply to {name} after {tries} tries ({corrupted} corrupted frames, {timeouts} timeouts, "
            f"{malformed} malformed replies)"
        )

    def read_state(self, *, deadline: float | None = None, targets=None) -> P.State:
        """READ_STATE, or SET_TARGETS with `targets` (servo counts) when given: the STATE reply."""
        if targets is None:
            frame = self.call(P.READ_STATE, b"", P.STATE, deadline=deadline)
        else:
            frame = self.call(P.SET_TARGETS, P.encode_targets(targets), P.STATE, deadline=deadline)
        return P.decode_state(frame.body)

    def start_heartbeat(self) -> None:
        """Send a heartbeat whenever the link was idle for `heartbeat_idle_s`, until `stop_heartbeat`."""
        self._heartbeat_on = True
        self._heartbeat = threading.Thread(target=self._heartbeat_loop, name="serial-heartbeat", daemon=True)
        self._heartbeat.start()

    def stop_heartbeat(self) -> None:
        self._heartbeat_on = False

    def _heartbeat_loop(self) -> None:
        idle = self.settings.heartbeat_idle_s
        while self._heartbeat_on:
            time.sleep(idle / 2)
            if not self._heartbeat_on or time.monotonic() - self._last_traffic < idle:
                continue
            if not self._lock.acquire(timeout=idle):
                continue
            try:
                if self._heartbeat_on and time.monotonic() - self._last_traffic >= idle:
                    self.call(P.HEARTBEAT, b"", P.HEARTBEAT_REPLY)
            except Exception as exc:  # the main thread meets the same fault at its next request
                log.debug("heartbeat failed: %s", exc)
            finally:
                self._lock.release()

    def close(self) -> None:
        """Stop the heartbeat and close the port (idempotent, never raises)."""
        self._heartbeat_on = False
        try:
            self._ser.close()
        except Exception:
            pass
