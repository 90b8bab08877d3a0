"""Maximum-likelihood transition model of the discrete states (the paper's 3.2).

Counts n(s, a, s'), reward sums and duration sums, kept sparse: one *edge* per observed
(s, a, s') in first-seen order.  Rows are indexed r = s * A + a, so growing the number of
states appends rows and never renumbers.

Untried pairs.  P(s'|s,a) = n / sum n needs a rule where sum n = 0.  Every rule is written as a
phantom self-loop: row r gets a pseudo-count c_r on s' = s carrying reward r0 per visit, so

    P(s'|s,a) = (n(s,a,s') + c_r [s' = s]) / (N(s,a) + c_r)
    r(s,a)    = (sum_s' rsum(s,a,s') + c_r r0) / (N(s,a) + c_r)

with, by `untried`:
  'optimistic' (default): c_r = 1 if N(s,a) = 0 else 0; r0 = `optimistic_reward`, or when that
      is None the largest mean reward of any tried pair (0 before any data).  An untried pair
      looks like a way to collect the best reward seen so far forever (R-max style), so the
      critic values states with untried actions highly and the actor is drawn to try them.
  'self-loop': c_r = 1 if N(s,a) = 0 else 0; r0 = 0.  Pessimistic: standing still looks as good
      as trying, which freezes exploration when rewards are mostly positive (DESIGN 1).
  'prior': c_r = `prior_count` for every pair (a Dirichlet-style prior on staying put, with
      reward r0 chosen as for 'optimistic'); tried pairs are shrunk towards it too.
Tried pairs under 'optimistic' and 'self-loop' are pure maximum likelihood.

Exactness.  Per-row reward sums are always added in edge insertion order, so a model rebuilt
from `to_coo()` computes bit-identical values to the model that produced it.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .slotted_csr import SlottedCSR

UNTRIED_RULES = ("optimistic", "self-loop", "prior")
_KEY_STRIDE = 1 << 32  # edge key = row * _KEY_STRIDE + s'


class TransitionModel:
    """Counts, reward sums (reward unit, e.g. mm per decision step) and duration sums (s).

    n_states S, n_actions A; untried, optimistic_reward, prior_count: see the module docstring.
    """

    def __init__(self, n_states: int, n_actions: int, *, untried: str = "optimistic",
                 optimistic_reward: float | None = None, prior_count: float = 1.0):
        if untried not in UNTRIED_RULES:
            raise ValueError(f"untried must be one of {UNTRIED_RULES}, got {untried!r}")
        if untried == "prior" and not prior_count > 0:
            raise ValueError("prior_count must be > 0 for untried='prior'")
        if n_states < 0 or n_actions < 1:
            raise ValueError("need n_states >= 0 and n_actions >= 1")
        self.untried = untried
        self.optimistic_reward = None if optimistic_reward is None else float(optimistic_reward)
        self.prior_count = float(prior_count)
        self._S, self._A = int(n_states), int(n_actions)
        self._nnz = 0
        cap = 64
        self._e_row = np.zeros(cap, dtype=np.int64)
        self._e_col = np.zeros(cap, dtype=np.int64)
        self._e_n = np.zeros(cap, dtype=np.int64)
        self._e_r = np.zeros(cap)
        self._e_d = np.zeros(cap)
        self._edge_of: dict[int, int] = {}
        self._row_n = np.zeros(max(16, self._S * self._A), dtype=np.int64)
        self._cache = None  # SlottedCSR of counts and reward sums, built on first request

    # ----------------------------------------------------------------- sizes
    @property
    def n_states(self) -> int:
        return self._S

    @property
    def n_actions(self) -> int:
        return self._A

    @property
    def nnz(self) -> int:
        """Number of distinct observed (s, a, s')."""
        return self._nnz

    def visits(self):
        """(S, A) int64 N(s, a): number of observed transitions from s under a."""
        return self._row_n[: self._S * self._A].reshape(self._S, self._A).copy()

    def count(self, s: int, a: int) -> int:
        """N(s, a) of one pair (no copy of the whole table)."""
        return int(self._row_n[int(s) * self._A + int(a)])

    # --------------------------------------------------------------- updates
    def _check_states(self, *arrays):
        for x in arrays:
            x = np.asarray(x)
            if x.size and (x.min() < 0 or x.max() >= self._S):
                raise IndexError(f"state index out of range [0, {self._S}); call grow() first")

    def _reserve_edges(self, extra):
        need = self._nnz + extra
        if need > self._e_row.size:
            cap = max(need, 2 * self._e_row.size)
            for name in ("_e_row", "_e_col", "_e_n", "_e_r", "_e_d"):
                old = getattr(self, name)
                new = np.zeros(cap, dtype=old.dtype)
                new[: self._nnz] = old[: self._nnz]
                setattr(self, name, new)

    def update(self, s: int, a: int, s2: int, r: float, dur: float) -> None:
        """Add one observed transition s --a--> s2 with reward r and duration dur (s)."""
        S, A = self._S, self._A
        s, a, s2 = int(s), int(a), int(s2)
        if not (0 <= s < S and 0 <= s2 < S):
            raise IndexError(f"state index out of range [0, {S}); call grow() first")
        if not 0 <= a < A:
            raise IndexError(f"action index {a} out of range [0, {A})")
        row = s * A + a
        key = row * _KEY_STRIDE + s2
        e = self._edge_of.get(key)
        if e is None:
            self._reserve_edges(1)
            e = self._nnz
            self._nnz += 1
            self._edge_of[key] = e
            self._e_row[e], self._e_col[e] = row, s2
            if self._cache is not None:
                self._cache.add_edge(e, row, s2)
        self._e_n[e] += 1
        self._e_r[e] += r
        self._e_d[e] += dur
        self._row_n[row] += 1
        if self._cache is not None:
            self._cache.bump(e, 1.0, r)

    def add_batch(self, s, a, s2, r, dur) -> None:
        """Add many transitions at once: s, a, s2 (N,) int, r (N,) reward, dur (N,) seconds.

        Same counts as calling `update` in order; reward and duration sums equal it up to float
        rounding (the batch is summed per (s, a, s') first).  New (s, a, s') become edges in
        order of first appearance in the batch.
        """
        s, a, s2 = (np.asarray(x, dtype=np.int64).ravel() for x in (s, a, s2))
        r = np.asarray(r, dtype=np.float64).ravel()
        dur = np.asarray(dur, dtype=np.float64).ravel()
        if not (s.size == a.size == s2.size == r.size == dur.size):
            raise ValueError("add_batch arrays must have equal length")
        if s.size == 0:
            return
        self._check_states(s, s2)
        if a.min() < 0 or a.max() >= self._A:
            raise IndexError(f"action index out of range [0, {self._A})")
        rows = s * self._A + a
        keys = rows * _KEY_STRIDE + s2
        ukeys, first, inv = np.unique(keys, return_index=True, return_inverse=True)
        order = np.argsort(first, kind="stable")  # unique keys in order of first appearance
        ukeys = ukeys[order]
        rank = np.empty_like(order)
        rank[order] = np.arange(order.size)
        inv = rank[inv]
        cnt = np.bincount(inv, minlength=ukeys.size)
        rs = np.bincount(inv, weights=r, minlength=ukeys.size)
        ds = np.bincount(inv, weights=dur, minlength=ukeys.size)
        get = self._edge_of.get
        ids = np.fromiter((get(k, -1) for k in ukeys.tolist()), dtype=np.int64, count=ukeys.size)
        new = ids < 0
        n_new = int(new.sum())
        self._reserve_edges(n_new)
        new_ids = np.arange(self._nnz, self._nnz + n_new)
        ids[new] = new_ids
        self._e_row[new_ids] = ukeys[new] // _KEY_STRIDE
        self._e_col[new_ids] = ukeys[new] % _KEY_STRIDE
        self._edge_of.update(zip(ukeys[new].tolist(), new_ids.tolist()))
        self._nnz += n_new
        self._e_n[ids] += cnt
        self._e_r[ids] += rs
        self._e_d[ids] += ds
        np.add.at(self._row_n, rows, 1)
        self._cache = None

    def grow(self, n_states: int) -> None:
        """Append states so that there are n_states; existing indices and counts are kept."""
        n_states = int(n_states)
        if n_states < self._S:
            raise ValueError(f"cannot shrink from {self._S} to {n_states} states")
        if n_states == self._S:
            return
        need = n_states * self._A
        if need > self._row_n.size:
            new = np.zeros(max(need, 2 * self._row_n.size), dtype=np.int64)
            new[: self._row_n.size] = self._row_n
            self._row_n = new
        old = self._S
        self._S = n_states
        if self._cache is not None:
            self._cache.grow(old, n_states, self._A)

    # ------------------------------------------------------------ exports
    def to_coo(self):
        """(s, a, s2, n, rsum, dsum): one entry per observed (s, a, s'), in first-seen order.

        s, a, s2, n int64; rsum reward sums, dsum duration sums (s), float64.  `from_coo` on
        these arrays rebuilds an identical model.
        """
        k = self._nnz
        rows = self._e_row[:k]
        return (rows // self._A, rows % self._A, self._e_col[:k].copy(), self._e_n[:k].copy(),
                self._e_r[:k].copy(), self._e_d[:k].copy())

    @classmethod
    def from_coo(cls, n_states, n_actions, s, a, s2, n, rsum, dsum, **rule):
        """Model from COO arrays (as from `to_coo`; entries must be distinct (s, a, s'), n >= 1).

        rule: untried, optimistic_reward, prior_count keywords.
        """
        m = cls(n_states, n_actions, **rule)
        s, a, s2, n = (np.asarray(x, dtype=np.int64).ravel() for x in (s, a, s2, n))
        rsum = np.asarray(rsum, dtype=np.float64).ravel()
        dsum = np.asarray(dsum, dtype=np.float64).ravel()
        k = s.size
        if not (a.size == s2.size == n.size == rsum.size == dsum.size == k):
            raise ValueError("from_coo arrays must have equal length")
        if k == 0:
            return m
        m._check_states(s, s2)
        if a.min() < 0 or a.max() >= m._A:
            raise IndexError("action index out of range")
        if n.min() < 1:
            raise ValueError("from_coo counts must be >= 1")
        rows = s * m._A + a
        keys = rows * _KEY_STRIDE + s2
        if np.unique(keys).size != k:
            raise ValueError("from_coo entries must be distinct (s, a, s')")
        m._reserve_edges(k)
        m._e_row[:k], m._e_col[:k], m._e_n[:k], m._e_r[:k], m._e_d[:k] = rows, s2, n, rsum, dsum
        m._nnz = k
        m._edge_of = dict(zip(keys.tolist(), range(k)))
        np.add.at(m._row_n, rows, n)
        return m

    def to_dense(self):
        """(counts (S,A,S) int64, reward_sum (S,A,S) float64, duration_sum (S,A,S) float64).

        For small S only (S*A*S entries each)."""
        S, A, k = self._S, self._A, self._nnz
        counts = np.zeros((S * A, S), dtype=np.int64)
        rsum = np.zeros((S * A, S))
        dsum = np.zeros((S * A, S))
        rows, cols = self._e_row[:k], self._e_col[:k]
        counts[rows, cols] = self._e_n[:k]
        rsum[rows, cols] = self._e_r[:k]
        dsum[rows, cols] = self._e_d[:k]
        return counts.reshape(S, A, S), rsum.reshape(S, A, S), dsum.reshape(S, A, S)

    @classmethod
    def from_dense(cls, counts, reward_sum, duration_sum, **rule):
        """Model from dense (S, A, S) arrays; edges are created in row-major order."""
        counts = np.asarray(counts)
        S, A, _ = counts.shape
        s, a, s2 = np.nonzero(counts)
        return cls.from_coo(S, A, s, a, s2, counts[s, a, s2], np.asarray(reward_sum)[s, a, s2],
                            np.asarray(duration_sum)[s, a, s2], **rule)

    # ------------------------------------------------- the effective model
    def _row_reward_sums(self):
        """(S*A,) sum of rewards per row, added in edge insertion order."""
        if self._cache is not None:
            return self._cache.row_reward_sums()
        k = self._nnz
        return np.bincount(self._e_row[:k], weights=self._e_r[:k], minlength=self._S * self._A)

    def fallback_reward(self, row_rsum=None) -> float:
        """r0: reward per visit of the phantom self-loop (see module docstring)."""
        if self.untried == "self-loop":
            return 0.0
        if self.optimistic_reward is not None:
            return self.optimistic_reward
        n = self._row_n[: self._S * self._A]
        tried = n > 0
        if not tried.any():
            return 0.0
        rr = self._row_reward_sums() if row_rsum is None else row_rsum
        return float((rr[tried] / n[tried]).max())

    def speed_row_sums(self, seconds: float):
        """(S*A,) for each row, count x `seconds` x total reward / max(total duration, count x
        `seconds`): what the row's steps would have summed had each been paid r x `seconds` /
        max(d, `seconds`) (the learners' speed reward), when only the sums are known."""
        S, A, k = self._S, self._A, self._nnz
        n = self._row_n[: S * A].astype(np.float64)
        dsum = np.bincount(self._e_row[:k], weights=self._e_d[:k], minlength=S * A)
        return n * seconds * np.divide(self._row_reward_sums(), np.maximum(dsum, n * seconds), out=np.zeros(S * A), where=n > 0)

    def rewards_from_row_sums(self, row_sums):
        """(S, A) effective expected rewards r(s, a) with these per-row reward sums (S*A,) in
        place of the model's, the untried-pair rule applied as in `backup_terms` (r0 taken over
        them)."""
        row_sums = np.asarray(row_sums, dtype=np.float64)
        coef, selfw, _ = self.backup_terms()
        return (coef * row_sums + selfw * self.fallback_reward(row_sums)).reshape(self._S, self._A)

    def backup_terms(self):
        """Per-row terms of the effective model, rows r = s * A + a, each (S*A,) float64:

        coef  = 1 / (N + c): multiplies the count-weighted sum of V over observed next states;
        selfw = c / (N + c): weight of the phantom self-loop on s;
        rbar  = (sum rsum + c r0) / (N + c): expected reward r(s, a).
        So E[V(s') | s, a] = coef * sum_s' n(s,a,s') V(s') + selfw * V(s).
        """
        n = self._row_n[: self._S * self._A].astype(np.float64)
        rr = self._row_reward_sums()
        r0 = self.fallback_reward(rr)
        if self.untried == "prior":
            c = np.full_like(n, self.prior_count)
        else:
            c = (n == 0).astype(np.float64)
        denom = n + c
        return 1.0 / denom, c / denom, (rr + c * r0) / denom

    def count_matrix(self):
        """scipy CSR (S*A, S) float64 of counts n(s, a, s'), cached and updated in place.

        May hold explicit zeros (free slots).  Read-only for callers.
        """
        if self._cache is None:
            self._cache = SlottedCSR(self._e_row[: self._nnz], self._e_col[: self._nnz],
                                      self._e_n[: self._nnz], self._e_r[: self._nnz],
                                      self._S, self._A)
        return self._cache.matrix()

    def transition_csr(self):
        """scipy CSR (S*A, S) of the effective P(s'|s,a), rows r = s * A + a (any S)."""
        S, A = self._S, self._A
        coef, selfw, _ = self.backup_terms()
        rows = np.arange(S * A)
        P = sp.diags(coef) @ self.count_matrix() + sp.csr_matrix(
            (selfw, (rows, rows // A)), shape=(S * A, S))
        P = P.tocsr()
        P.eliminate_zeros()
        return P

    def dense_counts(self):
        """(S*A, S) float64 counts, for the dense DP path at small S."""
        S, A, k = self._S, self._A, self._nnz
        m = np.zeros((S * A, S))
        m[self._e_row[:k], self._e_col[:k]] = self._e_n[:k]
        return m

    @property
    def P(self):
        """(S, A, S) effective transition probabilities (rows sum to 1).  Small S only."""
        S, A = self._S, self._A
        coef, selfw, _ = self.backup_terms()
        p = self.dense_counts() * coef[:, None]
        p[np.arange(S * A), np.repeat(np.arange(S), A)] += selfw
        return p.reshape(S, A, S)

    @property
    def R(self):
        """(S, A, S) effective mean reward of each transition: rsum / n on observed
        (s, a, s'), the phantom self-loop mixed in on s' = s; 0 where P = 0.  Small S only."""
        S, A, k = self._S, self._A, self._nnz
        n = self.dense_counts()
        rs = np.zeros((S * A, S))
        rs[self._e_row[:k], self._e_col[:k]] = self._e_r[:k]
        coef, selfw, _ = self.backup_terms()
        c = selfw / coef
        r0 = self.fallback_reward()
        diag = (np.arange(S * A), np.repeat(np.arange(S), A))
        n[diag] += c
        rs[diag] += c * r0
        out = np.divide(rs, n, out=np.zeros_like(rs), where=n > 0)
        return out.reshape(S, A, S)

    def expected_reward(self):
        """(S, A) effective expected reward r(s, a) per decision step (sum_s' P R)."""
        return self.backup_terms()[2].reshape(self._S, self._A)

    def mean_duration(self):
        """(S, A) mean step duration in seconds of tried pairs; 0 for untried ones."""
        S, A, k = self._S, self._A, self._nnz
        d = np.bincount(self._e_row[:k], weights=self._e_d[:k], minlength=S * A)
        n = self._row_n[: S * A]
        return np.divide(d, n, out=np.zeros(S * A), where=n > 0).reshape(S, A)

    # ------------------------------------------------------- likelihood
    def log_prob(self, s, a, s2, smoothing: float = 0.0):
        """(N,) log P_ML(s2 | s, a) of each transition under the *count* model.

        P = (n(s,a,s2) + smoothing) / (N(s,a) + smoothing * S): maximum likelihood when
        smoothing = 0 (then an unseen transition, or any transition from an untried pair, gives
        -inf), additive (Laplace) smoothing otherwise.  The untried-pair rule is not used: this
        is the likelihood of data under the counts, as used for scoring state splits.
        """
        s, a, s2 = (np.asarray(x, dtype=np.int64).ravel() for x in (s, a, s2))
        self._check_states(s, s2)
        k = self._nnz
        ekeys = self._e_row[:k] * _KEY_STRIDE + self._e_col[:k]
        order = np.argsort(ekeys)
        sk = ekeys[order]
        rows = s * self._A + a
        q = rows * _KEY_STRIDE + s2
        pos = np.minimum(np.searchsorted(sk, q), max(k - 1, 0))
        n = np.zeros(q.size)
        if k:
            hit = sk[pos] == q
            n[hit] = self._e_n[:k][order[pos[hit]]]
        num = n + smoothing
        den = self._row_n[rows] + smoothing * self._S
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.log(num) - np.log(den)
        out[num == 0] = -np.inf
        return out

    def log_likelihood(self, s, a, s2, smoothing: float = 0.0) -> float:
        """Sum of `log_prob` over a transition sequence (natural log)."""
        return float(self.log_prob(s, a, s2, smoothing).sum())
