"""Benchmark: reading a large experience log as `fit-model` does, with the damage checks of
issue 14 against the read as it was before them (they may cost at most 1.2x).

    .venv/bin/python bench/read_log.py [--steps 1000000] [--keep DIR] [--repeats 7]

Writes (or reuses, with --keep) bench/fit_model.py's synthetic log, then times, `repeats` times
each and taking turns, `read_log` with fit-model's fields (checked: the forked probe, sizes
bounded by the file's, every attribute and count checked, HDF5 errors caught) and `unchecked_read`
(the same fields read as read_log did before those checks), and prints the fastest wall and CPU
time of each and their ratio. The fastest of several turns is the figure least disturbed by
other work on the machine. Two settings:
- fresh: each read is the first thing a new interpreter does after its imports, as in
  `fit-model LOG` (the figure of issue 14's bar);
- warm: all reads in this one process, one after another. Here the probe costs more: memory that
  earlier reads freed stays mapped, the fork shares it with the child, and the parent's next
  writes into it each take a page fault.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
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
from modelac_cli.store import schema  # noqa: E402
from modelac_cli.store.episode_log import read_log  # noqa: E402
from modelac_cli.store.h5io import attr_str, check_kind, open_h5, require_finite  # noqa: E402

MAX_RATIO = 1.2


def cpu_with_children() -> float:
    """CPU seconds of this process and its finished children (a reader may fork one), to the
    microsecond."""
    me, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return me.ru_utime + me.ru_stime + children.ru_utime + children.ru_stime


def unchecked_read(path: Path, fields) -> dict:
    """The fields' committed rows, read as read_log did before issue 14: no probe, no bound on
    sizes, no guard around the HDF5 calls; the same finite and range checks of the values."""
    with open_h5(path) as f:
        check_kind(f, path, schema.LOG_KIND, schema.LOG_SCHEMA_VERSION, "an experience log")
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        n_joints = len(attr_str(f, "joint_names").split(","))
        n, group = int(f[schema.COMMITTED][0]), f[schema.STEPS_GROUP]
        wanted = {"action", *fields}
        steps = {name: group[name][:n] for name in schema.step_fields(n_joints, int(attrs["obs_dim"])) if name in wanted}
    for name in ("obs", "next_obs", "reward", "duration_s", "target_u"):
        if name in steps:
            require_finite(name, steps[name], path)
    if n and (steps["action"].min() < 0 or steps["action"].max() >= int(attrs["n_actions"])):
        raise ValueError("action index out of range")
    return steps


def timed(read) -> tuple[float, float]:
    """(wall s, cpu s with children) of one call."""
    t0, c0 = time.perf_counter(), cpu_with_children()
    read()
    return time.perf_counter() - t0, cpu_with_children() - c0


READS = {"checked": lambda log: read_log(log, fields=STEP_KEYS), "unchecked": lambda log: unchecked_read(log, STEP_KEYS)}


def timed_fresh(name: str, log: Path) -> tuple[float, float]:
    """timed(READS[name]) in a new interpreter (this file with --one)."""
    out = subprocess.run([sys.executable, __file__, "--one", name, str(log)], capture_output=True, text=True, check=True)
    return tuple(json.loads(out.stdout))


def report(setting: str, times: dict) -> None:
    for name, (walls, cpus) in times.items():
        print(f"  {setting:5s} {name:9s}  wall {min(walls):.3f} s (median {np.median(walls):.3f}), cpu with children {min(cpus):.3f} s")
    (cw, cc), (uw, uc) = times["checked"], times["unchecked"]
    print(f"  {setting:5s} checked / unchecked: wall {min(cw) / min(uw):.3f}x, cpu {min(cc) / min(uc):.3f}x (at most {MAX_RATIO}x)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--keep", type=Path, default=None, help="write the log here and keep it")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--one", nargs=2, metavar=("READ", "LOG"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.one:
        name, log = args.one
        print(json.dumps(timed(lambda: READS[name](Path(log)))))
        return
    with tempfile.TemporaryDirectory() as tmp:
        log = (args.keep or Path(tmp)) / "synthetic.h5"
        if not log.exists():
            write_log(log, load_robot("crawler"), args.steps, np.random.default_rng(0))
        size_mb = log.stat().st_size / 1e6
        settings = {"fresh": lambda name: timed_fresh(name, log), "warm": lambda name: timed(lambda: READS[name](log))}
        print(f"read of {args.steps:,} steps ({size_mb:.0f} MB), fit-model's fields, fastest of {args.repeats}:")
        for setting, run in settings.items():
            times = {name: ([], []) for name in READS}
            for _ in range(args.repeats):  # taking turns, so that a busy spell hits both alike
                for name in READS:
                    wall, cpu = run(name)
                    times[name][0].append(wall)
                    times[name][1].append(cpu)
            report(setting, times)
    print(f"(load average {os.getloadavg()[0]:.1f})")

if __name__ == "__main__":
    main()
