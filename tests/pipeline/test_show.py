"""`modelac show`: the state graph of a 13-state snapshot as PNG and as DOT text that a Graphviz
parser reads back with 13 nodes and exactly the transitions above the threshold."""

import json

import numpy as np
import pydot
import pytest
from PIL import Image

from modelac_cli.pipeline import snapshots
from tests.conftest import assert_one_line_error, run_modelac


@pytest.fixture(scope="module")
def planned13(random_log, tmp_path_factory):
    folder = tmp_path_factory.mktemp("show")
    model, plan = folder / "m13.h5", folder / "p13.h5"
    assert run_modelac("fit-model", random_log, "--states", 13, "--out", model).returncode == 0
    assert run_modelac("plan", model, "--out", plan).returncode == 0
    return model, plan


def expected_policy_edges(path, min_prob):
    """By hand: P(s'|s) = sum_a pi(a|s) n(s,a,s') / n(s,a) over tried a, pi renormalised over them."""
    snap = snapshots.read(path)
    m, pol = snap.groups["model"], snap.groups["policy"]
    S, A = snap.n_states, snap.n_actions
    n = np.zeros((S, A, S))
    for s, a, s2, c in zip(m["s"], m["a"], m["s2"], m["n"]):
        n[s, a, s2] += c
    theta = pol["theta"] / float(pol["temperature"])
    edges = set()
    for s in range(S):
        pi = np.exp(theta[s] - theta[s].max())
        pi /= pi.sum()
        tried = [a for a in range(A) if n[s, a].sum() > 0]
        mass = sum(pi[a] for a in tried)
        for s2 in range(S):
            p = sum(pi[a] / mass * n[s, a, s2] / n[s, a].sum() for a in tried)
            if s2 != s and p >= min_prob:
                edges.add((f"s{s}", f"s{s2}"))
    return edges


def test_show_writes_png_and_dot_of_13_states(planned13, tmp_path):
    _, plan = planned13
    png, dot = tmp_path / "graph.png", tmp_path / "graph.dot"
    result = run_modelac("show", plan, "--out", png, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["n_states"] == 13 and summary["edges"] == "policy"
    with Image.open(png) as im:
        assert im.format == "PNG" and min(im.size) >= 600
    assert run_modelac("show", plan, "--out", dot, "--min-prob", 0.15).returncode == 0
    (graph,) = pydot.graph_from_dot_data(dot.read_text())
    nodes = {n.get_name() for n in graph.get_nodes() if n.get_name() not in ("node", "edge", "graph")}
    assert nodes == {f"s{k}" for k in range(13)}
    edges = {(e.get_source(), e.get_destination()) for e in graph.get_edges()}
    assert edges == expected_policy_edges(plan, 0.15) and len(edges) > 5
    for e in graph.get_edges():
        assert float(e.get_label().strip('"')) >= 0.15


def test_show_without_policy_uses_observed_counts_and_svg(planned13, tmp_path):
    model, _ = planned13
    text = tmp_path / "graph.txt"
    result = run_modelac("show", model, "--out", text, "--format", "dot", "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["edges"] == "observed" and text.read_text().startswith("digraph states {")
    svg = tmp_path / "graph.svg"
    assert run_modelac("show", model, "--out", svg).returncode == 0
    assert "<svg" in svg.read_text()[:2000]
    assert_one_line_error(run_modelac("show", model, "--out", tmp_path / "g.png", "--edges", "policy"), "no policy", "--edges observed")
    assert_one_line_error(run_modelac("show", model, "--out", tmp_path / "g.png", "--edges", "bogus"), "--edges must be one of policy, greedy, observed, got 'bogus'")
    assert_one_line_error(run_modelac("show", model, "--out", tmp_path / "g.jpg"), ".png, .svg or .dot")
