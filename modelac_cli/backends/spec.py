"""Robot descriptions: `RobotSpec` and `PoseSet`, loaded from `robots/<name>/robot.toml` and `poses.toml`.

A robot's description is data, not code (DESIGN 2). This module finds the `robots/` folder from a
checkout or from an installed wheel, parses the two TOML files and checks them, so every later stage
can rely on consistent dimensions.

Joint coordinates: every joint has a normalised coordinate u in [0, 1] with the same meaning on every
leg (hip u=1 swung backward, knee u=1 foot lifted). `u0[j]` and `u1[j]` are the joint angles in
radians at u=0 and u=1; their order encodes the sign, so mirrored legs just swap them.
"""

from __future__ import annotations

import hashlib
import tomllib
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.protocol import Calibration
from modelac_cli.backends.robot_folder import POSES_FILE, ROBOT_FILE, available_robots, check_urdf, digest_of, find_folder, reference_of, robots_root, stored_folder, urdf_path
from modelac_cli.backends.settings import (
    BACKEND_TABLES,
    N_TOUCH,
    JointSettings,
    PybulletPhysics,
    PybulletStepRules,
    RewardSettings,
    SerialSettings,
    SerialStepRules,
    parse_table,
)
from modelac_cli.errors import InputError
from modelac_cli.tasks import task_info

__all__ = ["N_TOUCH", "END_REASONS", "PoseSet", "RobotSpec", "available_robots", "load_poses", "load_robot", "load_robot_folder",
           "load_robot_of", "robots_root"]

END_REASONS = ("reached", "touch", "stall", "timeout", "fallen")
"""Why a decision step ended, by code: 0 all joints within tolerance of the target, 1 the debounced
touch vector changed, 2 the joints stalled, 3 the step timed out."""


@dataclass(frozen=True)
class PoseSet:
    """The action set: target poses in joint coordinates.

    bits: (A, J) int8, the binary patterns; targets_u: (A, J) float64, u = margin + (1 - 2 margin) b.
    """

    names: tuple[str, ...]
    bits: np.ndarray
    margin: float
    digest: str

    @property
    def targets_u(self) -> np.ndarray:
        return self.margin + (1.0 - 2.0 * self.margin) * self.bits.astype(np.float64)

    @property
    def n_actions(self) -> int:
        return len(self.names)

    def patterns(self) -> list[str]:
        return ["".join(str(int(b)) for b in row) for row in self.bits]


@dataclass(frozen=True)
class RobotSpec:
    """Everything the algorithm and the stores need to know about one robot.

    Angles in radians, forces in newtons, times in seconds. The observation vector is
    (q_0..q_{J-1} in radians, c_0..c_3 touch bits), dimension J + 4. The backend's settings are
    typed (backends/settings.py), read and checked once by `load_robot`: `step` (the end rules of a
    decision step) for every robot, `physics` for a pybullet robot, `serial` for a serial one.
    """

    name: str
    backend: str
    joint_names: tuple[str, ...]
    u0: np.ndarray
    u1: np.ndarray
    poses: PoseSet
    step: PybulletStepRules | SerialStepRules
    reward: RewardSettings = RewardSettings()
    physics: PybulletPhysics | None = None
    serial: SerialSettings | None = None
    digest: str = ""
    """Digest of robot.toml and, for a pybullet robot, its URDF (robot_folder.digest_of)."""
    folder: Path | None = None
    stored_folder: str = ""
    """What stored files record to find the folder again: "" for a robot of the package's
    robots/, else the folder's absolute path (robot_folder.stored_folder)."""
    poses_file: str = ""
    """The poses file given in place of the folder's poses.toml (absolute path), or ""."""

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def obs_dim(self) -> int:
        return self.n_joints + N_TOUCH

    @property
    def lift_joints(self) -> list[int]:
        """(4,) index of the joint that lifts foot k: joints are leg-major (FL, FR, BL, BR), J / 4
        per leg, and each leg's last joint lifts its foot (crawler: the knee; A1: the calf)."""
        per_leg = self.n_joints // N_TOUCH
        return [per_leg * (k + 1) - 1 for k in range(N_TOUCH)]

    def u_to_angle(self, u: np.ndarray) -> np.ndarray:
        """u: (..., J) in [0, 1] -> joint angles (..., J) in radians."""
        return self.u0 + np.asarray(u, dtype=np.float64) * (self.u1 - self.u0)

    def angle_to_u(self, q: np.ndarray) -> np.ndarray:
        return (np.asarray(q, dtype=np.float64) - self.u0) / (self.u1 - self.u0)

    def obs_center_scale(self) -> tuple[np.ndarray, np.ndarray]:
        """Default quantiser scaling (DESIGN 1): joints to [-1, 1] over u in [0, 1], touch bits as 0/1.

        Returns center (D,) and scale (D,) with z = (x - center) * scale.
        """
        center = np.concatenate([(self.u0 + self.u1) / 2.0, np.zeros(N_TOUCH)])
        scale = np.concatenate([2.0 / (self.u1 - self.u0), np.ones(N_TOUCH)])
        return center, scale

    @property
    def task(self) -> str:
        """The task the robot's rewards are paid for ([reward] task, or --task: with_task)."""
        return self.reward.task

    @property
    def reward_unit(self) -> str:
        """The unit of a step's reward under the robot's task (mm for forward and backward, mrad
        for the turn tasks)."""
        return task_info(self.task).reward_unit

    def with_task(self, task: str | None) -> "RobotSpec":
        """This robot paid for `task` (a name checked by the caller; None: its own)."""
        if task is None or task == self.task:
            return self
        return replace(self, reward=replace(self.reward, task=task))

    def to_attrs(self) -> dict:
        """A flat description stored with every file this robot produced."""
        return {
            "robot": self.name,
            "robot_folder": self.stored_folder,
            "robot_digest": self.digest,
            "joint_names": ",".join(self.joint_names),
            "task": self.task,
            "reward_unit": self.reward_unit,
            "reward_frame": self.reward.frame,
            "turn_penalty_mm_per_rad": self.reward.turn_penalty_mm_per_rad,
            "net_turn_penalty_mm_per_rad": self.reward.net_turn_penalty_mm_per_rad,
            "net_turn_window_s": self.reward.net_turn_window_s,
            "drift_penalty_mrad_per_mm": self.reward.drift_penalty_mrad_per_mm,
            "poses": ",".join(self.poses.patterns()),
            "pose_names": ",".join(self.poses.names),
            "pose_margin": self.poses.margin,
            "poses_digest": self.poses.digest,
            "poses_file": self.poses_file,
        }


