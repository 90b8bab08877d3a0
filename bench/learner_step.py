"""Benchmark: the learner's whole per-step work for a robot's observation size, without physics.

    .venv/bin/python bench/learner_step.py [--robot crawler|a1|PATH] [--states 13] [--random-steps 3000] [--repeats 5]

Collects `--random-steps` random decision steps of the robot (seed 1000, as bench/learning.py),
fits a `--states` representation on them (fit-model), then feeds the logged steps through a fresh
`train` learner (modelac at the defaults, representation frozen) exactly as `train --replay` does:
per step the controller quantises the raw observation (J + 4 numbers), samples a pose, and learns
(quantise the next observation, model count, TD error, DP critic, actor). Prints milliseconds per
step (median over repeats) and the observation size; physics and logging are not in it.
"""

from __future__ import annotations

import argparse
import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the modelac command line does (cli/main.py), before numpy loads
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.backends.spec import load_robot  # noqa: E402
from modelac_cli.pipeline.collect import CollectConfig, collect  # noqa: E402
from modelac_cli.pipeline.fit_model import FitConfig, fit_model  # noqa: E402
from modelac_cli.pipeline.train.replay import replay_steps  # noqa: E402
from modelac_cli.pipeline.train.config import train_config  # noqa: E402
from modelac_cli.pipeline.train.run import TrainRun  # noqa: E402
from modelac_cli.store.episode_log import read_log  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="crawler", help="a robot of robots/ or the path of a robot folder")
    parser.add_argument("--states", type=int, default=13)
    parser.add_argument("--random-steps", type=int, default=3000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    spec = load_robot(args.robot)
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        log_path, model = folder / "random.h5", folder / "model.h5"
        collect(CollectConfig(robot=args.robot, policy="random", steps=args.random_steps, seed=1000, out=str(log_path)))
        fit_model(FitConfig(logs=(str(log_path),), out=str(model), states=args.states))
        steps = read_log(log_path).steps
        config = train_config("default", robot=args.robot, model=str(model), freeze_states=True, out=str(folder / "run"))
        per_step = []
        for _ in range(args.repeats):
            run = TrainRun.start(config, spec, command_line="bench", folder=folder / "run")
            t0 = time.perf_counter()
            replay_steps(run, steps, 0, args.random_steps, check_actions=False)
            per_step.append((time.perf_counter() - t0) / args.random_steps)
    ms = 1000.0 * statistics.median(per_step)
    print(f"robot {spec.name}: observation of {spec.obs_dim} numbers ({spec.n_joints} joints + 4 touch bits), "
          f"{args.states} states, {spec.poses.n_actions} poses")
    print(f"learner step (quantise, sample, model, TD, DP critic, actor): {ms:.3f} ms "
          f"(median of {args.repeats} x {args.random_steps} steps; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")


if __name__ == "__main__":
    main()
