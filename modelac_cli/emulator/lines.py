"""The lines the emulated firmware's bytes travel on: a pty pair, or a TCP listener.

Both offer `url` (what a driver opens: the pty's slave path or socket://HOST:PORT), `poll_fds()`
for select, `on_readable(fd)` -> bytes, `write(bytes)` and `close()`.
"""

from __future__ import annotations

import errno
import os
import socket
import tty

from modelac_cli.emulator.record import Recorder
from modelac_cli.errors import InputError


def host_port(url: str) -> tuple[str, int]:
    """(host, port) of socket://HOST:PORT (port 0 picks a free one), or one line."""
    if not url.startswith("socket://"):
        raise InputError(f"--port must be `pty` or socket://HOST:PORT, got {url!r}")
    host, _, port = url[len("socket://") :].split("?")[0].rpartition(":")
    if not port.isdigit() or not 0 <= int(port) <= 65535:
        raise InputError(f"--port {url}: the port must be a number in [0, 65535]")
    return host or "127.0.0.1", int(port)



class PtyLine:
    """The master side of a pty pair; the slave path is what the driver opens."""

    def __init__(self):
        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo, no line editing: bytes pass unchanged
        os.set_blocking(self.master, False)
        self.url = os.ttyname(self._slave)

    def fileno(self) -> int:
        return self.master

    def read(self) -> bytes:
        try:
            return os.read(self.master, 4096)
        except BlockingIOError:
            return b""
        except OSError as exc:  # EIO: no slave open right now
            if exc.errno == errno.EIO:
                return b""
            raise

    def write(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except (BlockingIOError, OSError):
            pass  # the host is not reading: the bytes are lost, as on a real UART

    def poll_fds(self) -> list[int]:
        return [self.master]

    def on_readable(self, fd: int) -> bytes:
        return self.read()

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


class SocketLine:
    """A TCP listener serving one client at a time (pyserial's socket:// URL on the driver side)."""

    def __init__(self, url: str, record: Recorder):
        try:
            self.listener = socket.create_server(host_port(url))
        except OSError as exc:
            raise InputError(f"cannot listen on {url!r}: {exc}") from None
        self.listener.setblocking(False)
        h, p = self.listener.getsockname()[:2]
        self.url = f"socket://{h}:{p}"
        self.client: socket.socket | None = None
        self.record = record

    def poll_fds(self) -> list:
        return [self.client if self.client is not None else self.listener]

    def on_readable(self, fd) -> bytes:
        if self.client is None:
            self.client, addr = self.listener.accept()
            self.client.setblocking(False)
            self.client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self.record("client", address=str(addr))
            return b""
        try:
            data = self.client.recv(4096)
        except BlockingIOError:
            return b""
        except OSError:
            data = b""
        if not data:
            self.client.close()
            self.client = None
        return data

    def write(self, data: bytes) -> None:
        if self.client is not None:
            try:
                self.client.sendall(data)
            except OSError:
                pass

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        self.listener.close()
