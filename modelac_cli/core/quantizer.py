"""Generative representative points: the paper's state quantiser (its 3.1).

A state is the index of the nearest representative point (L2 over an already *scaled*
observation vector, see `scale_observations`).  When the nearest distance exceeds the threshold
a new point is created at the observation.  Points are append-only: indices never change.

Exactness.  Every decision (which point is nearest, whether a point is created) is defined by
one canonical squared distance, `_sqdist`, an elementwise sum over dimensions in a fixed order.
Bulk work uses the fast expansion |z|^2 - 2 z.p + |p|^2 (a matrix product) only where its error
bound proves it agrees with the canonical value; rows where it could disagree (near ties, or a
nearest distance within rounding of the threshold) are recomputed canonically.  So
`assign_many` gives exactly what calling `assign` in order gives, and `find_threshold` counts
exactly what `assign_many` will create.  Ties go to the lowest index.
"""

from __future__ import annotations

import numpy as np

# Relative error allowed to the fast expansion formula before a row is recomputed canonically.
# Its true error is about (D + 2) * 1.1e-16 * (|z|^2 + |p|^2); this keeps a wide margin.
_FAST_REL_TOL = 1e-11
_MIN_CHUNK_ROWS = 64
_MAX_CHUNK_ROWS = 1 << 12  # keeps a chunk's (rows, points) block in cache


def scale_observations(obs, center, scale):
    """Map raw observations to the quantiser's space.

    obs: (N, D) or (D,) raw observations (e.g. joint angles in rad and touch bits);
    center, scale: (D,).  Returns float64 (obs - center) * scale, same shape as obs.
    For the crawler the pipeline picks center/scale so joints land in [-1, 1] and touch bits
    stay 0/1.
    """
    obs = np.asarray(obs, dtype=np.float64)
    return (obs - np.asarray(center, dtype=np.float64)) * np.asarray(scale, dtype=np.float64)


def _sqdist(Z, P):
    """Canonical squared L2 distances.  Z (m, D), P (k, D) -> (m, k) float64.

    Summed over dimensions in index order with elementwise operations only, so a value does
    not depend on how many rows or points are computed together.
    """
    acc = np.zeros((Z.shape[0], P.shape[0]))
    for d in range(Z.shape[1]):
        diff = Z[:, d, None] - P[None, :, d]
        acc += diff * diff
    return acc


def _sqdist_to(Z, p):
    """Canonical squared distances of rows Z (m, D) to one point p (D,) -> (m,)."""
    acc = np.zeros(Z.shape[0])
    for d in range(Z.shape[1]):
        diff = Z[:, d] - p[d]
        acc += diff * diff
    return acc


def _augment(Z):
    """(N, D+1) rows [z, 1], so that [z, 1] . [-2p, |p|^2] = |p|^2 - 2 z.p."""
    return np.concatenate([Z, np.ones((Z.shape[0], 1))], axis=1)


def _nearest_block(Z, Zaug, zn, P, Paug):
    """Canonical nearest point of each row.  Z (m, D), Zaug (m, D+1) from `_augment`,
    zn (m,) = |z|^2, P (k, D) with k >= 1, Paug (k, D+1) rows [-2p, |p|^2].
    Returns (index (m,) int64, canonical squared distance (m,) float64)."""
    m, k = Z.shape[0], P.shape[0]
    if k == 1:
        idx = np.zeros(m, dtype=np.int64)
    else:
        approx = Zaug @ Paug.T  # squared distance minus |z|^2
        idx = approx.argmin(axis=1)
        rows = np.arange(m)
        best = approx[rows, idx]
        approx[rows, idx] = np.inf
        second = approx.min(axis=1)
        tol = _FAST_REL_TOL * (zn + Paug[:, -1].max()) + 1e-300
        unsure = np.flatnonzero(second - best <= 2.0 * tol)
        if unsure.size:
            idx[unsure] = _sqdist(Z[unsure], P).argmin(axis=1)
    d2 = np.zeros(m)
    Pi = P[idx]
    for d in range(Z.shape[1]):
        diff = Z[:, d] - Pi[:, d]
        d2 += diff * diff
    return idx.astype(np.int64), d2


