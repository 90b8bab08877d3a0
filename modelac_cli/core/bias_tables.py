"""A policy on (point, pose before) states as the previous-pose bias actor's two tables.

The bias actor (actor.PrevPoseBiasActor) prefers action a in state (s, p) by point[s, a] +
prev[p, a]. A plan made on the same states (`plan` of a previous-pose model) gives any (S P, A)
table theta; `split_tables` finds the two tables whose sum is closest to it, in least squares
weighted by how often each state was seen, so that a planned start can seed the default learner.
An additive theta (one that is a point table plus a previous-pose table) comes back exactly.

A conservative plan's theta is far from additive: its unsupported actions sit 20 below the
supported ones, and in least squares those large entries outweigh the few units by which the
planned action leads (on 600 random crawler steps relabelled for backward, the split's greedy
action was the plan's on 28% of the visits). `below_best` first floors every preference at
`depth` below its row's best (softmax rows do not change by a constant, so the rows are also
centred): at depth 5 the split kept the plan's greedy action on 69% of the visits.
"""

from __future__ import annotations

import numpy as np


def split_tables(theta, n_prev: int, weights=None):
    """(point (S, A), prev (n_prev, A)) minimising sum_{s,p} w[s,p] |theta[s P + p] - point[s] - prev[p]|^2.

    theta: (S n_prev, A), rows ordered s n_prev + p (the learner states of a previous-pose
    representation); weights: (S n_prev,) >= 0, e.g. visits (None: all 1). A state of weight 0
    does not pull; a point (or a pose before) with no weight anywhere gets a zero row. The sum
    point[s] + prev[p] is unique on the weighted states; the split of a constant between the
    tables is not, and is fixed by giving prev's weighted mean over its rows zero per action.
    Solved exactly: the normal equations with the points eliminated leave an n_prev x n_prev
    system (solved by least squares, as it is singular along the constant)."""
    theta = np.asarray(theta, dtype=np.float64)
    if theta.ndim != 2 or n_prev < 1 or theta.shape[0] % n_prev:
        raise ValueError(f"theta of shape {theta.shape} is not points x {n_prev} poses before, by actions")
    A = theta.shape[1]
    S = theta.shape[0] // n_prev
    t = theta.reshape(S, n_prev, A)
    w = np.ones((S, n_prev)) if weights is None else np.asarray(weights, dtype=np.float64).reshape(S, n_prev)
    if np.any(w < 0) or not np.all(np.isfinite(w)):
        raise ValueError("weights must be finite and >= 0")
    w_point, w_prev = w.sum(axis=1), w.sum(axis=0)
    seen = w_point > 0
    inv = np.zeros(S)
    inv[seen] = 1.0 / w_point[seen]
    rhs_point = np.einsum("sp,spa->sa", w, t)  # (S, A)
    rhs_prev = np.einsum("sp,spa->pa", w, t)  # (P, A)
    # point = (rhs_point - w prev) / w_point; put into prev's equations
    schur = np.diag(w_prev) - (w.T * inv) @ w
    b = rhs_prev - (w.T * inv) @ rhs_point
    prev = np.linalg.lstsq(schur, b, rcond=None)[0]
    prev[w_prev <= 0] = 0.0
    total = w_prev.sum()
    if total > 0:
        prev[w_prev > 0] -= (w_prev[:, None] * prev).sum(axis=0) / total
    point = (rhs_point - w @ prev) * inv[:, None]
    return point, prev


PLAN_DEPTH = 5.0
"""How far below its row's best a plan's preference counts, for the split (`below_best`): e^-5,
an action about 150 times less likely than the best; deeper ones are floored there."""


def below_best(theta, depth: float = PLAN_DEPTH):
    """(N, A) theta with each row's preferences floored at `depth` below the row's maximum, then
    each row centred (mean 0): the same softmax where no preference lies deeper than `depth`."""
    theta = np.asarray(theta, dtype=np.float64)
    if not depth > 0:
        raise ValueError(f"depth must be > 0, got {depth}")
    floored = np.maximum(theta - theta.max(axis=1, keepdims=True), -depth)
    return floored - floored.mean(axis=1, keepdims=True)
