"""Benchmark: `fit-model` over a million stored steps (DESIGN 6: "in seconds").

    .venv/bin/python bench/fit_model.py [--robot crawler|a1|PATH] [--steps 1000000] [--keep DIR]

Writes a synthetic experience log of the robot (the crawler by default) with `LogWriter` (its
attributes, every step field of store/schema.py) into a temporary folder: each step commands a
random pose and the joints move part of the way toward it with noise, clipped to the calibrated
ranges; a foot touches when its lifting joint (the crawler's knee, the A1's calf) is low
(u < 0.5), with 2% of bits flipped (contact chatter); obs_t is
next_obs_t-1 within an episode of 1000 steps. Then times `fit_model` at the default threshold
(2.0) and with `--states 46` (threshold search), and prints steps per second (target: 200,000),
with the time split into read, quantise (including the search), count and write.
"""

from __future__ import annotations

import argparse
import os
import sys

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # as the modelac command line does (cli/main.py), before numpy loads
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.backends.spec import END_REASONS, N_TOUCH, load_robot  # noqa: E402
from modelac_cli.pipeline import fit_model as fm  # noqa: E402
from modelac_cli.pipeline.rollout import open_log  # noqa: E402

TARGET_STEPS_PER_S = 200_000
EPISODE_STEPS = 1000
BATCH_STEPS = 200_000
MOVE_FRACTION = 0.6  # share of the way to the target a step covers
U_NOISE = 0.05  # sd of the joint noise, u units
TOUCH_FLIP = 0.02  # share of touch bits flipped


def synthetic_steps(spec, n: int, rng: np.random.Generator) -> dict:
    """n steps of plausible data of the robot: every field of schema.step_fields."""
    J, targets = spec.n_joints, spec.poses.targets_u
    action = rng.integers(spec.poses.n_actions, size=n).astype(np.int32)
    episode = (np.arange(n) // EPISODE_STEPS).astype(np.int32)
    # a random walk toward the commanded poses, all episodes side by side; each starts at u = 0.5
    n_ep = -(-n // EPISODE_STEPS)
    goal = np.full((n_ep * EPISODE_STEPS, J), 0.5)
    goal[:n] = targets[action]
    goal = goal.reshape(n_ep, EPISODE_STEPS, J)
    noise = rng.normal(0.0, U_NOISE, size=goal.shape)
    u = np.empty((n_ep, EPISODE_STEPS + 1, J))
    u[:, 0] = 0.5
    for t in range(EPISODE_STEPS):
        u[:, t + 1] = np.clip(u[:, t] + MOVE_FRACTION * (goal[:, t] - u[:, t]) + noise[:, t], 0.0, 1.0)
    knees = u[..., spec.lift_joints]
    touch = ((knees < 0.5) ^ (rng.random(knees.shape) < TOUCH_FLIP)).astype(np.float64)
    x = np.concatenate([spec.u_to_angle(u), touch], axis=2)  # (episodes, steps + 1, D)
    obs = x[:, :-1].reshape(-1, spec.obs_dim)[:n].copy()
    next_obs = x[:, 1:].reshape(-1, spec.obs_dim)[:n].copy()
    duration = rng.uniform(0.05, 0.5, size=n)
    body = np.zeros((n, 7))
    body[:, 6] = 1.0
    return {
        "obs": obs,
        "next_obs": next_obs,
        "action": action,
        "target_u": targets[action],
        "reward": rng.normal(1.0, 5.0, size=n),
        "duration_s": duration,
        "end_reason": rng.integers(len(END_REASONS), size=n).astype(np.int8),
        "touch": next_obs[:, -N_TOUCH:].astype(np.int8),
        "body_pose": body,
        "wall_time": 1.7e9 + np.cumsum(duration),
        "robot_time_s": duration,
        "episode": episode,
        "substeps": np.full(n, 60, dtype=np.int32),
    }


def write_log(path: Path, spec, n: int, rng: np.random.Generator) -> None:
    with open_log(
        path,
        spec,
        {"seed": 0, "policy": "synthetic", "command_line": "bench/fit_model.py", "config": {"steps": n}},
    ) as writer:
        for start in range(0, n, BATCH_STEPS):
            writer.add_batch(**synthetic_steps(spec, min(BATCH_STEPS, n - start), rng))


class Timed:
    """Wraps the pipeline's stage functions to add up where fit_model spends its time:
    read (read_logs, concat_steps), search (find_threshold, --states only), quantise+count (the
    rest of `fit`: observation sequence, assigning states, counting the model), summary,
    hash (sha256 of the inputs for provenance) and write (the snapshot and the rest)."""

    STAGES = [(fm, "read_logs", "read"), (fm, "concat_steps", "read"), (fm, "find_threshold", "search"),
              (fm, "fit", "quantise+count"), (fm, "model_summary", "summary"), (fm.snapshots, "input_record", "hash")]
    NESTED = {"quantise+count": "search"}  # fit calls find_threshold: subtract it

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._saved = []

    def __enter__(self):
        for module, name, stage in self.STAGES:
            fn = getattr(module, name)
            self._saved.append((module, name, fn))

            def timed(*args, _fn=fn, _stage=stage, **kwargs):
                t0 = time.perf_counter()
                try:
                    return _fn(*args, **kwargs)
                finally:
                    self.seconds[_stage] = self.seconds.get(_stage, 0.0) + time.perf_counter() - t0

            setattr(module, name, timed)
        return self

    def __exit__(self, *exc):
        for module, name, fn in self._saved:
            setattr(module, name, fn)
        for outer, inner in self.NESTED.items():
            if outer in self.seconds:
                self.seconds[outer] -= self.seconds.get(inner, 0.0)


def bench(label: str, log: Path, out: Path, n: int, **options) -> float:
    with Timed() as timer:
        t0, c0 = time.perf_counter(), time.process_time()
        summary = fm.fit_model(fm.FitConfig(logs=(str(log),), out=str(out), **options))
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    timer.seconds["write"] = wall - sum(timer.seconds.values())
    rate = n / wall
    split = ", ".join(f"{k} {v:.2f}" for k, v in timer.seconds.items())
    mark = "ok" if rate >= TARGET_STEPS_PER_S else "BELOW TARGET"
    print(f"{label:<22} {summary['n_states']:>4} states  wall {wall:5.2f} s  {rate:>9,.0f} steps/s [{mark}]  "
          f"cpu {cpu:5.2f} s  {n / cpu:>9,.0f} steps/cpu-s  (wall s: {split})")
    return rate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--robot", default="crawler", help="a robot of robots/ or the path of a robot folder")
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--keep", type=Path, default=None, help="write the log here and keep it")
    args = parser.parse_args()
    spec = load_robot(args.robot)
    print(f"robot {spec.name}: {spec.n_joints} joints, observation of {spec.obs_dim} numbers")
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.keep or Path(tmp)
        log = folder / "synthetic.h5"
        t0 = time.perf_counter()
        if not log.exists():
            write_log(log, spec, args.steps, np.random.default_rng(0))
        print(f"log of {args.steps:,} steps: {time.perf_counter() - t0:.1f} s to write, {log.stat().st_size / 1e6:.0f} MB")
        print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores (wall times grow with it; cpu times do not)")
        rates = [
            bench("default threshold 2.0", log, folder / "m-default.h5", args.steps),
            bench("--states 46", log, folder / "m46.h5", args.steps, states=46),
        ]
    print(f"target >= {TARGET_STEPS_PER_S:,} steps/s: {'met' if min(rates) >= TARGET_STEPS_PER_S else 'NOT met'}")


if __name__ == "__main__":
    main()
