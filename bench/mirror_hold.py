"""A heading hold from the robot's left-right mirror: re-evaluate the runs of a learning-benchmark
folder with each stored policy switched to its mirror image whenever the heading strays.

In its mirror image a policy is given the mirrored observation (legs FL <-> FR and BL <-> BR
swapped, joint by joint in u, and their touch bits) and its pose is mirrored back before it is
commanded; a pose set closed under the mirror is needed (the crawler's and the A1's are: poses 4
and 5 swap). The hold switches when the body's heading is more than --degrees off the heading at
reset, has moved further off since the last switch, and at least --dwell steps have passed since
it. Each run is evaluated as bench/learning.py does (3 trials x 500 steps after 5 random warm-up
poses, trial seeds 10000 + seed + k, sampled); --degrees 0 reproduces its numbers. A probe
(docs/lab/notebook.md#27-the-heading-the-toss-and-the-pose-before): on the simulated crawler it
is level with no hold, because the simulation is not mirror symmetric beyond a step or two.

    .venv/bin/python bench/mirror_hold.py bench/out/v-NAME --hold 20:80 [--hold 30:50 ...] [--method ac]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.backends.pybullet_robot import yaw_of  # noqa: E402
from modelac_cli.backends.spec import N_TOUCH, RobotSpec  # noqa: E402
from modelac_cli.pipeline import snapshots  # noqa: E402
from modelac_cli.pipeline.controllers import make_snapshot_policy  # noqa: E402
from modelac_cli.pipeline.evaluate import EvaluateConfig, run_trials  # noqa: E402

LEG_SWAP = [1, 0, 3, 2]
"""Legs FL, FR, BL, BR -> their mirror images."""


class Mirror:
    """The left-right mirror of a robot's observations and poses (joints leg-major, J / 4 per leg)."""

    def __init__(self, spec: RobotSpec):
        per_leg = spec.n_joints // N_TOUCH
        self.spec = spec
        self.joints = np.array([LEG_SWAP[j // per_leg] * per_leg + j % per_leg for j in range(spec.n_joints)])
        bits = spec.poses.bits
        self.poses = np.empty(len(bits), dtype=int)
        for k, row in enumerate(bits):
            match = np.flatnonzero(np.all(bits == row[self.joints], axis=1))
            if match.size == 0:
                raise SystemExit(f"bench/mirror_hold.py: pose {spec.poses.names[k]} has no mirror image in the pose set")
            self.poses[k] = match[0]

    def obs(self, obs: np.ndarray) -> np.ndarray:
        q, touch = obs[: self.spec.n_joints], obs[self.spec.n_joints:]
        return np.concatenate([self.spec.u_to_angle(self.spec.angle_to_u(q)[self.joints]), touch[LEG_SWAP]])


class HeadingHold:
    """A stored policy's controller run as itself or as its mirror image (see the module docstring)."""

    def __init__(self, inner, mirror: Mirror, degrees: float, dwell: int):
        self.inner, self.mirror, self.limit, self.dwell = inner, mirror, math.radians(degrees), dwell
        self.mirrored, self.switches = False, 0
        self.yaw = self.start = None
        self.since = 0

    def act(self, obs, step):
        if not self.mirrored:
            return self.inner.act(obs, step)
        return int(self.mirror.poses[self.inner.act(self.mirror.obs(obs), step)])

    def observe(self, obs, action, result):
        yaw = yaw_of(result.body_pose[3:7])  # the reset heading is the world's +x (start_yaw_deg 0)
        self.yaw = yaw if self.yaw is None else self.yaw + math.remainder(yaw - self.yaw, math.tau)  # unwrapped
        if self.start is None:
            self.start = self.yaw
        self.since += 1
        off = math.remainder(self.yaw, math.tau)
        if self.limit > 0 and self.since >= self.dwell and abs(off) > self.limit and (self.yaw - self.start) * off > 0:
            self.mirrored, self.switches = not self.mirrored, self.switches + 1
            self.start, self.since = self.yaw, 0


def evaluate_held(snapshot: Path, seed: int, degrees: float, dwell: int) -> float:
    snap = snapshots.read(snapshot)
    spec = snapshots.robot_of(snap, None)
    mirror = Mirror(spec)
    config = EvaluateConfig(snapshot=str(snapshot), steps=500, trials=3, seed=10_000 + seed, greedy=False)
    results = run_trials(spec, lambda rng: HeadingHold(make_snapshot_policy(snap, rng, False, spec)[0], mirror, degrees, dwell), config)
    return float(np.mean([r["forward_speed_mm_s"] for r in results]))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folder", type=Path, help="a bench/learning.py --out folder")
    p.add_argument("--hold", action="append", required=True, help="DEGREES:DWELL_STEPS, repeatable (0:1 = no hold)")
    p.add_argument("--method", default="ac")
    args = p.parse_args()
    holds = [tuple(float(v) for v in h.split(":")) for h in args.hold]
    runs = sorted(args.folder.glob(f"{args.method}-s*/snapshot.h5"), key=lambda f: int(f.parent.name.rsplit("-s", 1)[1]))
    if not runs:
        sys.exit(f"bench/mirror_hold.py: no {args.method}-sK/snapshot.h5 in {args.folder}")
    speeds = {h: [] for h in holds}
    for snap in runs:
        seed = int(snap.parent.name.rsplit("-s", 1)[1])
        for h in holds:
            speeds[h].append(evaluate_held(snap, seed, h[0], int(h[1])))
        print(f"seed {seed}: " + "  ".join(f"{h[0]:g} deg/{h[1]:g}: {speeds[h][-1]:.1f}" for h in holds), flush=True)
    for h in holds:
        a = np.array(speeds[h])
        print(f"hold {h[0]:g} deg, {h[1]:g} steps: mean {a.mean():.1f}, median {np.median(a):.1f}, "
              f">= 0.25 of 371.5: {int((a >= 371.5 / 4).sum())}/{a.size}")


if __name__ == "__main__":
    main()
