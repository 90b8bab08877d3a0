"""Better representations offline: centre-of-gravity adjustment and likelihood-based splitting
(the paper's 3.4, Fig. 7; DESIGN 1 "Improving the representation").

Everything here works in the quantiser's *scaled* observation space and on one stored
experience sequence, given as

    Z      (M, D) float64  scaled observations in the order a learner met them, each moment once
                           (the pipeline's `observation_sequence`);
    i_obs  (N,) int64      row of Z before transition t;   i_next (N,) int64  row of Z after it;
    action (N,) int64      pose index of transition t.

A partition of Z is always the nearest-point (Voronoi) partition of a set of points, computed by
`Quantizer.assign_many(grow=False)`, so the states found here are exactly the states the online
quantiser gives for the same points (ties to the lowest index).

Adj (`adjust_points`): Lloyd iterations.  Each round assigns every row of Z to its nearest point
and moves each point to the centre of gravity of its rows; points without rows stay put.

Split (`split_state`, `greedy_split`): a state is cut in two by 2-means on its rows; the state
keeps its index with the centroid of the larger half and the other centroid is appended as state
S.  All of Z is then re-quantised (the neighbours' cells move a little too: it stays Voronoi).

Scores.  Raw likelihoods of two partitions are not comparable: a finer partition spreads the
probability of the *next* state over more states, so it can lose likelihood even when it predicts
better (and with in-sample counts, finer *source* states always gain).  So a candidate partition
f of the source states is scored by how well it predicts the next state in a FIXED partition g
(the partition before the split, the same for every candidate of a round), with

  * 'heldout': k-fold cross-validation.  For each fold, counts n(f(s), a, g(s')) from the other
    folds give P = (n + alpha) / (N(f(s), a) + alpha * S_g) (additive smoothing, alpha =
    `smoothing`, S_g the number of states of g); the score is the sum of log P over the fold's
    transitions, summed over folds.  A split whose halves behave alike loses (less data per row,
    more smoothing); a split that separates different behaviours gains.
  * 'bic': in-sample maximum-likelihood log P(g(s') | f(s), a) summed over all N transitions,
    minus 0.5 * k * log N, with k = the free parameters actually used: summed over tried rows
    (f(s), a) of (number of distinct next states g(s') seen - 1).

A split's *gain* is score(candidate) - score(current partition), both with the same g and folds;
a split is accepted only when its gain is > 0.  The per-round records also carry scores that do
not fix g (see `partition_stats`), which is what the paper plots as "the likelihood of the model".
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .quantizer import Quantizer

SCORES = ("heldout", "bic")
DEFAULT_SMOOTHING = 0.2
"""Additive smoothing alpha of the held-out score (pseudo-count per next state).  On 3000 random
crawler steps at 13 states, 0.2 gave the best held-out likelihood of {0.05, 0.1, 0.2, 0.5, 1}."""
DEFAULT_FOLDS = 5
"""Folds of the held-out score: each fold is scored with counts from the other four."""
TWO_MEANS_MAX_ITER = 100
GAIN_TOL_PER_TRANSITION = 1e-12
"""A gain must exceed this many nats per scored transition (times N) to count as > 0: splits that
change nothing (a deterministic state cut in two deterministic halves under 'bic') score an exact
0 that rounding would otherwise turn into +2e-13."""


# ----------------------------------------------------------------------------- partitions
def nearest_labels(points, Z):
    """(M,) int64 index of the nearest of points (K, D) for every row of Z (M, D).

    The quantiser's canonical rule (L2, ties to the lowest index), without growth; K >= 1.
    """
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2 or points.shape[0] == 0:
        raise ValueError("nearest_labels needs at least one point (K, D)")
    return Quantizer(points, np.inf).assign_many(np.asarray(Z, dtype=np.float64), grow=False)


def adjust_points(points, Z, rounds: int = 1):
    """Adj: move each point to the centre of gravity of the rows of Z assigned to it.

    points: (K, D) float64 in scaled observation space; Z: (M, D) scaled observations (each moment
    once, see the module docstring).  Each of `rounds` rounds re-quantises all of Z against the
    current points (nearest point, no growth) and replaces each point by the mean of its rows;
    a point with no rows stays where it is.  Stops early once a round moves nothing (further
    rounds would change nothing).  Returns (points (K, D) float64, shift (r,) float64: the largest
    L2 move of any point in each round done, r <= rounds).
    """
    P = np.array(points, dtype=np.float64, ndmin=2)
    Z = np.asarray(Z, dtype=np.float64)
    if rounds < 0:
        raise ValueError(f"rounds must be >= 0, got {rounds}")
    if Z.ndim != 2 or Z.shape[1] != P.shape[1]:
        raise ValueError(f"Z must be (M, {P.shape[1]}), got shape {Z.shape}")
    shifts = []
    if P.shape[0] == 0 or Z.shape[0] == 0:
        return P, np.zeros(0)
    K, D = P.shape
    for _ in range(rounds):
        lab = nearest_labels(P, Z)
        n = np.bincount(lab, minlength=K)
        sums = np.zeros((K, D))
        np.add.at(sums, lab, Z)
        new = P.copy()
        has = n > 0
        new[has] = sums[has] / n[has, None]
        shift = float(np.sqrt(((new - P) ** 2).sum(axis=1)).max())
        P = new
        shifts.append(shift)
        if shift == 0.0:
            break
    return P, np.asarray(shifts)


def heldout_folds(n: int, k: int = DEFAULT_FOLDS, episode=None):
    """(n,) int64 fold of every transition for the 'heldout' score, deterministic.

    With `episode` (n,) ids holding at least k distinct episodes: whole episodes alternate
    (fold = rank of the episode id mod k), so no episode is split across folds.  Otherwise
    every k-th transition: fold = t mod k.  k >= 2.
    """
    if k < 2:
        raise ValueError(f"need k >= 2 folds, got {k}")
    if episode is not None:
        episode = np.asarray(episode).ravel()
        if episode.size != n:
            raise ValueError("episode must have one id per transition")
        ids, rank = np.unique(episode, return_inverse=True)
        if ids.size >= k:
            return (rank % k).astype(np.int64)
    return (np.arange(n) % k).astype(np.int64)


# ---------------------------------------------------------------------------- scores
def _row_outcome_table(src, action, out, n_actions, n_out):
    """Distinct (row, outcome) keys with counts; row = src * A + a.  Returns (keys, counts)."""
    keys = (np.asarray(src, np.int64) * n_actions + np.asarray(action, np.int64)) * n_out + np.asarray(out, np.int64)
    return np.unique(keys, return_counts=True)


def ml_log_likelihood(src, action, out, n_actions: int, n_out: int) -> tuple[float, int]:
    """In-sample maximum-likelihood sum_t log P(out_t | src_t, a_t) (nats) with P = n / N from
    the same transitions, and the number of free parameters used (sum over tried rows of
    distinct outcomes - 1).  src, action, out: (N,) int; out in [0, n_out)."""
    src = np.asarray(src, np.int64)
    if src.size == 0:
        return 0.0, 0
    keys, n = _row_outcome_table(src, action, out, n_actions, n_out)
    rows = keys // n_out
    urows, inv = np.unique(rows, return_inverse=True)
    N_row = np.bincount(inv, weights=n)
    ll = float((n * (np.log(n) - np.log(N_row[inv]))).sum())
    return ll, int(keys.size - urows.size)


def heldout_log_likelihood(src, action, out, folds, n_actions: int, n_out: int,
                           smoothing: float = DEFAULT_SMOOTHING) -> float:
    """Cross-validated sum_t log P(out_t | src_t, a_t) (nats): each fold is scored with smoothed
    counts from the other folds, P = (n + alpha) / (N + alpha * n_out), alpha = smoothing > 0.
    A row never seen in the training folds predicts uniformly (1 / n_out)."""
    if not smoothing > 0:
        raise ValueError(f"smoothing must be > 0, got {smoothing}")
    src = np.asarray(src, np.int64)
    action = np.asarray(action, np.int64)
    out = np.asarray(out, np.int64)
    folds = np.asarray(folds, np.int64)
    if src.size == 0:
        return 0.0
    rows = src * n_actions + action
    keys = rows * n_out + out
    ukeys, kinv = np.unique(keys, return_inverse=True)
    urows, rinv = np.unique(rows, return_inverse=True)
    total = 0.0
    for f in np.unique(folds):
        test = folds == f
        train = ~test
        n_key = np.bincount(kinv[train], minlength=ukeys.size).astype(np.float64)
        n_row = np.bincount(rinv[train], minlength=urows.size).astype(np.float64)
        p = (n_key[kinv[test]] + smoothing) / (n_row[rinv[test]] + smoothing * n_out)
        total += float(np.log(p).sum())
    return total


def partition_score(src, action, out, n_actions: int, n_out: int, *, score: str, folds=None,
                    smoothing: float = DEFAULT_SMOOTHING) -> float:
    """Score (nats, higher is better) of source partition src against next-state partition out.

    'heldout': `heldout_log_likelihood` with the given folds; 'bic': `ml_log_likelihood` minus
    0.5 * (free parameters) * log N.  Compare two source partitions only with the same out,
    folds and smoothing (module docstring).
    """
    if score == "heldout":
        if folds is None:
            raise ValueError("the heldout score needs folds")
        return heldout_log_likelihood(src, action, out, folds, n_actions, n_out, smoothing)
    if score == "bic":
        ll, k = ml_log_likelihood(src, action, out, n_actions, n_out)
        n = len(np.asarray(src))
        return ll - 0.5 * k * np.log(n) if n else 0.0
    raise ValueError(f"score must be one of {SCORES}, got {score!r}")


def partition_stats(labels, i_obs, i_next, action, n_states: int, n_actions: int, *, folds,
                    smoothing: float = DEFAULT_SMOOTHING, reference=None, n_reference: int = 0) -> dict:
    """Per-transition log-likelihoods of one partition (nats per transition), for reports.

    labels: (M,) state of every row of Z.  Keys:
      log_likelihood_per_transition: in-sample ML log P(s' | s, a), the partition's own next
          states (what `TransitionModel.log_likelihood` gives; drops as states are split,
          as the paper observed);
      heldout_log_likelihood_per_transition: the same, cross-validated over `folds`;
      heldout_fixed_next_per_transition (only with `reference` (M,) labels of n_reference
          states): cross-validated log P(reference(s') | s, a), next states in one fixed
          partition, so comparable across rounds.
    """
    s, s2 = labels[i_obs], labels[i_next]
    n = max(len(s), 1)
    ll, _ = ml_log_likelihood(s, action, s2, n_actions, n_states)
    out = {
        "log_likelihood_per_transition": ll / n,
        "heldout_log_likelihood_per_transition": heldout_log_likelihood(s, action, s2, folds, n_actions, n_states, smoothing) / n,
    }
    if reference is not None:
        out["heldout_fixed_next_per_transition"] = heldout_log_likelihood(
            s, action, reference[i_next], folds, n_actions, n_reference, smoothing) / n
    return out


# ---------------------------------------------------------------------------- 2-means
def _lloyd2(X, c):
    """2-means from centroids c (2, D): returns (centroids (2, D), labels (n,)) or None when a
    cluster empties.  Assignment ties go to cluster 0."""
    lab = None
    for _ in range(TWO_MEANS_MAX_ITER):
        new = nearest_labels(c, X)
        if lab is not None and np.array_equal(new, lab):
            break
        lab = new
        n1 = int(lab.sum())
        if n1 == 0 or n1 == lab.size:
            return None
        c = np.stack([X[lab == 0].mean(axis=0), X[lab == 1].mean(axis=0)])
    return c, lab


def two_means(X, *, rng=None, restarts: int = 1):
    """Candidate 2-means splits of rows X (n, D): a list of (centroids (2, D), labels (n,)).

    The first candidate starts deterministically from the farthest-point pair (the row farthest
    from the mean, then the row farthest from that one; ties to the lowest row); each further
    restart (restarts - 1 of them, drawn from rng, a numpy Generator) starts from two distinct
    random rows.  Lloyd iterations run to a fixed point.  Candidates whose clusters coincide
    with an earlier candidate's, or where a cluster empties, are dropped.
    """
    X = np.asarray(X, dtype=np.float64)
    if X.shape[0] < 2:
        return []
    starts = []
    d0 = ((X - X.mean(axis=0)) ** 2).sum(axis=1)
    a = int(d0.argmax())
    b = int(((X - X[a]) ** 2).sum(axis=1).argmax())
    starts.append((a, b))
    for _ in range(max(restarts, 1) - 1):
        if rng is None:
            raise ValueError("restarts > 1 need an rng")
        i, j = rng.choice(X.shape[0], size=2, replace=False)
        starts.append((int(i), int(j)))
    out, seen = [], set()
    for i, j in starts:
        if np.array_equal(X[i], X[j]):
            continue
        got = _lloyd2(X, np.stack([X[i], X[j]]))
        if got is None:
            continue
        c, lab = got
        key = (lab == lab[0]).tobytes()  # same clustering whatever the cluster order
        if key in seen:
            continue
        seen.add(key)
        out.append((c, lab))
    return out


# ---------------------------------------------------------------------------- splitting
@dataclass
class SplitCandidate:
    """One way to cut state `state` in two: points (S+1, D) (state keeps index, new_state = S),
    labels (M,) of Z under them, the score gain (nats) and the transitions from each side."""

    state: int
    new_state: int
    points: np.ndarray
    labels: np.ndarray
    gain: float
    visits: tuple[int, int]


@dataclass
class SplitResult:
    """points (S', D) after the accepted splits, labels (M,) of Z under them, and one record
    per round (round 0 is the input partition; see `greedy_split`)."""

    points: np.ndarray
    labels: np.ndarray
    rounds: list[dict] = field(default_factory=list)


def split_state(points, Z, labels, state: int, i_obs, i_next, action, n_actions: int, *,
                score: str, folds=None, min_visits: int = 30, smoothing: float = DEFAULT_SMOOTHING,
                rng=None, restarts: int = 1, base_score: float | None = None):
    """Best split of one state, or None when no candidate is admissible.

    points (S, D), Z (M, D), labels (M,) = nearest_labels(points, Z); i_obs, i_next, action (N,).
    Candidates come from `two_means` on the rows of Z in `state` (the larger half keeps the
    index, the other centroid becomes state S).  Each is re-quantised over all of Z and must
    leave at least `min_visits` transitions leaving each side; it is scored by
    `partition_score` of its source states against the next states in the CURRENT partition
    (labels[i_next]), and its gain is that score minus the current partition's (`base_score`,
    computed when None).  Returns the candidate with the largest gain (first one on ties),
    whatever its sign.
    """
    points = np.asarray(points, dtype=np.float64)
    S = points.shape[0]
    out = labels[i_next]
    if base_score is None:
        base_score = partition_score(labels[i_obs], action, out, n_actions, S, score=score, folds=folds, smoothing=smoothing)
    rows = np.flatnonzero(labels == state)
    best = None
    for c, lab in two_means(Z[rows], rng=rng, restarts=restarts):
        keep = 0 if (lab == 0).sum() >= (lab == 1).sum() else 1
        P = np.concatenate([points, c[1 - keep][None, :]])
        P[state] = c[keep]
        new_labels = nearest_labels(P, Z)
        src = new_labels[i_obs]
        visits = (int((src == state).sum()), int((src == S).sum()))
        if min(visits) < min_visits:
            continue
        gain = partition_score(src, action, out, n_actions, S, score=score, folds=folds, smoothing=smoothing) - base_score
        if best is None or gain > best.gain:
            best = SplitCandidate(state, S, P, new_labels, float(gain), visits)
    return best


def greedy_split(points, Z, i_obs, i_next, action, n_actions: int, *, splits: int,
                 score: str = "heldout", folds=None, min_visits: int = 30,
                 smoothing: float = DEFAULT_SMOOTHING, rng=None, restarts: int = 1,
                 min_gain: float = 0.0, on_round=None) -> SplitResult:
    """Split greedily, one state per round (AdjSp1, AdjSp2, ...), at most `splits` rounds.

    points (S, D) scaled; Z (M, D); i_obs, i_next, action (N,) int (module docstring); folds
    (N,) int (needed for both scores' held-out reports, see `heldout_folds`).  Each round tries
    every state with at least 2 * min_visits transitions leaving it (`split_state`, in index
    order) and accepts the best candidate only if its gain > min_gain (nats; default 0, up to
    GAIN_TOL_PER_TRANSITION); otherwise it stops early.  The best of many candidates is picked
    on the same data it is scored on, so a small positive gain can be chance: in a synthetic
    world where no state hides a second behaviour ('test_refine'), about one run in five accepts
    one split of 0.5-2 nats under 'heldout'; `min_gain` of a few nats removes those.
    `rng` (numpy Generator) draws the 2-means restarts, in state order, round by round.

    rounds[0] describes the input partition; every accepted split adds
    {round, state, new_state, score, score_gain, visits [state, new_state], n_states,
     log_likelihood_per_transition, heldout_log_likelihood_per_transition,
     heldout_fixed_next_per_transition}
    (per-transition values in nats, `partition_stats`; the fixed next-state partition is the
    input one).  on_round(record) is called after every round.
    """
    if score not in SCORES:
        raise ValueError(f"score must be one of {SCORES}, got {score!r}")
    if folds is None:
        folds = heldout_folds(len(i_obs))
    P = np.array(points, dtype=np.float64, ndmin=2)
    Z = np.asarray(Z, dtype=np.float64)
    i_obs, i_next, action = (np.asarray(x, np.int64) for x in (i_obs, i_next, action))
    labels = nearest_labels(P, Z)
    reference, n_ref = labels.copy(), P.shape[0]

    def record(rnd, **extra):
        stats = partition_stats(labels, i_obs, i_next, action, P.shape[0], n_actions, folds=folds,
                                smoothing=smoothing, reference=reference, n_reference=n_ref)
        rec = {"round": rnd, **extra, "n_states": int(P.shape[0]), **stats}
        return rec

    rounds = [record(0, state=None, new_state=None, score=score, score_gain=None, visits=None)]
    if on_round is not None:
        on_round(rounds[-1])
    for rnd in range(1, splits + 1):
        S = P.shape[0]
        src = labels[i_obs]
        base = partition_score(src, action, labels[i_next], n_actions, S, score=score, folds=folds, smoothing=smoothing)
        leaving = np.bincount(src, minlength=S)
        best = None
        for k in range(S):
            if leaving[k] < 2 * min_visits:
                continue
            cand = split_state(P, Z, labels, k, i_obs, i_next, action, n_actions, score=score, folds=folds,
                               min_visits=min_visits, smoothing=smoothing, rng=rng, restarts=restarts,
                               base_score=base)
            if cand is not None and (best is None or cand.gain > best.gain):
                best = cand
        if best is None or not best.gain > min_gain + GAIN_TOL_PER_TRANSITION * len(i_obs):
            break
        P, labels = best.points, best.labels
        rounds.append(record(rnd, state=best.state, new_state=best.new_state, score=score,
                             score_gain=best.gain, visits=list(best.visits)))
        if on_round is not None:
            on_round(rounds[-1])
    return SplitResult(P, labels, rounds)
