"""`modelac split`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from modelac_cli.cli.app import app, command_line
from modelac_cli.cli.options import force_option, JsonOpt, SeedOpt, SplitScore


@app.command()
def split(
    model: Annotated[Path, typer.Argument(help="Snapshot whose states are refined (from fit-model, split, plan or train).")],
    logs: Annotated[list[Path], typer.Argument(help="Experience logs of the same robot and pose set: their transitions score the splits and fill the new model.")],
    out: Annotated[Path, typer.Option("--out", help="Snapshot to write: refined representation, rebuilt model, split history.")],
    splits: Annotated[int, typer.Option("--splits", help="Most rounds of splitting, one state per round; stops early when no split gains.")] = 1,
    min_visits: Annotated[int, typer.Option("--min-visits", help="Transitions that must leave each side of a split.")] = 30,
    score: Annotated[SplitScore, typer.Option("--score", help="heldout (cross-validated likelihood of next states in the unsplit partition) or bic (in-sample likelihood minus 0.5 k log N).")] = "heldout",
    restarts: Annotated[int, typer.Option("--restarts", help="2-means starts per state: the farthest-point pair, then random pairs.")] = 3,
    folds: Annotated[int, typer.Option("--folds", help="Folds of the heldout score.")] = 5,
    smoothing: Annotated[float, typer.Option("--smoothing", help="Additive smoothing (pseudo-count per next state) of the held-out likelihood.")] = 0.2,
    min_gain: Annotated[float, typer.Option("--min-gain", help="Accept a split only when its score gains more than this many nats (0: any gain).")] = 0.0,
    seed: SeedOpt = 0,
    force: force_option("the snapshot (--out)") = False,
    json_out: JsonOpt = False,
) -> None:
    """Split states whose transitions are poorly explained, one per round (AdjSp1, AdjSp2, ...).

    Each round tries every state with enough data: 2-means on its observations cuts it in two
    (the state keeps its index, the new one is appended), all data are re-quantised, and the cut
    is scored by the gain in likelihood of the next states (held-out, or BIC-penalised). The
    best cut is kept if it gains; the model is recounted from the logs.

    Example: modelac split runs/m13/model.h5 data/random-s0.h5 --splits 3 --out runs/m13/model-sp3.h5
    """
    from modelac_cli.cli.render import key_value_table, out_console, print_json
    from modelac_cli.pipeline.split import SplitConfig, split as run

    config = SplitConfig(
        model=str(model), logs=tuple(str(p) for p in logs), out=str(out), splits=splits, min_visits=min_visits,
        score=score, seed=seed, restarts=restarts, folds=folds, smoothing=smoothing, min_gain=min_gain, force=force,
    )
    summary = run(config, command_line=command_line())
    if json_out:
        print_json(summary)
        return
    shown = {k: v for k, v in summary.items() if k not in ("rounds", "visits")}
    out_console.print(key_value_table(f"split -> {out}", shown))
    for r in summary["rounds"][1:]:
        out_console.print(
            f"round {r['round']}: split state {r['state']} -> new state {r['new_state']} "
            f"(visits {r['visits'][0]}/{r['visits'][1]}), {r['score']} gain {r['score_gain']:+.2f} nats, "
            f"log-likelihood {r['log_likelihood_per_transition']:.4f}/transition, "
            f"held-out {r['heldout_log_likelihood_per_transition']:.4f}"
        )
