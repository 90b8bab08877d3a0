"""From raw observations to discrete states: scaling, initial points, quantising stored logs."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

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
        doc = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise InputError(f"{path}: no such points file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(f"{path}: not a TOML points file ({exc})") from None
    rows = []
    for i, entry in enumerate(doc.get("point", [])):
        u, touch = entry.get("u"), entry.get("touch")
        if u is None or touch is None or len(u) != spec.n_joints or len(touch) != N_TOUCH:
            raise InputError(f"{path}: point {i} needs u ({spec.n_joints} numbers) and touch ({N_TOUCH} bits)")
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
