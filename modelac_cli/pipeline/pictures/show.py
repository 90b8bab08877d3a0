"""`modelac show`: write a snapshot's state graph as a picture (PNG, SVG) or as Graphviz text."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.pictures import state_graph
from modelac_cli.store.outputs import check_outputs

FORMATS = ("png", "svg", "dot")


@dataclass(frozen=True)
class ShowConfig:
    """Settings of one `show` run."""

    snapshot: str
    """Snapshot to draw (any stage: fit-model, split, plan, train)."""
    out: str
    """File to write: .png, .svg or .dot."""
    format: str | None = None
    """png, svg or dot; None: from the suffix of `out`."""
    edges: str | None = None
    """policy, greedy or observed (state_graph.py); None: policy when the snapshot has one."""
    min_prob: float = 0.1
    """Transitions below this probability are not drawn."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""


def output_format(config: ShowConfig) -> str:
    fmt = config.format or Path(config.out).suffix.lower().lstrip(".")
    if fmt not in FORMATS:
        raise InputError(f"{config.out}: give a file ending in .png, .svg or .dot, or --format {'|'.join(FORMATS)}")
    return fmt


def show(config: ShowConfig) -> dict:
    """Write the graph; returns {out, format, n_states, n_edges, edges rule, ...}."""
    fmt = output_format(config)
    out = check_outputs({"--out": config.out}, force=config.force, inputs=(config.snapshot,))["--out"]
    snap = snapshots.read(config.snapshot)
    spec = snapshots.robot_of(snap)
    graph = state_graph.build(snap, spec, rule=config.edges, min_prob=config.min_prob)
    if fmt == "dot":
        out.write_text(state_graph.to_dot(graph))
    else:
        from modelac_cli.pipeline.pictures.graph_figure import draw

        draw(graph, out)
    return {"out": str(out), "format": fmt, "n_states": graph.n_states, "n_edges": len(graph.edges), "edges": graph.rule,
            "min_prob": graph.min_prob, "visits": int(graph.visits.sum()), "has_policy": bool((graph.best_action >= 0).any())}
