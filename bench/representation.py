"""The paper's figure 7 on the crawler: does improving the representation improve the planned policy?

    .venv/bin/python bench/representation.py [--trials 5] [--steps 3000] [--out bench/out/representation.png]

Per trial k (seed k): `collect` random poses for --steps decision steps; `fit-model --states 13`
(the paper's 13 states); the same with `--adjust` rounds of Adj; `split` of the Adj snapshot with
1..--splits rounds (AdjSp1 ... AdjSp5, with each --score); then for every stage `plan` (value
iteration, greedy policy) and `evaluate` the greedy policy on the crawler (--eval-trials trials
of --eval-steps steps from random warm-up postures, their mean is the trial's speed). A stage
whose split stopped early (no split gained) repeats the last accepted representation.

Reported per stage, over the trials: forward speed mean, min and max (mm/s of robot time), the
speed the model itself predicts for its plan, the number of states, and two log-likelihoods per
transition of the trial's data: in-sample with the stage's own next states (what the paper
plots; it falls as states are split), and held-out (5 folds, smoothing 0.2) of next states in
the trial's Adj partition (one fixed next-state partition, so comparable across stages).
Prints a markdown table, writes the PNG to --out and the numbers next to it as JSON.
All through the pipeline functions, in a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from modelac_cli.core.refine import heldout_folds, nearest_labels, partition_stats  # noqa: E402
from modelac_cli.pipeline import snapshots  # noqa: E402
from modelac_cli.pipeline.collect import CollectConfig, collect  # noqa: E402
from modelac_cli.pipeline.evaluate import EvaluateConfig, evaluate  # noqa: E402
from modelac_cli.pipeline.fit_model import FitConfig, concat_steps, fit_model, observation_sequence, read_logs  # noqa: E402
from modelac_cli.pipeline.inspect import forward_speed  # noqa: E402
from modelac_cli.pipeline.plan import PlanConfig, plan  # noqa: E402
from modelac_cli.pipeline.split import SplitConfig, split  # noqa: E402

GOOD_SPEED_MM_S = 50.0
"""A policy at or above this forward speed counts as 'good' (random poses: about 10 mm/s)."""


def stage_names(splits: int, scores: list[str]) -> list[str]:
    names = ["13", "Adj"]
    for score in scores:
        suffix = "" if len(scores) == 1 else f" ({score})"
        names += [f"AdjSp{k}{suffix}" for k in range(1, splits + 1)]
    return names


def likelihoods(snapshot: Path, Z, i_obs, i_next, action, folds, reference, n_ref) -> dict:
    snap = snapshots.read(snapshot)
    rep = snapshots.load_representation(snap)
    labels = nearest_labels(rep.quantizer.points, rep.scaled(Z))
    return partition_stats(labels, i_obs, i_next, action, rep.quantizer.n_states, int(snap.groups["model"]["n_actions"]),
                           folds=folds, reference=reference, n_reference=n_ref)


def run_trial(k: int, args, folder: Path, names: list[str], scores: list[str]) -> dict:
    log = folder / f"random-{k}.h5"
    collect(CollectConfig(robot="crawler", policy="random", steps=args.steps, seed=k, out=str(log)))
    spec, logs = read_logs([str(log)])
    steps = concat_steps(logs)
    Z, i_obs, i_next = observation_sequence(steps["obs"], steps["next_obs"])
    action = steps["action"].astype(np.int64)
    folds = heldout_folds(len(action), episode=steps["episode"])

    models = {}
    models["13"] = folder / f"m13-{k}.h5"
    fit_model(FitConfig(logs=(str(log),), out=str(models["13"]), states=args.states))
    models["Adj"] = folder / f"adj-{k}.h5"
    fit_model(FitConfig(logs=(str(log),), out=str(models["Adj"]), states=args.states, adjust=args.adjust))
    splits_done = {}
    for score in scores:
        for n in range(1, args.splits + 1):
            name = names[2 + scores.index(score) * args.splits + n - 1]
            models[name] = folder / f"sp-{score}-{n}-{k}.h5"
            summary = split(SplitConfig(model=str(models["Adj"]), logs=(str(log),), out=str(models[name]), splits=n,
                                        score=score, min_visits=args.min_visits, seed=k))
            splits_done[name] = summary["splits_done"]

    adj_rep = snapshots.load_representation(snapshots.read(models["Adj"]))
    reference = nearest_labels(adj_rep.quantizer.points, adj_rep.scaled(Z))
    out = {"seed": k, "random_reward_per_s": float(steps["reward"].sum() / steps["duration_s"].sum()),
           "random_forward_speed_mm_s": forward_speed(logs[0].steps), "stages": {}}
    for name in names:
        planned = folder / f"plan-{name.replace(' ', '_')}-{k}.h5"
        p = plan(PlanConfig(model=str(models[name]), out=str(planned)))
        ev = evaluate(EvaluateConfig(snapshot=str(planned), steps=args.eval_steps, trials=args.eval_trials,
                                     seed=1000 + 10 * k, greedy=True))
        out["stages"][name] = {
            "n_states": p["n_states"],
            "splits_done": splits_done.get(name),
            "speed_mm_s": ev["forward_speed_mm_s"],
            "per_eval_trial_mm_s": ev["per_trial_mm_s"],
            "model_speed_mm_s": p["model_speed_mm_s"],
            "greedy_actions": p["greedy_actions"],
            **likelihoods(models[name], Z, i_obs, i_next, action, folds, reference, adj_rep.quantizer.n_states),
        }
    return out


def table(trials: list[dict], names: list[str]) -> str:
    head = ("| stage | states | forward speed mm/s: mean [min, max] | good (>= 50 mm/s) | model-predicted mm/s | "
            "log-lik/transition (own next states) | held-out log-lik/transition (next in Adj partition) |")
    rows = [head, "|" + "---|" * 7]
    for name in names:
        st = [t["stages"][name] for t in trials]
        v = np.array([s["speed_mm_s"] for s in st])
        states = sorted({s["n_states"] for s in st})
        states_txt = str(states[0]) if len(states) == 1 else f"{min(states)}-{max(states)}"
        rows.append(
            f"| {name} | {states_txt} | {v.mean():+.1f} [{v.min():+.1f}, {v.max():+.1f}] | {int((v >= GOOD_SPEED_MM_S).sum())}/{len(v)} | "
            f"{np.mean([s['model_speed_mm_s'] for s in st]):+.1f} | {np.mean([s['log_likelihood_per_transition'] for s in st]):.4f} | "
            f"{np.mean([s['heldout_fixed_next_per_transition'] for s in st]):.4f} |"
        )
    return "\n".join(rows)


def plot(trials: list[dict], names: list[str], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    x = np.arange(len(names))
    speeds = np.array([[t["stages"][n]["speed_mm_s"] for t in trials] for n in names])
    fig, (ax, ax2) = plt.subplots(2, 1, figsize=(max(7, 0.9 * len(names) + 2), 7), sharex=True,
                                  gridspec_kw={"height_ratios": [3, 2]})
    mean = speeds.mean(axis=1)
    ax.bar(x, mean, color="#7a9cc6", label="mean over trials")
    ax.errorbar(x, mean, yerr=[mean - speeds.min(axis=1), speeds.max(axis=1) - mean], fmt="none", ecolor="k", capsize=4,
                label="min / max")
    for j in range(speeds.shape[1]):
        ax.plot(x, speeds[:, j], "o", ms=3, color="#333333", alpha=0.6, label="trials" if j == 0 else None)
    random_speeds = [t["random_forward_speed_mm_s"] for t in trials if t.get("random_forward_speed_mm_s") is not None]
    if random_speeds:  # a forward speed on the forward-speed axis (the data's reward per second is another figure)
        ax.axhline(np.mean(random_speeds), color="#c66", ls="--", lw=1, label="random poses (the data's forward speed)")
    ax.axhline(0.0, color="k", lw=0.5)
    ax.set_ylabel("greedy forward speed (mm/s)")
    ax.set_title(title)
    ax.legend(fontsize=8, loc="best")
    own = [np.mean([t["stages"][n]["log_likelihood_per_transition"] for t in trials]) for n in names]
    held = [np.mean([t["stages"][n]["heldout_fixed_next_per_transition"] for t in trials]) for n in names]
    ax2.plot(x, own, "s-", label="in-sample, own next states")
    ax2.plot(x, held, "o-", label="held-out, next states in Adj partition")
    ax2.set_ylabel("log-likelihood / transition")
    ax2.legend(fontsize=8, loc="best")
    ax2.set_xticks(x, names, rotation=30, ha="right")
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=5, help="random data sets (seeds 0..trials-1)")
    ap.add_argument("--steps", type=int, default=3000, help="random decision steps per data set")
    ap.add_argument("--states", type=int, default=13)
    ap.add_argument("--adjust", type=int, default=10, help="rounds of Adj")
    ap.add_argument("--splits", type=int, default=5)
    ap.add_argument("--score", default="heldout,bic", help="comma-separated split scores")
    ap.add_argument("--min-visits", type=int, default=30)
    ap.add_argument("--eval-steps", type=int, default=500)
    ap.add_argument("--eval-trials", type=int, default=3, help="evaluation trials per policy (their mean is one trial's speed)")
    ap.add_argument("--out", type=Path, default=Path("bench/out/representation.png"))
    args = ap.parse_args()
    scores = [s for s in args.score.split(",") if s]
    names = stage_names(args.splits, scores)
    started = time.perf_counter()
    trials = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.trials):
            trials.append(run_trial(k, args, Path(tmp), names, scores))
            speeds = " ".join(f"{n}={trials[-1]['stages'][n]['speed_mm_s']:+.0f}" for n in names)
            print(f"trial {k}: {speeds}", file=sys.stderr, flush=True)
    title = (f"crawler, {args.trials} random data sets of {args.steps} steps, {args.states} states, greedy plan, "
             f"{args.eval_trials}x{args.eval_steps} eval steps")
    print(f"{title}; {time.perf_counter() - started:.0f} s\n")
    print(table(trials, names))
    plot(trials, names, args.out, title)
    args.out.with_suffix(".json").write_text(json.dumps({"config": {k: str(v) for k, v in vars(args).items()}, "trials": trials}, indent=1))
    print(f"\nplot: {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
