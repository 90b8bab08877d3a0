"""The emulator's record: every event the tests assert on is one JSON line, flushed at once.

Events: `ready`, `client`, `targets` (counts, in_range, sim body x y), `out_of_range`, `stop`
(mode), `watchdog`, `dead`, `corrupted`, `dropped`.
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
