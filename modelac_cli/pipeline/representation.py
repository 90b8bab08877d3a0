"""From raw observations to discrete states: scaling, initial points, quantising stored logs."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelac_cli import checks
from modelac_cli.backends.spec import N_TOUCH, RobotSpec
from modelac_cli.core import Quantizer, scale_observations
from modelac_cli.errors import InputError


@dataclass
class Representation:
    """A quantiser plus the scaling that maps raw observations (N, D) into its space."""

    quantizer: Quantizer
    center: np.ndarray
    scale: np.ndarray
    init: str
    prev_pose: bool = False
    """The learner's state also holds the pose commanded last (train --prev-pose): the learner
    has (A + 1) states per point, see `controllers.PrevPose`."""

    def scaled(self, obs: np.ndarray) -> np.ndarray:
        return scale_observations(np.atleast_2d(obs), self.center, self.scale)

    def state(self, obs: np.ndarray, *, grow: bool) -> tuple[int, bool]:
        """State index of one raw observation (D,); with grow, a far observation creates one."""
        s, created = self.quantizer.assign(self.scaled(obs)[0], grow=grow)
        return int(s), created


def pose_points(spec: RobotSpec) -> np.ndarray:
    """The action poses as observations (A, D): joints at their targets and, for the touch bits,
    a foot touching exactly when its leg's lifting joint is planted (bit 0). Raw units (rad, bits).

    Joints are leg-major, J / 4 per leg, and each leg's last joint lifts its foot (the crawler's
    knee, the A1's calf: docs/guide/robots.md)."""
    q = spec.u_to_angle(spec.poses.targets_u)
    lift_bits = spec.poses.bits[:, spec.lift_joints]
    return np.concatenate([q, 1.0 - lift_bits.astype(np.float64)], axis=1)


def points_file(path: Path, spec: RobotSpec) -> np.ndarray:
    """Designer-given points (StateNet style) from TOML: `[[point]] u = [J numbers] touch = [4 bits]`.
    Raw units (rad, bits), shape (K, D)."""
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise InputError(f"{path}: no such points file") from None
    except IsADirectoryError:
        raise InputError(f"{path}: is a folder, give a TOML points file") from None
    except OSError as exc:
        raise InputError(f"{path}: cannot read the points file ({exc.strerror or exc})") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a TOML points file ({' '.join(str(exc).split())})") from None
    unknown = [key for key in doc if key != "point"]
    if unknown:
        raise InputError(f"{path}: unknown key {unknown[0]!r} in the points file (it holds [[point]] tables)")
    entries = doc.get("point", [])
    if not isinstance(entries, list) or not all(isinstance(e, dict) for e in entries):
        raise InputError(f"{path}: point must be [[point]] tables, each with u = [...] and touch = [...], got {entries!r}")
    rows = []
    for i, entry in enumerate(entries):
        u, touch = entry.get("u"), entry.get("touch")
        extra = [key for key in entry if key not in ("u", "touch")]
        if extra:
            raise InputError(f"{path}: point {i}: unknown key {extra[0]!r} (a point has u and touch)")
        if not isinstance(u, list) or len(u) != spec.n_joints or not isinstance(touch, list) or len(touch) != N_TOUCH:
            raise InputError(f"{path}: point {i} needs u ({spec.n_joints} numbers) and touch ({N_TOUCH} bits)")
        u = [checks.number(f"{path}: point {i} u", v, low=0.0, high=1.0) for v in u]
        if not all(isinstance(b, int) and not isinstance(b, bool) and b in (0, 1) for b in touch):
            raise InputError(f"{path}: point {i} touch must be {N_TOUCH} bits (0 or 1), got {touch!r}")
        rows.append(np.concatenate([spec.u_to_angle(np.asarray(u, dtype=np.float64)), np.asarray(touch, dtype=np.float64)]))
    if not rows:
        raise InputError(f"{path}: no [[point]] entries")
    points = np.array(rows)
    if not np.all(np.isfinite(points)):
        raise InputError(f"{path}: points hold NaN or infinite values")
    return points


def initial_points(init: str, spec: RobotSpec) -> np.ndarray:
    """Raw initial points for `--init poses|none|FILE`."""
    if init == "poses":
        return pose_points(spec)
    if init == "none":
        return np.zeros((0, spec.obs_dim))
    return points_file(Path(init), spec)


def new_representation(spec: RobotSpec, init: str, threshold: float) -> Representation:
    center, scale = spec.obs_center_scale()
    raw = initial_points(init, spec)
    points = scale_observations(raw, center, scale) if len(raw) else np.zeros((0, spec.obs_dim))
    return Representation(Quantizer(points, threshold), center, scale, init)
