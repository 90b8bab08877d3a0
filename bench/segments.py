"""Reward per second of a training run, segment by segment: what flip trials compare.

    .venv/bin/python bench/segments.py RUN_FOLDER [--length 100] [--from-min M]

Cuts the run's log into consecutive segments of --length decision steps, starting at the first
step begun at or after --from-min robot-minutes (default: the run's own flip_trials_after when it
ran flip trials, else 0), and prints each segment's reward per second over its steps after the
first quarter, the score `train --flip-trials` gives a segment. With flip trials, segments go
normal, trial, trial (N T T) and are labelled so; the normal segments of a run in polish mode
all act with one deterministic table until a trial wins, so their spread is that table's own.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.lab.learners.trials import BURN_FRACTION, PER_BASELINE  # noqa: E402
from modelac_cli.store.episode_log import read_log  # noqa: E402


def segment_rates(reward: np.ndarray, duration: np.ndarray, start: int, length: int) -> np.ndarray:
    """Reward per second of each whole segment of `length` steps from step `start`, its first
    quarter left out."""
    burn = int(BURN_FRACTION * length)
    n = (reward.size - start) // length
    rates = np.empty(n)
    for k in range(n):
        a = start + k * length
        rates[k] = reward[a + burn : a + length].sum() / duration[a + burn : a + length].sum()
    return rates


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run", type=Path, help="a train run folder (log.h5 and config.json)")
    p.add_argument("--length", type=int, default=None, help="steps per segment (default: the run's flip_trials, else 100)")
    p.add_argument("--from-min", type=float, default=None, help="robot-minutes before the first segment")
    args = p.parse_args()
    config = json.loads((args.run / "config.json").read_text())["config"]
    trials = int(config.get("flip_trials", 0))
    length = args.length or trials or 100
    after_min = args.from_min if args.from_min is not None else (float(config.get("flip_trials_after", 0.0)) if trials else 0.0)
    log = read_log(args.run / "log.h5")
    reward = np.asarray(log.steps["reward"], dtype=np.float64)
    duration = np.asarray(log.steps["duration_s"], dtype=np.float64)
    begun = np.concatenate([[0.0], np.cumsum(duration)[:-1]])  # robot time at each step's start
    start = int(np.searchsorted(begun, 60.0 * after_min))  # as the learner counts it
    rates = segment_rates(reward, duration, start, length)
    before = slice(max(0, start - 1000), start)
    if start:
        print(f"the 1000 steps before step {start}: {reward[before].sum() / duration[before].sum():.0f} reward per second")
    cycle = PER_BASELINE + 1  # one normal segment, then the trials
    labels = ["N" if k % cycle == 0 else "T" for k in range(rates.size)] if trials else [""] * rates.size
    print(f"{rates.size} segments of {length} steps from {after_min:g} robot-minutes (step {start}), reward per second:")
    print(" ".join(f"{lab}{r:.0f}" for lab, r in zip(labels, rates)))
    if trials:
        normal = rates[0::cycle]
        print(f"normal segments: median {np.median(normal):.0f}, range [{normal.min():.0f}, {normal.max():.0f}]; "
              f"trials: median {np.median(np.delete(rates, np.s_[0::cycle])):.0f}")


if __name__ == "__main__":
    main()
