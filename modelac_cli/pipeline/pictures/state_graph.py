"""`modelac show`: a snapshot's states as a graph: nodes are representative points (their joint
coordinates, touch bits, visits and the policy's most likely pose), edges the learned transitions.

Edge probabilities, by `edges`:
- `policy` (default when the snapshot has a policy): P(s'|s) = sum_a pi(a|s) P(s'|s,a) over the
  actions tried in s, pi renormalised over them (an untried pair has no learned transition);
- `greedy`: P(s'|s, a*) for the policy's most likely action a*(s) (none when a* is untried in s);
- `observed` (default without a policy): n(s, s') / n(s), the counts over every action.
Only edges with probability >= min_prob are kept; a self-loop is reported on its node.

A snapshot whose states carry the previous pose (train's default) is drawn per point: a point's
edges, policy and visits are those of its learner states (point, pose before), weighted by how
often each was visited.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelac_cli.core import softmax_rows
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.store.snapshot import Snapshot

EDGE_RULES = ("policy", "greedy", "observed")


@dataclass(frozen=True)
class StateGraph:
    """Nodes and edges of one snapshot. S states, J joints, A actions.

    u: (S, J) joint coordinates of each point in [0, 1]; touch: (S, 4) bits (rounded);
    visits: (S,) int64, transitions counted from each state; best_action: (S,) int64, argmax of
    pi(.|s) (-1 without a policy); best_prob: (S,) pi(a*|s); self_prob: (S,) probability of
    staying; edges: [(s, s2, p)] with s != s2 and p >= min_prob; patterns: the A pose patterns.
    """

    u: np.ndarray
    touch: np.ndarray
    visits: np.ndarray
    best_action: np.ndarray
    best_prob: np.ndarray
    self_prob: np.ndarray
    edges: list[tuple[int, int, float]]
    patterns: list[str]
    rule: str
    min_prob: float
    title: str

    @property
    def n_states(self) -> int:
        return int(self.u.shape[0])

    def nearest_pose(self, s: int) -> int:
        """The action pose nearest (L2 in joint coordinates) to point s."""
        bits = np.array([[int(c) for c in p] for p in self.patterns], dtype=np.float64)
        return int(np.argmin(((bits - self.u[s]) ** 2).sum(axis=1)))


def transition_probs(counts: np.ndarray, pi: np.ndarray | None, rule: str) -> np.ndarray:
    """(S, S) state-to-state probabilities from counts (S, A, S) and pi (S, A) by `rule`."""
    S = counts.shape[0]
    n_sa = counts.sum(axis=2)
    if rule == "observed":
        n_s = n_sa.sum(axis=1, keepdims=True)
        return np.divide(counts.sum(axis=1), n_s, out=np.zeros((S, S)), where=n_s > 0)
    P = np.divide(counts, n_sa[:, :, None], out=np.zeros(counts.shape), where=n_sa[:, :, None] > 0)
    if rule == "greedy":
        return P[np.arange(S), pi.argmax(axis=1)]
    tried = np.where(n_sa > 0, pi, 0.0)
    mass = tried.sum(axis=1, keepdims=True)
    weights = np.divide(tried, mass, out=np.zeros_like(tried), where=mass > 0)
    return np.einsum("sa,sat->st", weights, P)


def build(snap: Snapshot, spec, *, rule: str | None = None, min_prob: float = 0.1) -> StateGraph:
    """The graph of a snapshot (spec: its robot, for the joint coordinates)."""
    if not 0.0 < min_prob <= 1.0:
        raise InputError(f"--min-prob must be in (0, 1], got {min_prob}")
    has_policy = "policy" in snap.groups
    rule = rule or ("policy" if has_policy else "observed")
    if rule not in EDGE_RULES:
        raise InputError(f"--edges must be one of {', '.join(EDGE_RULES)}, got {rule!r}")
    if rule != "observed" and not has_policy:
        raise InputError(f"{snap.path}: snapshot has no policy (stage {snap.attrs.get('stage')}); use --edges observed")
    rep, m = snap.groups["representation"], snap.groups["model"]
    S, A = snap.n_states, snap.n_actions
    raw = rep["points"] / rep["scale"] + rep["center"]  # back from the quantiser's space
    J = spec.n_joints
    u = np.clip(spec.angle_to_u(raw[:, :J]), 0.0, 1.0)
    touch = np.clip(np.round(raw[:, J:]), 0, 1).astype(np.int64)
    L = int(m["n_states"])  # the learner's states: S, or S (A + 1) with the previous pose
    counts = np.zeros((L, A, L))
    np.add.at(counts, (m["s"], m["a"], m["s2"]), m["n"])
    pi = softmax_rows(snap.groups["policy"]["theta"][:L], float(snap.groups["policy"].get("temperature", 1.0))) if has_policy else None
    probs = transition_probs(counts, pi, rule)
    visits = counts.sum(axis=(1, 2))
    if L != S:  # per point: its learner states weighted by their visits (uniform where none)
        per = L // S
        weight = visits.reshape(S, per)
        weight = np.where(weight.sum(axis=1, keepdims=True) > 0, weight, 1.0)
        weight = (weight / weight.sum(axis=1, keepdims=True)).reshape(L)
        probs = (weight[:, None] * probs.reshape(L, S, per).sum(axis=2)).reshape(S, per, S).sum(axis=1)
        pi = None if pi is None else (weight[:, None] * pi).reshape(S, per, A).sum(axis=1)
        visits = visits.reshape(S, per).sum(axis=1)
    if pi is not None:
        best = pi.argmax(axis=1)
        best_prob = pi[np.arange(S), best]
    else:
        best, best_prob = np.full(S, -1), np.zeros(S)
    edges = [(int(s), int(t), float(probs[s, t])) for s, t in zip(*np.nonzero(probs >= min_prob)) if s != t]
    states = f"{S} states" if L == S else f"{S} points x previous pose ({L} states, shown per point)"
    title = f"{snap.path.name if snap.path else 'snapshot'}: {states}, stage {snap.attrs.get('stage')}, edges: {rule} >= {min_prob:g}"
    return StateGraph(u=u, touch=touch, visits=visits.astype(np.int64), best_action=np.asarray(best, dtype=np.int64),
                      best_prob=best_prob, self_prob=np.diag(probs).copy(), edges=edges, patterns=spec.poses.patterns(),
                      rule=rule, min_prob=min_prob, title=title)


def node_label(graph: StateGraph, s: int, compact: bool = False) -> str:
    """Lines describing state s: index, visits, nearest pose, the policy's pose, self-loop
    (compact: index, visits and the policy's pose only)."""
    if compact:
        a = int(graph.best_action[s])
        return f"s{s} n{graph.visits[s]}" + (f"\nact {a} ({graph.best_prob[s]:.2f})" if a >= 0 else "")
    lines = [f"s{s}  visits {graph.visits[s]}", f"near pose {graph.nearest_pose(s)}"]
    if graph.best_action[s] >= 0:
        a = int(graph.best_action[s])
        lines.append(f"act {a} {graph.patterns[a]} ({graph.best_prob[s]:.2f})")
    if graph.self_prob[s] >= graph.min_prob:
        lines.append(f"stay {graph.self_prob[s]:.2f}")
    return "\n".join(lines)


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def to_dot(graph: StateGraph) -> str:
    """Graphviz text: one node per state (`s0`, `s1`, ...), one edge per kept transition, its
    probability as label and width."""
    top = max(1, int(graph.visits.max()) if graph.n_states else 1)
    lines = ["digraph states {", f"  graph [label={_quote(graph.title)}, labelloc=t, fontname=Helvetica];",
             "  node [shape=box, style=rounded, fontname=Helvetica, fontsize=10];", "  edge [fontname=Helvetica, fontsize=9];"]
    for s in range(graph.n_states):
        touch = "".join(str(int(b)) for b in graph.touch[s])
        u = " ".join(f"{v:.2f}" for v in graph.u[s])
        label = f"{node_label(graph, s)}\ntouch {touch}"
        lines.append(f"  s{s} [label={_quote(label)}, tooltip={_quote('u ' + u)}, penwidth={1.0 + 3.0 * graph.visits[s] / top:.2f}];")
    for s, t, p in graph.edges:
        lines.append(f"  s{s} -> s{t} [label=\"{p:.2f}\", penwidth={0.5 + 5.0 * p:.2f}, weight={max(1, round(100 * p))}];")
    lines.append("}")
    return "\n".join(lines) + "\n"
