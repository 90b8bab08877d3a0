"""Options shared by several commands, declared once."""

from __future__ import annotations

from typing import Annotated, Optional

import typer

SeedOpt = Annotated[int, typer.Option("--seed", help="Seed of every random draw; same seed and inputs give the same numbers.")]
JsonOpt = Annotated[bool, typer.Option("--json", help="Print the result as JSON on stdout (progress stays on stderr).")]
RobotOpt = Annotated[str, typer.Option("--robot", help="Robot name, a folder under robots/ (crawler: the pybullet simulation; real4leg: the serial robot).")]
PortOpt = Annotated[
    Optional[str],
    typer.Option("--port", help="Serial link of a real robot: a device path (/dev/ttyUSB0) or a pyserial URL (socket://host:port)."),
]
GuiOpt = Annotated[bool, typer.Option("--gui", help="Show the pybullet GUI (needs a screen).")]
