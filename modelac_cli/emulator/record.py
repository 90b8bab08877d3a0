"""The emulator's record: every event the tests assert on is one JSON line, flushed at once.

Events: `ready`, `client`, `targets` (counts, in_range, sim body x y, the request's seq and
`frame`, its number among the valid frames received), `out_of_range`, `stop` (mode), `watchdog`,
`dead`, `corrupted`, `dropped`.

A driver resends a request whose reply did not come in time (a slow machine) under a new seq and
sends nothing between, so a `targets` event whose frame follows the previous one's at once with
the same counts is a resend of it, not a new command (tests/backends/test_real4leg.py
`Emulator.commands`).
"""

from __future__ import annotations

import json
import time

from modelac_cli.errors import InputError


class Recorder:
    def __init__(self, path: str | None):
        try:
            self._f = open(path, "w", buffering=1) if path else None
        except OSError as exc:
            raise InputError(f"--record {path}: cannot write ({exc.strerror or exc})") from None

    def __call__(self, event: str, **fields) -> None:
        if self._f is not None:
            self._f.write(json.dumps({"event": event, "wall": round(time.time(), 4), **fields}) + "\n")

    def close(self) -> None:
        if self._f is not None:
            self._f.close()
            self._f = None
