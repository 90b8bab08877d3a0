"""Representation ceiling: the best state-feedback policy a representation can express.

    .venv/bin/python bench/ceiling.py [--model M.h5 | --states 13] [--rounds 16] [--candidates 32]
                                      [--elite 6] [--steps 300] [--jobs 2] [--seed 0] [--json OUT] [--write]

A learner on a fixed representation chooses, in each of its S states, one of the A poses. This
bench asks what the best such choice achieves: a cross-entropy search over deterministic
state -> pose tables, each candidate scored in the simulator by --steps decision steps from the
reset posture. As in `train`, the pose the robot already holds is never commanded (held-pose
rule "exclude"): a candidate therefore holds a first and a second choice per state and takes the
second where the first is held. Each round samples --candidates tables from per-state
categorical distributions, keeps the --elite fastest (the best table so far always among them),
and moves the distributions toward the elite's choices (smoothing 0.5, a floor of 0.01 so no
choice dies). The best table found is then
measured with the learning benchmark's own evaluation (3 trials x 500 steps after 5 random
warm-up poses, greedy), the number every learning table divides by.

Without --model, the representation is the learning benchmark's: 3000 random steps at seed 1000,
fit-model --states N (cached in bench/out/learning, shared with bench/learning.py). Another robot's:
--model bench/out/learning-a1/model-13.h5 (bench/learning.py --robot a1 --out bench/out/learning-a1). Prints the
search's progress per round, the decision steps it cost, and the ceiling; --json writes it.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from bench.learning import shared_model  # noqa: E402
from modelac_cli.backends.registry import open_robot  # noqa: E402
from modelac_cli.pipeline import snapshots  # noqa: E402
from modelac_cli.pipeline.controllers import HeldPose, PolicyController  # noqa: E402
from modelac_cli.pipeline.evaluate import EvaluateConfig, run_trials, summarise  # noqa: E402
from modelac_cli.pipeline.rollout import rollout  # noqa: E402

SMOOTHING = 0.5
PROB_FLOOR = 0.01
SEARCH_SEED = 0  # the simulator seed of every search rollout (the reset posture is the same)


def table_theta(first: np.ndarray, second: np.ndarray, n_actions: int) -> np.ndarray:
    """(S, A) actor parameters whose greedy choice is `first`, or `second` where first is held."""
    theta = np.zeros((first.size, n_actions))
    rows = np.arange(first.size)
    theta[rows, second] = 1.0
    theta[rows, first] = 2.0
    return theta


def _controller(model_path: str, theta: np.ndarray, rng):
    snap = snapshots.read(model_path)
    spec = snapshots.robot_of(snap, None)
    rep = snapshots.load_representation(snap)
    return spec, PolicyController(theta, 1.0, rep, rng, greedy=True, held=HeldPose.of(spec))


def table_rollout(model_path: str, theta: np.ndarray, steps: int):
    """RolloutStats of one table over `steps` decision steps from the reset posture (SEARCH_SEED)."""
    spec, ctrl = _controller(model_path, theta, np.random.default_rng(0))
    robot = open_robot(spec, seed=SEARCH_SEED)
    try:
        return rollout(robot, ctrl, steps, seed=SEARCH_SEED)
    finally:
        robot.close()


def score(job: tuple[str, np.ndarray, int]) -> tuple[float, int]:
    """(forward speed mm/s, decision steps) of one table over `steps` steps from the reset posture."""
    stats = table_rollout(*job)
    return stats.speed, stats.steps


def sample_tables(probs: np.ndarray, n: int, rng) -> tuple[np.ndarray, np.ndarray]:
    """n (first, second) choice tables (n, S) each; second != first, drawn from the same row."""
    S, A = probs.shape
    first = np.empty((n, S), dtype=np.int64)
    second = np.empty((n, S), dtype=np.int64)
    for s in range(S):
        first[:, s] = rng.choice(A, size=n, p=probs[s])
        for k in range(n):
            p = probs[s].copy()
            p[first[k, s]] = 0.0
            second[k, s] = rng.choice(A, p=p / p.sum())
    return first, second


def update(probs: np.ndarray, elite_first: np.ndarray) -> np.ndarray:
    """Move each state's distribution toward the elite's first choices, with smoothing and a floor."""
    S, A = probs.shape
    freq = np.zeros((S, A))
    for row in elite_first:
        freq[np.arange(S), row] += 1.0
    freq /= len(elite_first)
    new = SMOOTHING * freq + (1.0 - SMOOTHING) * probs
    new = np.maximum(new, PROB_FLOOR)
    return new / new.sum(axis=1, keepdims=True)


def search(model_path: str, *, rounds: int, candidates: int, elite: int, steps: int, jobs: int, seed: int, log=print) -> dict:
    snap = snapshots.read(model_path)
    S, A = snap.n_states, int(snap.groups["representation"]["poses_u"].shape[0])
    rng = np.random.default_rng(seed)
    probs = np.full((S, A), 1.0 / A)
    best = (-np.inf, None, None)  # (speed, theta, first choices)
    spent = 0
    history = []
    with ProcessPoolExecutor(jobs) as pool:
        for r in range(rounds):
            first, second = sample_tables(probs, candidates, rng)
            thetas = [table_theta(f, s2, A) for f, s2 in zip(first, second)]
            results = list(pool.map(score, [(model_path, th, steps) for th in thetas]))
            speeds = np.array([v for v, _ in results])
            spent += sum(n for _, n in results)
            order = np.argsort(-speeds)
            if speeds[order[0]] > best[0]:
                best = (float(speeds[order[0]]), thetas[order[0]], first[order[0]])
            elite_first = first[order[:elite]]
            if best[2] is not None and speeds[order[0]] < best[0]:  # elitism: the best table so far stays in
                elite_first = np.vstack([best[2][None], elite_first[:-1]])
            probs = update(probs, elite_first)
            history.append({"round": r + 1, "best": float(speeds[order[0]]), "elite_mean": float(speeds[order[:elite]].mean()), "mean": float(speeds.mean())})
            log(f"round {r + 1:2d}: best {speeds[order[0]]:6.1f}  elite mean {speeds[order[:elite]].mean():6.1f}  "
                f"mean {speeds.mean():6.1f} mm/s  ({spent:,} decision steps so far)")
    return {"search_best_mm_s": best[0], "theta": best[1], "decision_steps": spent, "history": history, "n_states": S}


def evaluate_table(model_path: str, theta: np.ndarray) -> dict:
    """The learning benchmark's evaluation (3 x 500 steps after warm-up, greedy) of one table."""
    snap = snapshots.read(model_path)
    spec = snapshots.robot_of(snap, None)
    cfg = EvaluateConfig(snapshot=model_path, steps=500, trials=3, seed=10_000)
    results = run_trials(spec, lambda rng: _controller(model_path, theta, rng)[1], cfg)
    return summarise(results)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--model", default=None, help="snapshot whose representation to search (default: the learning bench's)")
    p.add_argument("--states", type=int, default=13, help="states of the learning bench's representation, without --model")
    p.add_argument("--rounds", type=int, default=16)
    p.add_argument("--candidates", type=int, default=32)
    p.add_argument("--elite", type=int, default=6)
    p.add_argument("--steps", type=int, default=300, help="decision steps a candidate is scored over")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--seed", type=int, default=0, help="seed of the search's sampling")
    p.add_argument("--json", default=None, help="write the result here")
    p.add_argument("--write", action="store_true", help="store the ceiling in ceiling.json of the model's robot folder under its state count (the learning tables read it)")
    args = p.parse_args()
    started = time.perf_counter()
    model = args.model or str(shared_model(Path("bench/out/learning"), 3000, args.states))
    found = search(model, rounds=args.rounds, candidates=args.candidates, elite=args.elite, steps=args.steps, jobs=args.jobs, seed=args.seed)
    ev = evaluate_table(model, found["theta"])
    wall = time.perf_counter() - started
    first_choice = found["theta"].argmax(axis=1).tolist()
    result = {"model": model, "n_states": found["n_states"], "search_best_mm_s": found["search_best_mm_s"],
              "ceiling_mm_s": ev["forward_speed_mm_s"], "ceiling_per_trial_mm_s": ev["per_trial_mm_s"],
              "decision_steps": found["decision_steps"], "table_first_choice": first_choice,
              "history": found["history"], "wall_s": round(wall, 1), "command_line": " ".join(sys.argv)}
    print(f"\n{found['n_states']} states ({model}): best table {found['search_best_mm_s']:.1f} mm/s over {args.steps} steps "
          f"in the search; ceiling (evaluation 3 x 500 steps) {ev['forward_speed_mm_s']:.1f} mm/s "
          f"[{min(ev['per_trial_mm_s']):.1f}, {max(ev['per_trial_mm_s']):.1f}]; "
          f"{found['decision_steps']:,} decision steps; wall {wall:.0f} s")
    print(f"first choice per state: {first_choice}")
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    if args.write:
        store_ceiling(result)


def store_ceiling(result: dict) -> None:
    """Add (or replace) this state count's entry of ceiling.json in the folder of the model's robot
    (robots/crawler/ceiling.json for the learning bench's; --model of the A1: robots/a1/)."""
    path = snapshots.robot_of(snapshots.read(result["model"]), None).folder / "ceiling.json"
    table = json.loads(path.read_text()) if path.exists() else {}
    keep = ("n_states", "ceiling_mm_s", "ceiling_per_trial_mm_s", "search_best_mm_s", "decision_steps", "table_first_choice", "wall_s", "command_line")
    table[str(result["n_states"])] = {k: result[k] for k in keep}
    path.write_text(json.dumps(table, indent=1, sort_keys=True) + "\n")


if __name__ == "__main__":
    main()