def _load_toml(path: Path, what: str = "robot file") -> tuple[dict, str]:
    """A TOML file's table and the digest of its bytes; one line (InputError) for a file that is
    missing, a folder, unreadable, not UTF-8 or not TOML."""
    try:
        raw = path.read_bytes()
        return tomllib.loads(raw.decode("utf-8")), hashlib.sha256(raw).hexdigest()[:16]
    except FileNotFoundError:
        raise InputError(f"missing {what} {path}") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, give the {what} (TOML)") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the {what} ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path} is not valid TOML: {' '.join(str(exc).split())}") from None


POSES_KEYS = ("margin", "pose")
"""What a poses file holds: `margin` and the `[[pose]]` tables."""
POSE_KEYS = ("name", "bits")
"""What one [[pose]] table holds."""
MARGIN_DEFAULT = 0.1
MIN_POSES = 2
"""A pose set offers a choice: at least two poses (one would leave the learner nothing to learn)."""


def load_poses(path: Path, n_joints: int) -> PoseSet:
    """Parse a poses file: `margin = 0.1` (in [0, 0.5)) and at least two `[[pose]]` tables, each
    with `bits` ("10101010": one 0/1 digit per joint) and an optional `name` (default: the bits);
    names and bit patterns are distinct. Anything else is one line naming the file and the key."""
    path = Path(path)
    doc, digest = _load_toml(path, "poses file")
    unknown = [key for key in doc if key not in POSES_KEYS]
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r} in the poses file (it holds margin and [[pose]] tables)")
    margin = checks.number(f"{path}: margin", doc.get("margin", MARGIN_DEFAULT), low=0.0, below=0.5)
    entries = doc.get("pose", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{path}: pose must be [[pose]] tables, each with bits = \"0101...\" and a name, got {entries!r}")
    if len(entries) < MIN_POSES:
        raise InputError(f"{path}: a pose set needs at least {MIN_POSES} [[pose]] entries, got {len(entries)}")
    names, rows, seen = [], [], {}
    for i, entry in enumerate(entries):
        extra = [key for key in entry if key not in POSE_KEYS]
        if extra:
            raise InputError(f"{path}: pose {i}: unknown key {extra[0]!r} (a pose has {' and '.join(POSE_KEYS)})")
        bits = entry.get("bits")
        if not isinstance(bits, str) or len(bits) != n_joints or set(bits) - {"0", "1"}:
            raise InputError(f"{path}: pose {i} bits {bits!r} must be {n_joints} digits of 0/1")
        name = entry.get("name", bits)
        if not isinstance(name, str) or not name.strip() or "," in name:
            raise InputError(f"{path}: pose {i} name must be a non-empty text without commas, got {name!r}")
        for key, value in (("name", name), ("bits", bits)):
            if (key, value) in seen:
                raise InputError(f"{path}: pose {i} has the {key} {value!r} of pose {seen[(key, value)]}; every pose needs its own")
            seen[(key, value)] = i
        names.append(name)
        rows.append([int(b) for b in bits])
    return PoseSet(tuple(names), np.array(rows, dtype=np.int8), margin, digest)


