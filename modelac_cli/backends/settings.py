"""Typed robot settings: one frozen dataclass per table of robots/<name>/robot.toml.

Every field is one key of its table. Its metadata names the unit (`setting("s")`: seconds) and,
for per-joint values, how many numbers it takes; a field with a default is optional in the file
and its default stands here only. `parse_table` reads a table into its class once, at load: an
unknown key, a missing key or a value of the wrong kind is refused with one line naming the file,
the table and the key. Backends read the typed fields and never look into the TOML themselves.

Which tables a robot has depends on its backend (`BACKEND_TABLES`); `[joints]` and `[reward]` are
common to all and read by `spec.load_robot`.
"""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass
from pathlib import Path

from modelac_cli import checks
from modelac_cli.errors import InputError
from modelac_cli.tasks import DEFAULT_TASK, TASK_NAMES

N_TOUCH = 4
"""Touch sensors of every robot (feet), in the order FL, FR, BL, BR."""

UNITS = {
    "m": "metres",
    "s": "seconds",
    "rad": "radians",
    "rad/s": "radians per second",
    "deg": "degrees",
    "N": "newtons",
    "N m": "newton metres",
    "m/s^2": "metres per second squared",
    "mm/rad": "millimetres of reward per radian of turning",
    "mrad/mm": "milliradians of reward per millimetre of translation",
    "counts": "servo or encoder counts",
    "counts/rad": "servo counts per radian",
    "baud": "bits per second on the serial line",
    "substeps": "physics substeps",
    "polls": "state polls of the serial driver",
    "iterations": "solver iterations",
    "1": "dimensionless (a coefficient or a gain)",
    "u": "joint coordinates in [0, 1]",
    "name": "a name (of a link, a robot, a unit or a mode)",
    "file": "a file: relative to the robot folder, or pybullet_data:PATH",
}
"""Every unit a setting may have, with what it means."""

PER_JOINT_EACH = "each"
"""Per-joint value: one number for every joint, or a list of one number per joint."""
PER_JOINT_LIST = "list"
"""Per-joint value: a list of exactly one number per joint."""


def setting(unit: str, default=dataclasses.MISSING, *, per_joint: str | None = None, choices: tuple[str, ...] | None = None,
            low: float | None = None, above: float | None = None, high: float | None = None, below: float | None = None,
            nonzero: bool = False, length: int | None = None):
    """A settings field: its unit (a key of UNITS), optional default and the checks its value gets.

    per_joint: PER_JOINT_EACH or PER_JOINT_LIST for a tuple with one number per joint; choices:
    the allowed names; low / above: inclusive / exclusive lower bound, high / below: inclusive /
    exclusive upper bound (every number has both: tests/backends/test_settings.py checks it);
    nonzero: 0 is refused too; length: a tuple's length."""
    if unit not in UNITS:
        raise ValueError(f"unknown unit {unit!r}")
    meta = {"unit": unit, "per_joint": per_joint, "choices": choices, "low": low, "above": above, "high": high, "below": below,
            "nonzero": nonzero, "length": length}
    return dataclasses.field(default=default, metadata=meta)


TWO_PI = 6.283185307179586
"""Joint angles, limits and tolerances stay within one turn either way (radians)."""


# ------------------------------------------------------------ common tables


@dataclass(frozen=True)
class JointSettings:
    """[joints]: the joints in leg-major order and their joint coordinates (spec module docstring)."""

    names: tuple[str, ...] = setting("name")
    """Joint names as in the URDF or the firmware, leg-major (FL, FR, BL, BR)."""
    u0: tuple[float, ...] = setting("rad", per_joint=PER_JOINT_LIST, low=-TWO_PI, high=TWO_PI)
    """Joint angle at u = 0, per joint."""
    u1: tuple[float, ...] = setting("rad", per_joint=PER_JOINT_LIST, low=-TWO_PI, high=TWO_PI)
    """Joint angle at u = 1, per joint (the order of u0 and u1 encodes the sign)."""


REWARD_FRAMES = ("step", "reset")
REWARD_UNITS = ("mm",)
"""The reward's units the backends measure in (pybullet and serial robots report millimetres)."""


