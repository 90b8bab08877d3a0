"""Which code drives a robot: the backends by name (robot.toml's `backend`), opened on demand.

`open_robot(spec, ...)` looks the spec's backend up in `BACKENDS` and imports its module only then,
so a command on the simulator never imports pyserial, and one on the serial robot never starts
pybullet. A backend module offers `build(spec, *, seed, gui, port)`: it refuses the options it cannot
use with one line and returns a `Robot` (backends/base.py). A new backend is one line here and one
entry in settings.BACKEND_TABLES.
"""

from __future__ import annotations

import importlib

from modelac_cli.backends.base import Robot
from modelac_cli.backends.spec import RobotSpec
from modelac_cli.errors import InputError

BACKENDS = {
    "pybullet": "modelac_cli.backends.pybullet_robot",
    "serial": "modelac_cli.backends.real4leg",
}
"""Backend name -> the module whose `build` makes its robots."""


def open_robot(spec: RobotSpec, *, seed: int = 0, gui: bool = False, port: str | None = None) -> Robot:
    """Build the robot the spec describes, with the backend its robot.toml names."""
    module = BACKENDS.get(spec.backend)
    if module is None:
        raise InputError(f"robot {spec.name!r} has backend {spec.backend!r}, which this build cannot drive")
    return importlib.import_module(module).build(spec, seed=seed, gui=gui, port=port)
