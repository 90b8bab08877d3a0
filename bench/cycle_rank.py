"""How well stored logs rank open-loop cycles: per run of a forward row, the cycles the logs' pose-commanded-last statistics put first, and their true speed.

    .venv/bin/python bench/cycle_rank.py --runs runs/s16/fwd --task turn-left [--logs random|all] [--by pairs|model] [--top 3] [--screen K:S] [--steps 300] [--jobs 2]

For each seed k of an `--own-data` forward row of bench/learning.py (folders ac-sK and data-sK in
--runs), the logs (`random`: data-sK/random.h5; `all`: also ac-sK/log.h5, what `modelac reuse`
reuses) are relabelled for --task and ranked as the cycle start of `modelac reuse` ranks them
(core/cycles.py, reuse's CYCLE_MAX_POSES and CYCLE_MIN_VISITS); the first --top cycles then walk
--steps decision steps from the reset posture, as bench/best_gait.py measures every cycle (seed 0),
so a pick is put beside the task's best open-loop gait. Prints a markdown table per seed and the
median of the first pick's speed (docs/lab/offline-planning.md, section 6). No robot time is
counted here: it measures the ranking, not a learner.

Two refinements, each measured the same way: `--by model` ranks the cycles by the long-run
reward per second that a (point, pose before) model of the logs (fit-model --prev-pose --states
13, the fit reuse makes) predicts for each cycle's policy (plan.model_speed, untried pairs
self-loops) instead of the pair statistics; `--screen K:S` walks the first K picks S steps each
from the reset posture (their robot time is printed) and keeps the fastest, whose --steps speed
is then the pick (its "logs' rate" column then shows its speed over the S screen steps).
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import best_gait  # noqa: E402
from modelac_cli.backends.robot_folder import reference_of  # noqa: E402
from modelac_cli.core.cycles import cycle_actions  # noqa: E402
from modelac_cli.pipeline.fit_model import read_logs  # noqa: E402
from modelac_cli.pipeline.robot_check.gait_search import cycles  # noqa: E402
from modelac_cli.pipeline.train.reuse import CYCLE_MAX_POSES, logs_cycles  # noqa: E402
from modelac_cli.tasks import TASK_NAMES, task_info  # noqa: E402


def ranking(logs: list[str], task: str) -> tuple[str, list[tuple[float, tuple[int, ...], int]]]:
    """The logs' robot (a reference open_robot takes) and reuse's cycle ranking of the logs."""
    spec, read = read_logs(logs[:1], fields=("action",))  # the robot; logs_cycles reads (and checks) every log
    return reference_of(read[0].attrs), logs_cycles(logs, spec.with_task(task), task)


def model_ranking(logs: list[str], task: str, folder: Path, states: int = 13) -> list[tuple[float, tuple[int, ...], int]]:
    """The cycles ranked by plan.model_speed of each one's policy in a prev-pose fit of the logs."""
    from modelac_cli.pipeline import snapshots
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model
    from modelac_cli.pipeline.plan import model_speed

    path = folder / "model.h5"
    fit_model(FitConfig(logs=tuple(logs), out=str(path), states=states, prev_pose=True, task=task, force=True))
    model = snapshots.load_model(snapshots.read(path), untried="self-loop")
    S, A = model.P.shape[0], model.P.shape[1]
    rows = []
    for c in cycles(A, CYCLE_MAX_POSES):
        pi = np.zeros((S, A))
        pi[np.arange(S), cycle_actions(S // (A + 1), A, c)] = 1.0
        rows.append((model_speed(model, pi), tuple(c), 0))
    rows.sort(key=lambda row: (-row[0], len(row[1]), row[1]))
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", required=True, help="an --own-data forward row's --out (ac-sK and data-sK folders)")
    ap.add_argument("--task", default="turn-left", choices=TASK_NAMES)
    ap.add_argument("--logs", default="random", choices=("random", "all"), help="the random log alone, or with the forward run's log")
    ap.add_argument("--by", default="pairs", choices=("pairs", "model"), help="rank by the pair statistics (reuse's cycle start) or a prev-pose model")
    ap.add_argument("--top", type=int, default=3)
    ap.add_argument("--screen", default=None, help="K:S, walk the first K picks S steps each and keep the fastest")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--jobs", type=int, default=2)
    args = ap.parse_args()
    runs = Path(args.runs)
    seeds = sorted(int(m.group(1)) for p in runs.glob("ac-s*") if (m := re.fullmatch(r"ac-s(\d+)", p.name)) and (runs / f"data-s{m.group(1)}" / "random.h5").is_file())
    if not seeds:
        raise SystemExit(f"--runs {runs}: no ac-sK run with its data-sK/random.h5")
    screen_k, screen_steps = (int(x) for x in args.screen.split(":")) if args.screen else (0, 0)
    picks = {}
    with tempfile.TemporaryDirectory() as tmp:
        for k in seeds:
            logs = [str(runs / f"data-s{k}" / "random.h5")] + ([str(runs / f"ac-s{k}" / "log.h5")] if args.logs == "all" else [])
            robot, ranked = ranking(logs, args.task)
            if args.by == "model":
                ranked = model_ranking(logs, args.task, Path(tmp))
            picks[k] = ranked[: max(args.top, screen_k)]
    info = task_info(args.task)
    with ProcessPoolExecutor(args.jobs, initializer=best_gait._open, initargs=(robot, args.task)) as pool:
        if screen_k:
            screened = {}
            for k in seeds:
                runs_k = list(pool.map(best_gait.speed, [(c, screen_steps) for _, c, _ in picks[k][:screen_k]]))
                best = max(runs_k, key=lambda r: r[1])
                screened[k] = (best[0], sum(r[2] for r in runs_k), best[1])
            picks = {k: [(screened[k][2], screened[k][0], 0)] +  # its rate column: its screen speed
                      [p for p in picks[k] if p[1] != screened[k][0]][: args.top - 1] for k in seeds}
        jobs = [(c, args.steps) for k in seeds for _, c, _ in picks[k]]
        true = {c: v for c, v, _ in pool.map(best_gait.speed, jobs)}
    print(f"{robot}, task {args.task}: cycles ranked by the logs ({args.logs}) of {runs}, seeds {seeds[0]}-{seeds[-1]}; "
          f"true {info.speed_name} over {args.steps} steps from the reset posture ({info.speed_unit})\n")
    print("| seed | " + " | ".join(f"pick {i + 1} | logs' rate | {info.speed_unit}" for i in range(args.top)) + " |")
    print("|---:|" + "---|---:|---:|" * args.top)
    for k in seeds:
        cells = [f"cycle:{','.join(map(str, c))} | {r:.0f}/s | {true[c]:.1f}" for r, c, _ in picks[k]]
        print(f"| {k} | " + " | ".join(cells) + " |")
    first = [true[picks[k][0][1]] for k in seeds if picks[k]]
    how = f" (the fastest of the first {screen_k} over {screen_steps} steps; robot time of the screen, median {np.median([screened[k][1] for k in seeds]):.1f} s)" if screen_k else ""
    print(f"\nfirst pick{how}: median {np.median(first):.1f} {info.speed_unit}, per seed " + " ".join(f"{v:.0f}" for v in first))


if __name__ == "__main__":
    main()