@dataclass(frozen=True)
class RewardSettings:
    """[reward]: what a step's reward measures."""

    unit: str = setting("name", "mm", choices=REWARD_UNITS)
    """The reward's unit (mm: millimetres of forward travel per decision step)."""
    frame: str = setting("name", "step", choices=REWARD_FRAMES)
    """Which heading the reward measures forward travel along: "step" (the body's heading at the
    start of each decision step, as wheels on the body would) or "reset" (the heading at reset)."""
    turn_penalty_mm_per_rad: float = setting("mm/rad", 0.0, low=0.0, high=1e6)
    """mm subtracted from a step's reward per radian the body turned during it (pybullet robots)."""
    net_turn_penalty_mm_per_rad: float = setting("mm/rad", 0.0, low=0.0, high=1e6)
    """mm per radian of *net* turn (pybullet robots): the signed turns are summed into a heading
    change that fades with net_turn_window_s, and each step pays this times its size times the
    fraction that fades during the step. A lasting turn pays once per radian, a slow drift pays
    per radian too, but a gait's yaw wobble (left, right, left within a cycle) cancels in the sum
    and costs almost nothing, unlike under turn_penalty_mm_per_rad, which charges every swing."""
    net_turn_window_s: float = setting("s", 1.0, low=1e-3, high=3600.0)
    """Time constant of the net turn's fading (s): longer than a gait cycle, so the wobble cancels."""
    task: str = setting("name", DEFAULT_TASK, choices=TASK_NAMES)
    """What the robot is paid for (modelac_cli/tasks.py, docs/guide/tasks.md): forward (the rules
    above), backward (the same, travel against the heading), turn-left or turn-right (mrad of
    heading change per step minus the drift penalty). --task on a command wins over it."""
    drift_penalty_mrad_per_mm: float = setting("mrad/mm", 1.0, low=0.0, high=1e6)
    """The turn tasks' price of translation: mrad subtracted from a step's reward per mm the body
    moved horizontally during it (1.0: a turn pays while its radius is under 1 m)."""


# ---------------------------------------------------------- pybullet robots


@dataclass(frozen=True)
class PybulletPhysics:
    """[physics] of a simulated robot: the world, the motors, the touch sensors, the start pose."""

    urdf: str = setting("file")
    """The robot's URDF: a path relative to the robot folder, or pybullet_data:PATH (a model of the
    installed pybullet_data package)."""
    body_length_m: float = setting("m", above=0.0, high=100.0)
    """Body length along the heading (speeds are also reported in body lengths)."""
    time_step_s: float = setting("s", above=0.0, high=0.1)
    """One physics substep."""
    solver_iterations: int = setting("iterations", low=1, high=10_000)
    """Constraint-solver iterations per substep."""
    gravity_mps2: float = setting("m/s^2", low=0.0, high=100.0)
    """Gravity, pointing down."""
    motor_force_n: tuple[float, ...] = setting("N m", per_joint=PER_JOINT_EACH, low=0.0, high=1e6)
    """Maximum motor torque per joint (for a revolute joint pybullet's force is a torque)."""
    position_gain: tuple[float, ...] = setting("1", per_joint=PER_JOINT_EACH, low=0.0, high=100.0)
    """POSITION_CONTROL kp per joint (error = kp * dq + kd * dv)."""
    velocity_gain: tuple[float, ...] = setting("1", per_joint=PER_JOINT_EACH, low=0.0, high=100.0)
    """POSITION_CONTROL kd per joint."""
    max_velocity: tuple[float, ...] = setting("rad/s", per_joint=PER_JOINT_EACH, above=0.0, high=1000.0)
    """Speed limit of the position controller per joint."""
    foot_friction: float = setting("1", low=0.0, high=100.0)
    """Lateral friction coefficient of the foot links."""
    body_friction: float = setting("1", low=0.0, high=100.0)
    """Lateral friction coefficient of every other link and the base."""
    touch_force_threshold_n: float = setting("N", low=0.0, high=1e6)
    """Total normal force on a foot above which it touches."""
    start_u: tuple[float, ...] = setting("u", per_joint=PER_JOINT_LIST, low=0.0, high=1.0)
    """Joint coordinates of the start pose."""
    settle_s: float = setting("s", low=0.0, high=600.0)
    """Physics time the robot settles in the start pose at reset (not counted as robot time)."""
    start_height_m: float = setting("m", low=0.0, high=100.0)
    """Height at which the base is dropped at reset."""
    foot_links: tuple[str, ...] = setting("name", length=N_TOUCH)
    """URDF links of the touch sensors, in the order FL, FR, BL, BR."""
    plane_friction: float = setting("1", 1.0, low=0.0, high=100.0)
    """Lateral friction coefficient of the ground plane."""
    start_yaw_deg: float = setting("deg", 0.0, low=-360.0, high=360.0)
    """Heading of the base at reset, degrees from the world's +x axis. pybullet's floor is not
    isotropic: its contact friction acts along the world axes, and a fast gait is pulled onto the
    world's diagonals (45 degrees and every 90 from there). The crawler's best cycle, started facing
    +x, sits halfway between two of them and turns 45 degrees as it walks off; started at 45 it
    mostly keeps its heading (bench/floor.py)."""


