"""Best open-loop gait: exhaustive search over cycles of up to 4 poses on a robot (the crawler by default).

    .venv/bin/python bench/best_gait.py [--robot crawler|a1|PATH] [--task forward|backward|turn-left|turn-right] [--max-length 4] [--steps 300] [--screen-steps N --finalists K] [--jobs 2] [--write]

A cycle is a sequence of pose indices repeated from the reset posture. Cycles that command the
pose just held (a repeat, also across the wrap-around) are left out, and so are rotations of the
same cycle (kept once, smallest rotation first) and repetitions of a shorter cycle (6,7,6,7 is
6,7): 728 cycles for 8 poses. By default every cycle runs --steps decision steps from the reset
posture (2-4 minutes on 2 cores for the crawler; a progress line on stderr
every 10 s says how far it got and how long the rest will take). A quicker screen (--screen-steps 100 --finalists 30) runs
every cycle for fewer steps and only the fastest for --steps, but the first ~100 steps are a
transient (cycle:6,7 makes 229 mm/s over 100 steps and 371 over 300), so it can miss the best. Prints the top 10 with forward speeds (mm/s of robot time). --write stores the
fastest as best_gait.json in the robot's folder (robots/crawler/best_gait.json): the reference
`modelac experiment` divides every method's speed by.

--task T ranks the cycles by the speed of task T instead (docs/guide/tasks.md): backward speed in
mm/s against the reset heading, or a turn rate in deg/s (turn-left: counter-clockwise), over the
same steps; --write then stores best_gait-T.json (best_gait.json stays forward's).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.backends.registry import open_robot  # noqa: E402
from modelac_cli.backends.spec import load_robot  # noqa: E402
from modelac_cli.pipeline.controllers import CyclePolicy  # noqa: E402
from modelac_cli.pipeline.robot_check.gait_search import canonical, cycles, is_primitive, run_cycle  # noqa: E402,F401
from modelac_cli.pipeline.rollout import rollout  # noqa: E402
from modelac_cli.tasks import DEFAULT_TASK, TASK_NAMES, task_info  # noqa: E402

SEED = 0
PROGRESS_EVERY_S = 10.0
"""Wall seconds between two progress lines on stderr."""

_robot = None
"""The robot of this worker process, opened once (run_cycle resets it for every cycle, so its
numbers are those of a fresh robot)."""


def _open(robot_ref: str, task: str = DEFAULT_TASK) -> None:
    global _robot
    _robot = open_robot(load_robot(robot_ref).with_task(task), seed=SEED)


def speed(job: tuple[tuple[int, ...], int]) -> tuple[tuple[int, ...], float, float]:
    """(cycle, the task's speed in its unit, robot time s) of `steps` decision steps from the
    reset posture: forward speed in mm/s (gait_search.run_cycle), or another task's speed (its
    progress per robot second, rollout's RolloutStats.speed: the same steps, the same resets)."""
    cycle, steps = job
    if _robot.spec.task == DEFAULT_TASK:
        run = run_cycle(_robot, cycle, steps, seed=SEED)
        return cycle, run.speed_mm_s, run.robot_time_s
    obs = _robot.reset(SEED)
    stats = rollout(_robot, CyclePolicy(list(cycle)), steps, seed=SEED, obs=obs)
    return cycle, stats.speed, stats.robot_time_s


def measure(pool, jobs: list, label: str, started: float, unit: str = "mm/s") -> list:
    """Every job's result, in order, with a progress line on stderr every PROGRESS_EVERY_S seconds:
    cycles done, wall time, and the time left at the rate so far."""
    out, last, phase = [], time.perf_counter(), time.perf_counter()
    for result in pool.map(speed, jobs, chunksize=4):
        out.append(result)
        now = time.perf_counter()
        if now - last >= PROGRESS_EVERY_S or len(out) == len(jobs):
            last = now
            left = (now - phase) / len(out) * (len(jobs) - len(out))
            best = max(out, key=lambda r: r[1])
            print(f"{label}: {len(out)}/{len(jobs)} cycles, {now - started:.0f} s wall, about {left:.0f} s left;"
                  f" best so far cycle:{','.join(map(str, best[0]))} {best[1]:.1f} {unit}", file=sys.stderr, flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robot", default="crawler", help="a robot of robots/ or the path of a robot folder")
    ap.add_argument("--task", default=DEFAULT_TASK, choices=TASK_NAMES, help="the task whose speed ranks the cycles (docs/guide/tasks.md)")
    ap.add_argument("--max-length", type=int, default=4)
    ap.add_argument("--steps", type=int, default=300, help="decision steps a cycle is measured over")
    ap.add_argument("--screen-steps", type=int, default=None, help="screen every cycle over fewer steps first")
    ap.add_argument("--finalists", type=int, default=30, help="cycles measured over --steps after a screen")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--write", action="store_true", help="store the best as best_gait.json in the robot's folder")
    args = ap.parse_args()
    started = time.perf_counter()
    spec = load_robot(args.robot).with_task(args.task)
    info = task_info(args.task)
    unit = info.speed_unit
    n_poses = spec.poses.n_actions
    candidates = cycles(n_poses, args.max_length)
    screen_steps = args.screen_steps or args.steps
    steps_total = len(candidates) * screen_steps + (0 if screen_steps == args.steps else min(args.finalists, len(candidates)) * args.steps)
    print(f"{spec.name}: {len(candidates)} cycles, {steps_total} decision steps on {args.jobs} process(es);"
          f" the first progress line estimates the time", file=sys.stderr, flush=True)
    with ProcessPoolExecutor(args.jobs, initializer=_open, initargs=(args.robot, args.task)) as pool:
        screened = measure(pool, [(c, screen_steps) for c in candidates], "screen" if screen_steps != args.steps else "search", started, unit)
        screened.sort(key=lambda r: -r[1])
        if screen_steps == args.steps:
            finals = screened
        else:
            finals = measure(pool, [(c, args.steps) for c, _, _ in screened[: args.finalists]], "finalists", started, unit)
    finals.sort(key=lambda r: -r[1])
    wall = time.perf_counter() - started
    how = (f"every one over {args.steps} steps" if screen_steps == args.steps else
           f"screened over {screen_steps} steps, the {len(finals)} fastest over {args.steps} steps")
    print(f"{spec.name}, task {args.task} ({info.speed_name}, {unit}): {len(candidates)} cycles of 2..{args.max_length} poses, {how}, "
          f"from the reset posture (seed {SEED}); {wall:.0f} s wall\n")
    screen_col = screen_steps != args.steps
    print(f"| rank | cycle | pose names | {unit} over {args.steps} steps |" + (f" {unit} over {screen_steps} steps |" if screen_col else ""))
    print("|---:|---|---|---:|" + ("---:|" if screen_col else ""))
    names = spec.poses.names
    screen = {c: v for c, v, _ in screened}
    for rank, (c, v, _) in enumerate(finals[:10], 1):
        extra = f" {screen[c]:.1f} |" if screen_col else ""
        print(f"| {rank} | cycle:{','.join(map(str, c))} | {' > '.join(names[i] for i in c)} | {v:.1f} |{extra}")
    if args.write:
        best, v, robot_time = finals[0]
        command = ".venv/bin/python bench/best_gait.py " + " ".join(sys.argv[1:])
        forward = args.task == DEFAULT_TASK
        record = {"robot": spec.name, **({} if forward else {"task": args.task}), "cycle": ",".join(map(str, best)),
                  ("speed_mm_s" if forward else info.speed_key): round(v, 2), "steps": args.steps,
                  "robot_time_s": round(robot_time, 3), "seed": SEED, "cycles_searched": len(candidates), "max_length": args.max_length,
                  "screen_steps": screen_steps,
                  "command": command.strip(),
                  "note": "forward speed of the open-loop cycle from the reset posture; modelac experiment divides speeds by it" if forward else
                          f"{info.speed_name} ({unit}) of the open-loop cycle from the reset posture; bench/learning.py --task {args.task} divides speeds by it"}
        path = spec.folder / best_gait_file(args.task)
        path.write_text(json.dumps(record, indent=1) + "\n")
        print(f"\nwrote {path}", file=sys.stderr)


def best_gait_file(task: str) -> str:
    """The robot folder's file of a task's best open-loop gait: best_gait.json for forward (what
    modelac experiment reads), best_gait-TASK.json for another task."""
    return "best_gait.json" if task == DEFAULT_TASK else f"best_gait-{task}.json"


if __name__ == "__main__":
    main()
