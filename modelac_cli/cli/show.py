"""`modelac show`."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Optional

import typer

from modelac_cli.cli.app import app
from modelac_cli.cli.options import JsonOpt, force_option, one_of
FORMATS = ("png", "svg", "dot")
"""pictures/show.py's formats, spelled here so that --help loads no numpy (test_conventions checks)."""
EDGE_RULES = ("policy", "greedy", "observed")
"""pictures/state_graph.py's edge rules (likewise)."""

Format = one_of(FORMATS)
EdgeRule = one_of(EDGE_RULES)


@app.command()
def show(
    snapshot: Annotated[Path, typer.Argument(help="Snapshot to draw (from fit-model, split, plan or train).")],
    out: Annotated[Path, typer.Option("--out", help="File to write: .png, .svg or .dot (Graphviz text).")],
    fmt: Annotated[Optional[Format], typer.Option("--format", help="Output format [default: from the suffix of --out].")] = None,
    edges: Annotated[
        Optional[EdgeRule],
        typer.Option("--edges", help="Transition probabilities: policy (averaged over the policy's actions), greedy (its most likely action) or observed (counts over all actions) [default: policy when the snapshot has one]."),
    ] = None,
    min_prob: Annotated[float, typer.Option("--min-prob", help="Draw only transitions at least this probable.")] = 0.1,
    force: force_option("the picture (--out)") = False,
    json_out: JsonOpt = False,
) -> None:
    """Draw the state graph of a snapshot: each state as a stick figure of its representative
    point, with its visits and the policy's most likely pose, and the learned transitions as
    arrows whose width grows with their probability.

    Example: modelac show runs/train-s0/snapshot.h5 --out docs/state-graph.png
    """
    from modelac_cli.cli.render import key_value_table, out_console, print_json
    from modelac_cli.pipeline.pictures.show import ShowConfig, show as run

    summary = run(ShowConfig(snapshot=str(snapshot), out=str(out), format=fmt, edges=edges, min_prob=min_prob, force=force))
    if json_out:
        print_json(summary)
    else:
        out_console.print(key_value_table(f"state graph -> {out}", summary))
