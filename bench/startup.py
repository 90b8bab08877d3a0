"""Benchmark: the start-up of the command line, against a bare interpreter in the same run.

    .venv/bin/python bench/startup.py [--repeats 15] [--vs OTHER_MODELAC]

Times, taking turns, a fresh `python -c pass` (the baseline: the interpreter's own start-up),
`modelac --version` and `modelac train --help` (each `python -m modelac_cli ...` of this checkout,
or of the console script OTHER_MODELAC given with --vs, e.g. the one of an older checkout's venv),
and prints the median wall time of each and its ratio to the baseline's, and which of numpy,
h5py, scipy, matplotlib, pybullet and gymnasium `--help` loads (none: the help and the version
need none of them). The median of many turns is the figure least disturbed by other work on the
machine; the ratio to the bare interpreter carries across machines.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "h5py", "scipy", "matplotlib", "pybullet", "gymnasium")


def wall(cmd: list[str]) -> float:
    started = time.perf_counter()
    subprocess.run(cmd, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True, env={**os.environ, "COLUMNS": "80"})
    return time.perf_counter() - started


def heavy_modules_of_help() -> list[str]:
    code = ("import sys\nfrom modelac_cli.cli import main\ntry:\n    main.main(['train', '--help'])\nexcept SystemExit:\n    pass\n"
            f"print(sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r})))")
    out = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1].replace("'", '"'))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    parser.add_argument("--vs", help="another modelac console script to time beside this checkout's")
    args = parser.parse_args()
    commands = {"python -c pass": [sys.executable, "-c", "pass"],
                "modelac --version": [sys.executable, "-m", "modelac_cli", "--version"],
                "modelac train --help": [sys.executable, "-m", "modelac_cli", "train", "--help"]}
    if args.vs:
        commands[f"{args.vs} --version"] = [args.vs, "--version"]
    times = {name: [] for name in commands}
    for _ in range(args.repeats):
        for name, cmd in commands.items():
            times[name].append(wall(cmd))
    base = statistics.median(times["python -c pass"])
    for name, values in times.items():
        median = statistics.median(values)
        print(f"{name:40s} median {median * 1000:8.1f} ms   x{median / base:5.2f} of python -c pass")
    if args.vs:
        ratio = statistics.median(times["modelac --version"]) / statistics.median(times[f"{args.vs} --version"])
        print(f"this checkout's --version / {args.vs}'s: {ratio:.2f}")
    print("modules of numpy, h5py, scipy, matplotlib, pybullet, gymnasium loaded by train --help:", heavy_modules_of_help() or "none")


if __name__ == "__main__":
    main()