@dataclass(frozen=True, kw_only=True)
class StepRules:
    """[step], what every backend has: the end rules of a decision step that need no clock of their own."""

    tolerance_rad: float = setting("rad", above=0.0, high=TWO_PI)
    """Every joint this close to its target ends the step as "reached" (after the minimum step time)."""
    stall_velocity: float = setting("rad/s", low=0.0, high=1000.0)
    """Joint speed below which a joint counts as not moving ("stall")."""
    timeout_s: float = setting("s", above=0.0, high=3600.0)
    """Robot time after which a step ends as "timeout"."""


@dataclass(frozen=True, kw_only=True)
class PybulletStepRules(StepRules):
    """[step] of a simulated robot: the rest of the end rules, counted in physics substeps."""

    debounce_substeps: int = setting("substeps", low=1, high=1_000_000)
    """Substeps a new touch vector must hold before it counts (ends the step as "touch")."""
    min_substeps: int = setting("substeps", low=0, high=1_000_000)
    """Substeps a step lasts at least before "reached" may end it (DESIGN 7)."""
    stall_substeps: int = setting("substeps", low=1, high=1_000_000)
    """Substeps of every joint slower than stall_velocity, not at target, that end it as "stall"."""
    fallen_tilt_deg: float = setting("deg", low=0.0, high=180.0)
    """Body tilted more than this from upright ends the step as "fallen"."""
    fallen_below_m: float = setting("m", low=-100.0, high=100.0)
    """Body base below this height (through the floor) ends the step as "fallen"."""
    fallen_base_contact_n: float = setting("N", float("inf"), low=0.0, high=1e6)
    """Summed normal force of the ground on the base link above which the step ends as "fallen"
    (the body lies on the ground); the default never counts it (the crawler's belly rests there)."""


# ------------------------------------------------------------ serial robots


@dataclass(frozen=True)
class SerialCalibration:
    """[calibration]: servo counts <-> joint angle (counts = zero_counts + angle * counts_per_rad), wheels."""

    zero_counts: tuple[float, ...] = setting("counts", per_joint=PER_JOINT_EACH, low=0.0, high=65535.0)
    """Servo count with the joint at angle 0."""
    counts_per_rad: tuple[float, ...] = setting("counts/rad", per_joint=PER_JOINT_EACH, low=-1e6, high=1e6, nonzero=True)
    """Signed servo counts per radian (negative for a mirrored servo)."""
    wheel_radius_m: float = setting("m", above=0.0, high=10.0)
    """Radius of each measuring wheel."""
    wheel_counts_per_rev: int = setting("counts", low=1, high=2**31 - 1)
    """Encoder counts per wheel turn."""
    track_width_m: float = setting("m", above=0.0, high=100.0)
    """Distance between the left and right measuring wheels."""


STOP_MODE_NAMES = ("hold", "relax")


@dataclass(frozen=True)
class SerialSafety:
    """[safety]: joint limits, the two watchdogs and what STOP does."""

    limit_lo_rad: tuple[float, ...] = setting("rad", per_joint=PER_JOINT_EACH, low=-TWO_PI, high=TWO_PI)
    """Lower calibrated joint limit: every target is clamped into [lo, hi] before it is encoded."""
    limit_hi_rad: tuple[float, ...] = setting("rad", per_joint=PER_JOINT_EACH, low=-TWO_PI, high=TWO_PI)
    """Upper calibrated joint limit."""
    state_deadline_s: float = setting("s", above=0.0, high=60.0)
    """Wall time without a fresh state after which the host stops the robot (RobotFault)."""
    firmware_watchdog_s: float = setting("s", low=0.0, high=60.0)
    """Wall time without a valid frame after which the firmware relaxes the servos (0: never)."""
    stop_mode: str = setting("name", choices=STOP_MODE_NAMES)
    """What STOP does on close, error, Ctrl-C, SIGTERM and exit: "relax" (torque off) or "hold"."""


@dataclass(frozen=True)
class SerialLinkSettings:
    """[link]: the serial line and its request/retry rules."""

    baud: int = setting("baud", low=50, high=10_000_000)
    """The firmware's UART rate, 8N1 (ignored on a pty or a socket)."""
    reply_timeout_s: float = setting("s", above=0.0, high=60.0)
    """Wall time a request waits for its reply before it is sent again."""
    max_retries: int = setting("1", low=0, high=1000)
    """Resends of one request (bad CRC, lost reply) before the link counts as failed."""
    poll_period_s: float = setting("s", above=0.0, high=10.0)
    """Robot time between two state polls during a step."""
    heartbeat_idle_s: float = setting("s", above=0.0, high=60.0)
    """Wall time without traffic after which the driver sends a heartbeat."""


