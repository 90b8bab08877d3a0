"""A following camera for simulated robots: the robot through pybullet's tiny renderer, the ground
painted in numpy.

The tiny renderer's cost is per covered pixel, and the ground plane covers most of a frame: at
240 x 180 a frame took ~10 ms with the plane and ~1.3 ms without it. So the plane's visual is made
transparent (the renderer then skips it; its collision shape is untouched) and every pixel the
robot does not cover gets the ground checkerboard where the pixel's ray meets z = 0, computed from
the same view and projection matrices the renderer used. The robot's shadow is lost.
"""

from __future__ import annotations

import numpy as np

TILE_M = 0.25
"""Side of a ground checker tile, metres."""
GROUND_RGB = (np.array([222, 226, 232]), np.array([128, 150, 190]))
SKY_RGB = np.array([235, 240, 248])
FADE_M = (2.0, 6.0)
"""Ground distance over which the checkerboard fades into the sky colour, metres."""
DISTANCE_M, YAW_DEG, PITCH_DEG, FOV_DEG = 0.7, 45.0, -30.0, 60.0


FADE_LEVELS = 16


def _matrix(values) -> np.ndarray:
    """pybullet's 16 floats (column-major) as a 4x4 array."""
    return np.asarray(values, dtype=np.float64).reshape(4, 4).T


def _palette() -> np.ndarray:
    """(2 * FADE_LEVELS, 3) uint8: tile colour `odd` faded `level` steps toward the sky."""
    fade = np.linspace(0.0, 1.0, FADE_LEVELS)[:, None]
    return np.concatenate([np.round(c * (1.0 - fade) + SKY_RGB * fade) for c in GROUND_RGB]).astype(np.uint8)


PALETTE = _palette()


class GroundPainter:
    """The checkerboard z = 0 as seen by a pinhole camera of fixed orientation and projection.

    Per pixel the ray direction d is fixed, so the ray from eye e meets the ground at
    e_xy - e_z (d_xy / d_z): the slopes d_xy / d_z are computed once, a frame costs a few array
    operations (~0.5 ms at 240 x 180)."""

    def __init__(self, view, proj, width: int, height: int):
        inv = np.linalg.inv(_matrix(proj) @ _matrix(view))
        x = (np.arange(width) + 0.5) / width * 2.0 - 1.0
        y = 1.0 - (np.arange(height) + 0.5) / height * 2.0
        gx, gy = np.meshgrid(x, y)
        ends = []
        for z in (-1.0, 1.0):
            world = np.stack([gx, gy, np.full_like(gx, z), np.ones_like(gx)], axis=-1) @ inv.T
            ends.append(world[..., :3] / world[..., 3:4])
        d = ends[1] - ends[0]
        self.down = d[..., 2] < -1e-9
        dz = np.where(self.down, d[..., 2], -1.0)
        self.sx = (d[..., 0] / dz).astype(np.float32)
        self.sy = (d[..., 1] / dz).astype(np.float32)
        self.reach = np.hypot(self.sx, self.sy)
        self._level_key, self._level = None, None

    @staticmethod
    def cache_key(view, proj, width: int, height: int) -> tuple:
        """Orientation and projection only: a camera that moves without turning keeps its painter."""
        m = _matrix(view)
        return (width, height, tuple(np.round(m[:3, :3], 9).ravel()), tuple(np.round(proj, 9)))

    def paint(self, view) -> np.ndarray:
        """(H, W, 3) uint8 ground and sky for the camera at `view`."""
        inv = np.linalg.inv(_matrix(view))
        ex, ey, ez = (float(v) for v in inv[:3, 3])
        ix = np.floor((ex - ez * self.sx) * (1.0 / TILE_M)).astype(np.int32)
        iy = np.floor((ey - ez * self.sy) * (1.0 / TILE_M)).astype(np.int32)
        ix += iy
        ix &= 1
        ix *= FADE_LEVELS
        ix += self._levels(ez)
        return np.take(PALETTE, ix, axis=0)

    def _levels(self, ez: float) -> np.ndarray:
        """Fade level per pixel for an eye at height ez (cached: the height barely changes)."""
        key = round(ez, 3)
        if self._level_key != key:
            fade = np.clip((key * self.reach - FADE_M[0]) / (FADE_M[1] - FADE_M[0]), 0.0, 1.0)
            self._level = np.where(self.down, np.round(fade * (FADE_LEVELS - 1)), FADE_LEVELS - 1).astype(np.int32)
            self._level_key = key
        return self._level


_painters: dict[tuple, GroundPainter] = {}


def follow_frame(pb, client: int, body: int, plane: int, width: int, height: int) -> np.ndarray:
    """(height, width, 3) uint8 picture of `body` from a camera that follows its base position."""
    pos = pb.getBasePositionAndOrientation(body, physicsClientId=client)[0]
    view = pb.computeViewMatrixFromYawPitchRoll(
        cameraTargetPosition=pos, distance=DISTANCE_M, yaw=YAW_DEG, pitch=PITCH_DEG, roll=0.0, upAxisIndex=2,
        physicsClientId=client,
    )
    proj = pb.computeProjectionMatrixFOV(fov=FOV_DEG, aspect=width / height, nearVal=0.01, farVal=10.0, physicsClientId=client)
    pb.changeVisualShape(plane, -1, rgbaColor=[1.0, 1.0, 1.0, 0.0], physicsClientId=client)  # the renderer skips it
    _, _, rgba, depth, _ = pb.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER,
                                             flags=pb.ER_NO_SEGMENTATION_MASK, physicsClientId=client)
    rgb = np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3]
    empty = np.asarray(depth, dtype=np.float64).reshape(height, width) >= 1.0
    key = GroundPainter.cache_key(view, proj, width, height)
    painter = _painters.get(key)
    if painter is None:
        painter = _painters.setdefault(key, GroundPainter(view, proj, width, height))
    out = painter.paint(view)
    np.copyto(out, rgb, where=~empty[..., None])
    return out