TOP_LEVEL_KEYS = ("backend", "joints", "reward")
"""What every robot.toml holds besides its backend's tables (settings.BACKEND_TABLES)."""


def load_robot(name: str, poses_file: Path | None = None) -> RobotSpec:
    """Load a robot by `name`: a robot of the package's robots/ or the path of a robot folder
    anywhere on disk (robot_folder.find_folder), with its poses.toml or another poses file."""
    root = robots_root()
    return load_robot_folder(find_folder(name, root), poses_file, root=root)


def load_robot_folder(folder: Path, poses_file: Path | None = None, *, root: Path | None = None) -> RobotSpec:
    """Load the robot described by folder/robot.toml; its name is the folder's. `root`: the
    package's robots/ (what stored files need not record, robot_folder.stored_folder).

    Every table is read into its settings class here, once; an unknown or missing key, or (pybullet)
    a URDF, joint or foot link that does not exist, is one line naming the file and the key
    (InputError)."""
    folder = Path(folder).resolve()
    path = folder / ROBOT_FILE
    doc, _ = _load_toml(path)
    backend = doc.get("backend")
    if backend not in BACKEND_TABLES:
        raise InputError(f"{path}: backend must be one of {', '.join(BACKEND_TABLES)}, got {backend!r}")
    tables = BACKEND_TABLES[backend]
    for key in doc:
        if key not in TOP_LEVEL_KEYS and key not in tables:
            raise InputError(f"{path}: unknown table or key {key!r} (a {backend} robot has {', '.join([*TOP_LEVEL_KEYS, *tables])})")
    joints_doc = doc.get("joints", {})
    names = joints_doc.get("names") if isinstance(joints_doc, dict) else None
    n_joints = len(names) if isinstance(names, list) else 0
    joints = parse_table(JointSettings, joints_doc, path, "joints", n_joints)
    u0, u1 = np.array(joints.u0, dtype=np.float64), np.array(joints.u1, dtype=np.float64)
    if not names or np.any(u0 == u1):
        raise InputError(f"{path}: [joints] needs at least one joint, and u0 != u1 for every joint")
    if n_joints % N_TOUCH:
        raise InputError(f"{path}: [joints] names: {n_joints} joints do not make {N_TOUCH} legs of equal joints (leg-major, FL, FR, BL, BR)")
    parsed = {table: parse_table(cls, doc.get(table, {}), path, table, n_joints) for table, cls in tables.items()}
    files = [path]
    if backend == "pybullet":
        physics = parsed["physics"]
        urdf = urdf_path(physics.urdf, folder)
        check_urdf(path, physics.urdf, urdf, joints.names, physics.foot_links)
        files.append(urdf)
    serial = None
    if backend == "serial":
        serial = SerialSettings(parsed["calibration"], parsed["safety"], parsed["link"], parsed["emulator"])
        try:
            Calibration.from_settings(serial.calibration, serial.safety)
        except ValueError as exc:
            raise InputError(f"{path}: [calibration] and [safety] do not fit: {exc}") from None
    return RobotSpec(
        name=folder.name,
        backend=backend,
        joint_names=joints.names,
        u0=u0,
        u1=u1,
        poses=load_poses(poses_file or folder / POSES_FILE, n_joints),
        step=parsed["step"],
        reward=parse_table(RewardSettings, doc.get("reward", {}), path, "reward", n_joints),
        physics=parsed.get("physics"),
        serial=serial,
        digest=digest_of(files),
        folder=folder,
        stored_folder=stored_folder(folder, root or robots_root()),
        poses_file=str(Path(poses_file).resolve()) if poses_file else "",
    )


def load_robot_of(attrs) -> RobotSpec:
    """The robot a stored file (log or snapshot attributes) was made with: its folder, found by
    name or by the recorded path, with the poses file it recorded (robot_folder.reference_of)."""
    poses = str(attrs.get("poses_file", "") or "")
    return load_robot(reference_of(attrs), Path(poses) if poses else None)
