"""`modelac emulate`: the real4leg firmware on a pty or a TCP socket (modelac_cli/emulator).

The config of one run, checked, and the one function the command calls: it loads the serial
robot and the pybullet robot that moves behind it, then serves until Ctrl-C or SIGTERM.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from modelac_cli import checks
from modelac_cli.backends.spec import load_robot
from modelac_cli.emulator.firmware import Faults
from modelac_cli.emulator.lines import host_port
from modelac_cli.emulator.serve import serve
from modelac_cli.errors import InputError
from modelac_cli.store.outputs import check_outputs


@dataclass(frozen=True)
class EmulatorConfig:
    """Settings of one `modelac emulate` run."""

    port: str = "pty"
    """`pty` (create a pty pair, serve the master) or socket://HOST:PORT (listen)."""
    speed: float = 1.0
    """Robot seconds per wall second."""
    lockstep: bool = False
    """Robot time advances one poll period per READ_STATE instead of with wall time."""
    corrupt_rate: float = 0.0
    """Probability that a reply has one bit flipped."""
    drop_rate: float = 0.0
    """Probability that a reply is not sent."""
    die_after_s: float = 0.0
    """Go dead this many wall seconds after the first valid frame; 0 = never."""
    die_after_frames: int = 0
    """Go dead after this many valid frames; 0 = never."""
    seed: int = 0
    """Seed of the fault-injection draws."""
    record: str | None = None
    """JSON-lines file of events (targets, stops, faults), or None."""
    robot: str = "real4leg"
    """The serial robot whose calibration and limits the firmware uses."""
    force: bool = False
    """Replace an existing record file instead of refusing it (docs/guide/outputs.md)."""

    def check(self) -> None:
        checks.number("--speed", self.speed, above=0)
        checks.number("--corrupt-rate", self.corrupt_rate, low=0, high=1)
        checks.number("--drop-rate", self.drop_rate, low=0, high=1)
        checks.number("--die-after", self.die_after_s, low=0)
        checks.integer("--die-after-frames", self.die_after_frames, low=0)
        checks.seed(self.seed)
        if self.port != "pty":
            host_port(self.port)
        check_outputs({"--record": self.record}, force=self.force)


def emulate(config: EmulatorConfig, *, on_ready: Callable[[str], None] | None = None,
            should_stop: Callable[[], bool] | None = None) -> dict:
    """Check the config, load the robots and serve (emulator/serve.py) until stopped; returns its counters."""
    config.check()
    real_spec = load_robot(config.robot)
    if real_spec.serial is None:
        raise InputError(f"robot {config.robot!r} is not a serial robot")
    sim_name = real_spec.serial.emulator.sim_robot
    sim_spec = load_robot(sim_name)
    if sim_spec.physics is None:
        raise InputError(f"robot {sim_name!r} ([emulator] sim_robot of {real_spec.name!r}) is not a pybullet robot")
    if sim_spec.joint_names != real_spec.joint_names:
        raise InputError(f"robot {sim_name!r} has other joints than {real_spec.name!r}")
    faults = Faults(corrupt_rate=config.corrupt_rate, drop_rate=config.drop_rate, die_after_s=config.die_after_s,
                    die_after_frames=config.die_after_frames)
    return serve(real_spec, sim_spec, port=config.port, speed=config.speed, faults=faults, seed=config.seed,
                 record_path=config.record, on_ready=on_ready, should_stop=should_stop, lockstep=config.lockstep)
