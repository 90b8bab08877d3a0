"""`modelac emulate`: the real4leg firmware, emulated on a pty or a TCP socket (no hardware needed)."""

from __future__ import annotations

import sys
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app
from modelac_cli.cli.options import SeedOpt, force_option


@app.command()
def emulate(
    port: Annotated[
        str,
        typer.Option("--port", help="`pty` (create a pty pair; its path is printed on stdout) or socket://HOST:PORT (listen; port 0 picks one)."),
    ] = "pty",
    speed: Annotated[float, typer.Option("--speed", help="Robot seconds per wall second (1 = real time).")] = 1.0,
    lockstep: Annotated[bool, typer.Option("--lockstep", help="Advance robot time by one poll period per state request, not with wall time: the same commands then move the robot the same way on a busy machine. For tests: a driver pacing its polls by wall time slows down, and the firmware watchdog never fires.")] = False,
    corrupt_rate: Annotated[float, typer.Option("--corrupt-rate", help="Probability that a reply has one bit flipped.")] = 0.0,
    drop_rate: Annotated[float, typer.Option("--drop-rate", help="Probability that a reply is not sent.")] = 0.0,
    die_after: Annotated[float, typer.Option("--die-after", help="Go dead (never answer again) this many seconds after the first frame; 0 = never.")] = 0.0,
    die_after_frames: Annotated[int, typer.Option("--die-after-frames", help="Go dead after this many frames; 0 = never.")] = 0,
    record: Annotated[Optional[str], typer.Option("--record", help="Write every event (targets, stops, faults) to this JSON-lines file.")] = None,
    robot: Annotated[str, typer.Option("--robot", help="The serial robot whose calibration the firmware uses.")] = "real4leg",
    seed: SeedOpt = 0,
    force: force_option("the record (--record)") = False,
) -> None:
    """Emulate the real4leg robot: its serial protocol (robots/real4leg/PROTOCOL.md) backed by the
    pybullet crawler. Runs until Ctrl-C or SIGTERM. Prints the path or URL to connect to on stdout.

    Example: modelac emulate --port pty --speed 4  (then: modelac collect --robot real4leg --port /dev/pts/N ...)
    """
    from modelac_cli.pipeline.emulate import EmulatorConfig, emulate as run_emulator

    config = EmulatorConfig(
        port=port, speed=speed, lockstep=lockstep, corrupt_rate=corrupt_rate, drop_rate=drop_rate, die_after_s=die_after,
        die_after_frames=die_after_frames, seed=seed, record=record, robot=robot, force=force,
    )

    def ready(url: str) -> None:
        sys.stdout.write(url + "\n")
        sys.stdout.flush()
        clock = "in lockstep with the host's state requests" if lockstep else f"at {speed:g}x real time"
        sys.stderr.write(f"modelac: emulating {robot} on {url} {clock}; Ctrl-C to stop\n")
        sys.stderr.flush()

    run_emulator(config, on_ready=ready)