class Quantizer:
    """Representative points with on-demand growth.

    points: (K, D) float64 initial points in scaled observation space (K may be 0);
    threshold: L2 distance in the same space above which a new point is created (paper: 2.0).
    """

    def __init__(self, points, threshold: float):
        pts = np.array(points, dtype=np.float64, ndmin=2)
        if pts.ndim != 2:
            raise ValueError(f"points must be (K, D), got shape {pts.shape}")
        if not threshold >= 0.0:
            raise ValueError(f"threshold must be >= 0, got {threshold}")
        self.threshold = float(threshold)
        self._dim = pts.shape[1]
        self._n = pts.shape[0]
        cap = max(16, 2 * self._n)
        self._buf = np.zeros((cap, self._dim))
        self._buf[: self._n] = pts
        self._aug = np.zeros((cap, self._dim + 1))  # rows [-2p, |p|^2] for the fast formula
        self._aug[: self._n, :-1] = -2.0 * pts
        self._aug[: self._n, -1] = np.einsum("ij,ij->i", pts, pts)

    @property
    def n_states(self) -> int:
        """Number of representative points K."""
        return self._n

    @property
    def dim(self) -> int:
        """Dimension D of the scaled observation vector."""
        return self._dim

    @property
    def points(self):
        """(K, D) float64 copy of the representative points, in creation order."""
        return self._buf[: self._n].copy()

    def _append(self, z):
        if self._n == self._buf.shape[0]:
            cap = 2 * self._buf.shape[0]
            self._buf = np.concatenate([self._buf, np.zeros_like(self._buf)])[:cap]
            self._aug = np.concatenate([self._aug, np.zeros_like(self._aug)])[:cap]
        self._buf[self._n] = z
        self._aug[self._n, :-1] = -2.0 * z
        self._aug[self._n, -1] = float(z @ z)
        self._n += 1
        return self._n - 1

    def _check(self, Z):
        Z = np.asarray(Z, dtype=np.float64)
        if Z.ndim != 2 or Z.shape[1] != self._dim:
            raise ValueError(f"observations must be (N, {self._dim}), got shape {Z.shape}")
        return Z

    def nearest(self, z):
        """Nearest point of one scaled observation z (D,).

        Returns (index, distance): int and float L2 distance; (-1, inf) when there are no points.
        """
        Z = self._check(np.asarray(z, dtype=np.float64)[None, :])
        if self._n == 0:
            return -1, float("inf")
        idx, d2 = _nearest_block(Z, _augment(Z), np.einsum("ij,ij->i", Z, Z), self._buf[: self._n], self._aug[: self._n])
        return int(idx[0]), float(np.sqrt(d2[0]))

    def assign(self, z, grow: bool = True):
        """State of one scaled observation z (D,).

        Returns (index, created).  With grow and nearest distance > threshold (or no points
        yet), a new point is created at z and its index K (the old count) is returned.
        Without grow, the nearest index is returned (-1 when there are no points).
        """
        before = self._n
        idx = self.assign_many(np.asarray(z, dtype=np.float64)[None, :], grow=grow)
        return int(idx[0]), self._n > before

    def assign_many(self, Z, grow: bool = True):
        """States of scaled observations Z (N, D), in order.  Returns idx (N,) int64.

        Identical to calling `assign` on each row in turn (points created by earlier rows are
        candidates for later rows), but vectorised: rows are processed in chunks against all
        current points, and only the rows after a creation are compared with the new point.
        """
        Z = self._check(Z)
        n = Z.shape[0]
        out = np.empty(n, dtype=np.int64)
        if n == 0:
            return out
        zn = np.einsum("ij,ij->i", Z, Z)
        Zaug = _augment(Z)
        thr2 = self.threshold * self.threshold
        start = 0
        if self._n == 0:
            if not grow:
                out[:] = -1
                return out
            self._append(Z[0])
            out[0] = 0
            start = 1
        chunk = _MIN_CHUNK_ROWS
        while start < n:
            stop = min(n, start + chunk)
            idx, d2 = _nearest_block(Z[start:stop], Zaug[start:stop], zn[start:stop],
                                     self._buf[: self._n], self._aug[: self._n])
            created_here = 0
            if grow:
                pos = 0
                while pos < d2.size:
                    over = d2[pos:] > thr2
                    j = int(over.argmax())
                    if not over[j]:
                        break
                    j += pos
                    k = self._append(Z[start + j])
                    created_here += 1
                    idx[j], d2[j] = k, 0.0
                    if j + 1 < idx.size:
                        dnew = _sqdist_to(Z[start + j + 1 : stop], self._buf[k])
                        better = dnew < d2[j + 1 :]
                        idx[j + 1 :][better] = k
                        d2[j + 1 :][better] = dnew[better]
                    pos = j + 1
            out[start:stop] = idx
            # many creations: short chunks (each creation rescans the chunk's tail);
            # none: long chunks (one matrix product covers them)
            if created_here:
                chunk = max(_MIN_CHUNK_ROWS, chunk // 2)
            else:
                chunk = min(_MAX_CHUNK_ROWS, chunk * 2)
            start = stop
        return out


def count_points(Z, threshold: float, init_points=None, limit=None) -> int:
    """Number of points after generating over scaled observations Z (N, D) in order.

    init_points: (K0, D) or None.  Stops early once the count exceeds `limit` (returns
    limit + 1 then).  Same decisions as `Quantizer.assign_many`.
    """
    Z = np.asarray(Z, dtype=np.float64)
    init = np.zeros((0, Z.shape[1])) if init_points is None else np.asarray(init_points, dtype=np.float64)
    return _count(Z, _augment(Z), np.einsum("ij,ij->i", Z, Z), init, float(threshold), limit)


def _count(Z, Zaug, zn, init, threshold, limit):
    """Count-only generation; `limit` None means no early stop.

    Keeps per row an approximate nearest squared distance m with error <= tol; rows whose m
    lies within tol of threshold^2 are made canonical, so every "m > threshold^2" decision
    equals the canonical one.
    """
    q = Quantizer(init, threshold)
    n = Z.shape[0]
    thr2 = threshold * threshold
    start = 0
    if q._n == 0 and n:
        q._append(Z[0])
        start = 1
    chunk = _MIN_CHUNK_ROWS
    while start < n:
        stop = min(n, start + chunk)
        P, Paug = q._buf[: q._n], q._aug[: q._n]
        Zc, znc = Z[start:stop], zn[start:stop]
        m = (Zaug[start:stop] @ Paug.T).min(axis=1) + znc
        tol = _FAST_REL_TOL * (znc + Paug[:, -1].max()) + 1e-300
        exact = np.abs(m - thr2) <= tol
        if exact.any():
            rows = np.flatnonzero(exact)
            m[rows] = _sqdist(Zc[rows], P).min(axis=1)
        before = q._n
        pos = 0
        while pos < m.size:
            over = m[pos:] > thr2
            j = int(over.argmax())
            if not over[j]:
                break
            j += pos
            k = q._append(Zc[j])
            if limit is not None and q._n > limit:
                return q._n
            if j + 1 < m.size:
                tail = slice(j + 1, m.size)
                m[tail] = np.minimum(m[tail], _sqdist_to(Zc[tail], q._buf[k]))
                unsure = np.flatnonzero((np.abs(m[tail] - thr2) <= tol[tail]) & ~exact[tail]) + j + 1
                if unsure.size:
                    m[unsure] = _sqdist(Zc[unsure], q._buf[: q._n]).min(axis=1)
                    exact[unsure] = True
            pos = j + 1
        chunk = max(_MIN_CHUNK_ROWS, chunk // 2) if q._n > before else min(_MAX_CHUNK_ROWS, chunk * 2)
        start = stop
    return q._n


def find_threshold(Z, n_states: int, init_points=None, max_iter: int = 60) -> float:
    """Threshold that yields exactly `n_states` points when generating over Z in order.

    Z: (N, D) scaled observations in their recorded order; init_points: (K0, D) or None.
    Bisection on the threshold: the count is non-increasing in the threshold on the whole but
    not strictly (a slightly larger threshold can move which observations become points, so
    the count wobbles near a jump).  When plain bisection misses the count, thresholds within
    1%, 3% and 10% of the crossing are sampled and every sampled interval whose ends lie on
    both sides of n_states is bisected too.  When no threshold is found (n_states < K0, more
    states than distinct observations, or a count that is jumped over), returns the threshold
    whose count was closest (ties: the larger threshold); check it with `count_points`.
    """
    Z = np.asarray(Z, dtype=np.float64)
    if Z.ndim != 2 or Z.shape[0] == 0:
        raise ValueError("find_threshold needs a non-empty (N, D) array")
    init = np.zeros((0, Z.shape[1])) if init_points is None else np.asarray(init_points, dtype=np.float64)
    zn = np.einsum("ij,ij->i", Z, Z)
    Zaug = _augment(Z)
    anchor = init[0] if init.shape[0] else Z[0]
    # at or above hi every observation is within the threshold of the anchor: no new points
    hi = float(np.sqrt(_sqdist_to(Z, anchor).max())) * (1.0 + 1e-9) + 1e-12
    seen: dict[float, int] = {}

    def count(t):
        if t not in seen:
            seen[t] = _count(Z, Zaug, zn, init, t, n_states)  # early stop: n_states + 1 means "more"
        return seen[t]

    def bisect(lo, hi, c_lo, c_hi):
        # invariant: c_lo and c_hi lie on opposite sides of n_states
        for _ in range(max_iter):
            mid = 0.5 * (lo + hi)
            if mid <= lo or mid >= hi:
                return None
            c = count(mid)
            if c == n_states:
                return mid
            if (c > n_states) == (c_lo > n_states):
                lo, c_lo = mid, c
            else:
                hi, c_hi = mid, c
        return None

    if count(hi) >= n_states:
        return hi
    found = bisect(0.0, hi, n_states + 1, count(hi))
    if found is not None:
        return found
    t_cross = min((t for t, c in seen.items() if c < n_states), default=hi)
    for width in (0.01, 0.03, 0.1):
        for t in np.linspace(t_cross * (1 - width), t_cross * (1 + width), 16):
            if count(float(t)) == n_states:
                return float(t)
        ts = sorted(seen)
        for t0, t1 in zip(ts[:-1], ts[1:]):
            c0, c1 = seen[t0], seen[t1]
            if (c0 - n_states) * (c1 - n_states) < 0:
                found = bisect(t0, t1, c0, c1)
                if found is not None:
                    return found
    return min(seen, key=lambda t: (abs(seen[t] - n_states), -t))
