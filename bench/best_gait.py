"""Best open-loop gait: exhaustive search over cycles of up to 4 poses on a robot (the crawler by default).

    .venv/bin/python bench/best_gait.py [--robot crawler|a1|PATH] [--max-length 4] [--steps 300] [--screen-steps N --finalists K] [--jobs 2] [--write]

A cycle is a sequence of pose indices repeated from the reset posture. Cycles that command the
pose just held (a repeat, also across the wrap-around) are left out, and so are rotations of the
same cycle (kept once, smallest rotation first) and repetitions of a shorter cycle (6,7,6,7 is
6,7): 728 cycles for 8 poses. By default every cycle runs --steps decision steps from the reset
posture (2-4 minutes on 2 cores). A quicker screen (--screen-steps 100 --finalists 30) runs
every cycle for fewer steps and only the fastest for --steps, but the first ~100 steps are a
transient (cycle:6,7 makes 229 mm/s over 100 steps and 371 over 300), so it can miss the best. Prints the top 10 with forward speeds (mm/s of robot time). --write stores the
fastest as best_gait.json in the robot's folder (robots/crawler/best_gait.json): the reference
`modelac experiment` divides every method's speed by.
"""

from __future__ import annotations

import argparse
import itertools
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.backends.registry import open_robot  # noqa: E402
from modelac_cli.backends.spec import load_robot  # noqa: E402
from modelac_cli.pipeline.controllers import CyclePolicy  # noqa: E402
from modelac_cli.pipeline.rollout import rollout  # noqa: E402

SEED = 0


def canonical(cycle: tuple[int, ...]) -> tuple[int, ...]:
    """The smallest rotation of the cycle."""
    return min(cycle[i:] + cycle[:i] for i in range(len(cycle)))


def is_primitive(cycle: tuple[int, ...]) -> bool:
    """Not a repetition of a shorter cycle."""
    n = len(cycle)
    return not any(n % d == 0 and cycle == cycle[:d] * (n // d) for d in range(1, n))


def cycles(n_poses: int, max_length: int) -> list[tuple[int, ...]]:
    """Every cycle of 2..max_length poses without a repeated consecutive pose, one per rotation."""
    found = set()
    for length in range(2, max_length + 1):
        for c in itertools.product(range(n_poses), repeat=length):
            if any(c[i] == c[(i + 1) % length] for i in range(length)) or not is_primitive(c):
                continue
            found.add(canonical(c))
    return sorted(found, key=lambda c: (len(c), c))


def speed(job: tuple[str, tuple[int, ...], int]) -> tuple[tuple[int, ...], float, float]:
    """(cycle, forward speed mm/s, robot time s) of `steps` decision steps from the reset posture."""
    robot_ref, cycle, steps = job
    spec = load_robot(robot_ref)
    robot = open_robot(spec, seed=SEED)
    try:
        stats = rollout(robot, CyclePolicy(list(cycle)), steps, seed=SEED)
    finally:
        robot.close()
    return cycle, stats.speed, stats.robot_time_s


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="crawler", help="a robot of robots/ or the path of a robot folder")
    ap.add_argument("--max-length", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300, help="decision steps a cycle is measured over")
    ap.add_argument("--screen-steps", type=int, default=None, help="screen every cycle over fewer steps first")
    ap.add_argument("--finalists", type=int, default=30, help="cycles measured over --steps after a screen")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="store the best as best_gait.json in the robot's folder")
    args = ap.parse_args()
    started = time.perf_counter()
    spec = load_robot(args.robot)
    n_poses = spec.poses.n_actions
    candidates = cycles(n_poses, args.max_length)
    screen_steps = args.screen_steps or args.steps
    with ProcessPoolExecutor(args.jobs) as pool:
        screened = list(pool.map(speed, [(args.robot, c, screen_steps) for c in candidates], chunksize=8))
        screened.sort(key=lambda r: -r[1])
        if screen_steps == args.steps:
            finals = screened
        else:
            finals = list(pool.map(speed, [(args.robot, c, args.steps) for c, _, _ in screened[: args.finalists]]))
    finals.sort(key=lambda r: -r[1])
    wall = time.perf_counter() - started
    how = (f"every one over {args.steps} steps" if screen_steps == args.steps else
           f"screened over {screen_steps} steps, the {len(finals)} fastest over {args.steps} steps")
    print(f"{spec.name}: {len(candidates)} cycles of 2..{args.max_length} poses, {how}, from the reset posture (seed {SEED}); {wall:.0f} s wall\n")
    screen_col = screen_steps != args.steps
    print(f"| rank | cycle | pose names | mm/s over {args.steps} steps |" + (f" mm/s over {screen_steps} steps |" if screen_col else ""))
    print("|---:|---|---|---:|" + ("---:|" if screen_col else ""))
    names = spec.poses.names
    screen = {c: v for c, v, _ in screened}
    for rank, (c, v, _) in enumerate(finals[:10], 1):
        extra = f" {screen[c]:.1f} |" if screen_col else ""
        print(f"| {rank} | cycle:{','.join(map(str, c))} | {' > '.join(names[i] for i in c)} | {v:.1f} |{extra}")
    if args.write:
        best, v, robot_time = finals[0]
        command = ".venv/bin/python bench/best_gait.py " + " ".join(sys.argv[1:])
        record = {"robot": spec.name, "cycle": ",".join(map(str, best)), "speed_mm_s": round(v, 2), "steps": args.steps,
                  "robot_time_s": round(robot_time, 3), "seed": SEED, "cycles_searched": len(candidates), "max_length": args.max_length,
                  "screen_steps": screen_steps,
                  "command": command.strip(),
                  "note": "forward speed of the open-loop cycle from the reset posture; modelac experiment divides speeds by it"}
        path = spec.folder / "best_gait.json"
        path.write_text(json.dumps(record, indent=1) + "\n")
        print(f"\nwrote {path}", file=sys.stderr)


if __name__ == "__main__":
    main()
