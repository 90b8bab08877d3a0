"""The serial link's deadlines on a clock the test owns: when a firmware goes silent, the link gives
up at the deadline it was given, not before and not a read later, however loaded the machine.

The emulator tests (test_real4leg.py, tests/cli/test_real4leg_cli.py) show the same failure end to
end over a real pty; their wall-clock bounds only say "no hang", because a loaded machine delays
every process. The timing itself is checked here, where time moves only when the link reads."""

from __future__ import annotations

import pytest

from modelac_cli.backends import protocol as P
from modelac_cli.backends import serial_link
from modelac_cli.backends.serial_link import READ_CHUNK_TIMEOUT_S, LinkFailure, SerialLink
from modelac_cli.backends.spec import load_robot

SETTINGS = load_robot("real4leg").serial


class Clock:
    def __init__(self):
        self.now = 1000.0

    def monotonic(self) -> float:
        return self.now


class SilentPort:
    """A port that takes every write and never answers: each read waits its timeout on the clock."""

    def __init__(self, clock: Clock, reply_after: float | None = None, reply=b""):
        self.clock, self.is_open, self.writes = clock, True, []
        self.reply_after, self.reply = reply_after, reply
        self.in_waiting = 0

    def reset_input_buffer(self):
        pass

    def write(self, data):
        self.writes.append((self.clock.now, bytes(data)))
        return len(data)

    def read(self, n):
        if self.reply_after is not None and self.clock.now >= self.reply_after and self.reply:
            out, self.reply = self.reply, b""
            return out
        self.clock.now += READ_CHUNK_TIMEOUT_S
        return b""

    def close(self):
        self.is_open = False


@pytest.fixture
def clock(monkeypatch):
    c = Clock()

    class FakeTime:
        monotonic = staticmethod(c.monotonic)
        sleep = staticmethod(lambda s: None)

    monkeypatch.setattr(serial_link, "time", FakeTime)
    return c


def open_link(monkeypatch, port) -> SerialLink:
    monkeypatch.setattr(serial_link.serial, "serial_for_url", lambda *a, **k: port)
    return SerialLink("fake://silent", SETTINGS.link)


def test_a_silent_firmware_fails_a_request_at_its_deadline(clock, monkeypatch):
    # a deadline that comes before the retries run out: 0.12 s with replies awaited 0.05 s each
    # gives tries at 0, 0.05 and 0.10 s, the third cut short at the deadline
    link_s = SETTINGS.link
    port = SilentPort(clock)
    link = open_link(monkeypatch, port)
    start = clock.now
    deadline = start + 2.4 * link_s.reply_timeout_s
    assert (link_s.max_retries + 1) * link_s.reply_timeout_s > 2.4 * link_s.reply_timeout_s  # the deadline binds
    with pytest.raises(LinkFailure, match="no valid reply to read-state after 3 tries") as info:
        link.read_state(deadline=deadline)
    assert deadline - 1e-9 <= clock.now < deadline + 2 * READ_CHUNK_TIMEOUT_S
    sent = [t - start for t, _ in port.writes]
    assert len(sent) == 3 and sent[0] == 0.0
    for k, t in enumerate(sent):
        assert k * link_s.reply_timeout_s - 1e-9 <= t < k * (link_s.reply_timeout_s + 2 * READ_CHUNK_TIMEOUT_S) + 1e-12
    assert "3 timeouts" in str(info.value)


def test_the_driver_s_state_deadline_covers_every_retry_of_a_silent_firmware(clock, monkeypatch):
    # robots/real4leg: 1 + max_retries tries of reply_timeout_s fit inside state_deadline_s, so a
    # silent firmware fails a step by the retries, after (1 + max_retries) x reply_timeout_s
    link_s = SETTINGS.link
    tries = link_s.max_retries + 1
    assert tries * link_s.reply_timeout_s <= SETTINGS.safety.state_deadline_s
    port = SilentPort(clock)
    link = open_link(monkeypatch, port)
    start = clock.now
    with pytest.raises(LinkFailure, match=f"after {tries} tries .* {tries} timeouts"):
        link.read_state(deadline=start + SETTINGS.safety.state_deadline_s)
    assert len(port.writes) == tries
    elapsed = clock.now - start
    assert tries * link_s.reply_timeout_s - 1e-9 <= elapsed < tries * (link_s.reply_timeout_s + 2 * READ_CHUNK_TIMEOUT_S)
    assert elapsed <= SETTINGS.safety.state_deadline_s


def test_a_reply_late_but_inside_its_timeout_is_taken(clock, monkeypatch):
    link_s = SETTINGS.link
    state = P.State(time_us=5, positions=(512,) * 8, touch=0b0101, status=0, wheel_left=7, wheel_right=-3)
    reply = P.encode_frame(1, P.STATE, P.encode_state(state))  # the first request's seq is 1
    port = SilentPort(clock, reply_after=clock.now + 0.8 * link_s.reply_timeout_s, reply=reply)
    link = open_link(monkeypatch, port)
    got = link.read_state(deadline=clock.now + SETTINGS.safety.state_deadline_s)
    assert got == state and len(port.writes) == 1 and link.retries == 0
