"""Benchmark: reading a large experience log as `fit-model` does (issue 14: the damage checks
may cost at most 1.2x the unchecked read).

    .venv/bin/python bench/read_log.py [--steps 1000000] [--keep DIR] [--repeats 7]

Writes (or reuses, with --keep) bench/fit_model.py's synthetic log, then times `read_log` with
fit-model's fields, `repeats` times, and prints the fastest wall and CPU time. Run it once from
each checkout to compare (PYTHONPATH selects the code); the fastest of several runs is the figure
least disturbed by other work on the machine.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from fit_model import write_log  # noqa: E402
from modelac_cli.backends.spec import load_robot  # noqa: E402
from modelac_cli.pipeline.fit_model import STEP_KEYS  # noqa: E402
from modelac_cli.store.episode_log import read_log  # noqa: E402


def cpu_with_children() -> float:
    """CPU seconds of this process and its finished children (a reader may fork one)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--keep", type=Path, default=None, help="write the log here and keep it")
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        log = (args.keep or Path(tmp)) / "synthetic.h5"
        if not log.exists():
            write_log(log, load_robot("crawler"), args.steps, np.random.default_rng(0))
        walls, cpus = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), cpu_with_children()
            read_log(log, fields=STEP_KEYS)
            walls.append(time.perf_counter() - t0)
            cpus.append(cpu_with_children() - c0)
    print(f"read_log of {args.steps:,} steps ({log.stat().st_size / 1e6:.0f} MB) from {read_log.__module__}: "
          f"fastest wall {min(walls):.3f} s, median {np.median(walls):.3f} s, fastest cpu (with children) {min(cpus):.3f} s "
          f"(load average {os.getloadavg()[0]:.1f})")


if __name__ == "__main__":
    main()
