"""Is the simulated floor isotropic? Where a gait ends up heading, from several postures and start
headings.

    .venv/bin/python bench/floor.py [--robot crawler|PATH] [--cycle 6,7 | --snapshot S.h5] [--start-yaw 0,45]
                                    [--postures 6] [--steps 1500] [--every 150]

--snapshot walks a trained policy instead of the cycle (sampled, drawing from the warm-up's
generator; the robot is the snapshot's). From each start heading (degrees from the world's +x
axis: the robot's [physics] start_yaw_deg replaced) and each of --postures warm-ups (5 uniform
random poses, generator seeded 100 + k), the gait runs --steps decision steps. Printed per run:
the body's heading every --every steps, in units of 45 degrees of the world frame (so +1.00 is
the world's diagonal x = y), how far the last heading is from the nearest diagonal, and the speed
along the start heading. On an isotropic floor a gait's heading would not care where the world's
axes are; on pybullet's plane the crawler's headings lock onto odd multiples of 45 degrees of the
world, whatever heading it started at
(docs/lab/notebook.md#19-the-floor-steers-pybullets-friction-has-four-preferred-headings).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.backends.pybullet_robot import yaw_of  # noqa: E402
from modelac_cli.backends.registry import open_robot  # noqa: E402
from modelac_cli.backends.spec import load_robot  # noqa: E402
from modelac_cli.pipeline import snapshots  # noqa: E402
from modelac_cli.pipeline.controllers import CyclePolicy, RandomPolicy, make_snapshot_policy, parse_cycle  # noqa: E402
from modelac_cli.pipeline.rollout import rollout  # noqa: E402

WARMUP_POSES = 5


class _Headings:
    """A controller wrapper that keeps every step's body heading."""

    def __init__(self, inner):
        self.inner, self.yaws = inner, []

    def act(self, obs, step):
        return self.inner.act(obs, step)

    def observe(self, obs, action, result):
        self.inner.observe(obs, action, result)
        self.yaws.append(yaw_of(result.body_pose[3:]))  # body pose: x, y, z, then the quaternion


def walk(spec, make_controller, start_yaw_deg: float, posture: int, steps: int) -> tuple[np.ndarray, float]:
    """(headings (steps,) unwrapped, rad in the world frame; speed mm/s along the start heading)
    of make_controller(rng)'s gait after warm-up `posture` (rng seeded 100 + posture)."""
    spec = dataclasses.replace(spec, physics=dataclasses.replace(spec.physics, start_yaw_deg=start_yaw_deg))
    robot = open_robot(spec, seed=0)
    rng = np.random.default_rng(100 + posture)
    try:
        obs = robot.reset(0)
        rollout(robot, RandomPolicy(spec.poses.n_actions, rng), WARMUP_POSES, obs=obs)
        rec = _Headings(make_controller(rng))
        stats = rollout(robot, rec, steps, obs=robot.observe())
    finally:
        robot.close()
    return np.unwrap(rec.yaws), stats.speed


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robot", default="crawler")
    p.add_argument("--cycle", default="6,7")
    p.add_argument("--snapshot", help="walk this trained policy (sampled) instead of the cycle")
    p.add_argument("--start-yaw", default="0,45", help="start headings, degrees from the world's +x, comma-separated")
    p.add_argument("--postures", type=int, default=6)
    p.add_argument("--steps", type=int, default=1500)
    p.add_argument("--every", type=int, default=150)
    args = p.parse_args()
    if args.snapshot:
        snap = snapshots.read(args.snapshot)
        spec = snapshots.robot_of(snap, None)
        gait = args.snapshot

        def make_controller(rng):
            return make_snapshot_policy(snap, rng, False, spec)[0]
    else:
        spec = load_robot(args.robot)
        cycle = parse_cycle(args.cycle, spec.poses.n_actions)
        gait = f"cycle:{args.cycle}"

        def make_controller(rng):
            return CyclePolicy(cycle)
    if spec.physics is None:
        sys.exit(f"bench/floor.py: robot {spec.name!r} is not simulated")
    marks = list(range(args.every - 1, args.steps, args.every))
    print(f"{spec.name}, {gait}, {args.steps} steps after {WARMUP_POSES} random poses; "
          f"heading in units of 45 degrees of the world frame after every {args.every} steps\n")
    print("| start heading | posture | " + " | ".join(str(m + 1) for m in marks) + " | off a diagonal at the end | speed mm/s |")
    print("|---:|---:|" + "---:|" * len(marks) + "---:|---:|")
    for start in (float(v) for v in args.start_yaw.split(",")):
        for k in range(args.postures):
            h, speed = walk(spec, make_controller, start, k, args.steps)
            units = h / (math.pi / 4)
            off = abs(math.remainder(h[-1] - math.pi / 4, math.pi / 2))  # rad to the nearest odd multiple of 45
            cells = " | ".join(f"{units[m]:+.2f}" for m in marks)
            print(f"| {start:g} | {k} | {cells} | {math.degrees(off):.1f} deg | {speed:.1f} |", flush=True)


if __name__ == "__main__":
    main()