@dataclass(frozen=True, kw_only=True)
class SerialStepRules(StepRules):
    """[step] of a serial robot: the rest of the end rules, in robot time of the firmware clock."""

    min_step_s: float = setting("s", low=0.0, high=3600.0)
    """Robot time a step lasts at least before "reached" may end it (DESIGN 7)."""
    debounce_polls: int = setting("polls", low=1, high=100_000)
    """Polls a new touch vector must hold before it counts (ends the step as "touch")."""
    stall_s: float = setting("s", above=0.0, high=3600.0)
    """Time of every joint slower than stall_velocity, not at target, that ends the step as "stall"."""
    start_u: tuple[float, ...] = setting("u", per_joint=PER_JOINT_LIST, low=0.0, high=1.0)
    """Joint coordinates of the pose reset() drives to."""
    reset_timeout_s: float = setting("s", above=0.0, high=3600.0)
    """Robot time reset() waits for the start pose."""


@dataclass(frozen=True)
class EmulatorSettings:
    """[emulator]: the simulated robot behind the emulated firmware (`modelac emulate`)."""

    sim_robot: str = setting("name")
    """robots/<name> the emulator simulates (a pybullet robot with the same joints)."""
    wheel_offset_x_m: float = setting("m", low=-100.0, high=100.0)
    """Wheel axle position along the body, from its centre."""


@dataclass(frozen=True)
class SerialSettings:
    """The tables of a serial robot beyond [joints], [reward] and [step]."""

    calibration: SerialCalibration
    safety: SerialSafety
    link: SerialLinkSettings
    emulator: EmulatorSettings


BACKEND_TABLES: dict[str, dict[str, type]] = {
    "pybullet": {"physics": PybulletPhysics, "step": PybulletStepRules},
    "serial": {"calibration": SerialCalibration, "safety": SerialSafety, "link": SerialLinkSettings,
               "step": SerialStepRules, "emulator": EmulatorSettings},
}
"""The settings tables of each backend, by table name."""


# ------------------------------------------------------------------ parsing


def _number(where: str, meta, raw) -> float:
    value = checks.number(where, raw, low=meta["low"], above=meta["above"], high=meta["high"], below=meta["below"])
    if meta.get("nonzero") and value == 0:
        raise InputError(f"{where} must not be 0")
    return value


def _value(where: str, f: dataclasses.Field, kind, raw, n_joints: int):
    meta = f.metadata
    if kind is float:
        return _number(where, meta, raw)
    if kind is int:
        low, high = (None if meta[k] is None else int(meta[k]) for k in ("low", "high"))
        return checks.integer(where, raw, low=low, high=high)
    if kind is str:
        text = checks.text(where, raw)
        if meta["choices"]:
            return checks.choice(where, text, meta["choices"])
        if not text.strip():
            raise InputError(f"{where} must not be empty")
        return text
    if kind == tuple[str, ...]:
        if not isinstance(raw, list) or not all(isinstance(v, str) and v.strip() for v in raw):
            raise InputError(f"{where} must be a list of names (non-empty strings), got {raw!r}")
        if meta["length"] is not None and len(raw) != meta["length"]:
            raise InputError(f"{where} must name {meta['length']} items, got {len(raw)}")
        twice = sorted({v for v in raw if raw.count(v) > 1})
        if twice:
            raise InputError(f"{where} names {', '.join(map(repr, twice))} more than once")
        return tuple(raw)
    if kind == tuple[float, ...]:
        if meta["per_joint"] == PER_JOINT_EACH and not isinstance(raw, list):
            raw = [raw] * n_joints
        if not isinstance(raw, list) or len(raw) != n_joints:
            each = "a number or " if meta["per_joint"] == PER_JOINT_EACH else ""
            raise InputError(f"{where} must be {each}a list of {n_joints} numbers (one per joint), got {raw!r}")
        return tuple(_number(where, meta, v) for v in raw)
    raise TypeError(f"no parser for settings of type {kind}")  # a programming error in this module


def parse_table(cls: type, table, path: Path, name: str, n_joints: int):
    """Read TOML table [name] of the file `path` into the settings class `cls`, checking every key."""
    if not isinstance(table, dict):
        raise InputError(f"{path}: [{name}] must be a table")
    kinds = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key in table:
        if key not in fields:
            raise InputError(f"{path}: unknown key {key!r} in [{name}] (known: {', '.join(fields)})")
    values = {}
    for key, f in fields.items():
        if key not in table:
            if f.default is dataclasses.MISSING:
                raise InputError(f"{path}: [{name}] lacks the key {key!r}")
            continue
        values[key] = _value(f"{path}: [{name}] {key}", f, kinds[key], table[key], n_joints)
    return cls(**values)


def unit_of(cls: type, key: str) -> str:
    """The unit of setting `key` of the settings class `cls`."""
    return next(f.metadata["unit"] for f in dataclasses.fields(cls) if f.name == key)
