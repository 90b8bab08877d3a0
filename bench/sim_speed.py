"""Physics substeps per second of a robot's decision loop against raw pybullet stepping (the crawler by default).

The loop: random poses, event detection (joint and touch reads every substep), and every step
logged to an HDF5 experience log, exactly as `modelac collect` runs it. The baseline: the same robot
in the same process, the same pose commands, the same number of substeps per decision step, but
only `stepSimulation` in between. Prints both rates and their ratio (target: at least 0.8).

    .venv/bin/python bench/sim_speed.py [--robot crawler|a1|PATH] [--steps 1500] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

import numpy as np
from modelac_cli.backends.pybullet_robot import PybulletRobot
from modelac_cli.backends.pybullet_world import pb
from modelac_cli.backends.spec import load_robot
from modelac_cli.pipeline.controllers import RandomPolicy
from modelac_cli.pipeline.rollout import open_log, rollout


class Recorder(RandomPolicy):
    """Random poses that remembers what it chose and how many substeps each step took."""

    def __init__(self, n_actions, rng):
        super().__init__(n_actions, rng)
        self.actions, self.substeps = [], []

    def observe(self, obs, action, result):
        self.actions.append(action)
        self.substeps.append(result.substeps)


def loop_rate(spec, steps: int, seed: int, folder: Path) -> tuple[float, list[int], list[int]]:
    robot = PybulletRobot(spec, seed=seed)
    policy = Recorder(spec.poses.n_actions, np.random.default_rng(seed))
    out = folder / f"bench-{seed}.h5"
    writer = open_log(
        out,
        spec,
        {"seed": seed, "policy": "random", "command_line": "bench", "config": {}},
    )
    obs = robot.reset(seed)
    t0 = time.perf_counter()
    rollout(robot, policy, steps, writer=writer, obs=obs)
    writer.close()
    elapsed = time.perf_counter() - t0
    robot.close()
    out.unlink()
    return sum(policy.substeps) / elapsed, policy.actions, policy.substeps


def raw_rate(spec, actions: list[int], substeps: list[int], seed: int) -> float:
    robot = PybulletRobot(spec, seed=seed)
    robot.reset(seed)
    world = robot.world
    targets = spec.u_to_angle(spec.poses.targets_u)
    t0 = time.perf_counter()
    for action, n in zip(actions, substeps):
        world.command(targets[action])
        for _ in range(n):
            pb.stepSimulation(physicsClientId=world.client)
    elapsed = time.perf_counter() - t0
    robot.close()
    return sum(substeps) / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="crawler", help="a pybullet robot of robots/ or the path of a robot folder")
    parser.add_argument("--steps", type=int, default=1500, help="decision steps per measurement")
    parser.add_argument("--repeats", type=int, default=3, help="interleaved repeats; medians are reported")
    args = parser.parse_args()
    spec = load_robot(args.robot)
    loops, raws = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(args.repeats):
            rate, actions, substeps = loop_rate(spec, args.steps, seed=r, folder=Path(tmp))
            loops.append(rate)
            raws.append(raw_rate(spec, actions, substeps, seed=r))
    loop, raw = statistics.median(loops), statistics.median(raws)
    print(f"robot {spec.name}: {spec.n_joints} joints, {args.steps} decision steps x {args.repeats} repeats")
    print(f"decision loop (events + touch + HDF5 log): {loop:10.0f} substeps/s")
    print(f"raw pybullet stepSimulation             : {raw:10.0f} substeps/s")
    print(f"ratio loop/raw                          : {loop / raw:10.3f}  (target >= 0.8)")


if __name__ == "__main__":
    main()
