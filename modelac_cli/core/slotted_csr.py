"""A CSR matrix with free slots per row, updated in place: the model's sparse cache.

Holds counts n(s, a, s') and reward sums on one sparsity pattern, rows r = s * A + a, columns s'.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

_MIN_FREE_SLOTS = 2  # free slots per row after a rebuild (at least half the fill)


class SlottedCSR:
    """CSR of counts and reward sums with free slots per row, updated in place.

    Each row keeps its edges in insertion order followed by free slots (value 0, column 0).
    A new edge takes a free slot of its row; a full row triggers a rebuild that gives every
    row max(2, fill / 2) free slots, so rows grow geometrically and rebuilds are amortised.
    Sums over a row therefore run in insertion order whatever the slot layout (adding 0
    changes nothing), which keeps a model rebuilt from its COO export bit-identical.
    """

    def __init__(self, rows, cols, n, rsum, S, A):
        """rows, cols, n, rsum: (k,) edges in insertion order; S states, A actions."""
        self._S, self._A = S, A
        self._build(rows, cols, n, rsum)

    def _build(self, rows, cols, n, rsum):
        n_rows = self._S * self._A
        fill = np.bincount(rows, minlength=n_rows)
        cap = fill + np.maximum(_MIN_FREE_SLOTS, fill // 2)
        indptr = np.zeros(n_rows + 1, dtype=np.int64)
        np.cumsum(cap, out=indptr[1:])
        order = np.argsort(rows, kind="stable")
        sorted_rows = rows[order]
        first = np.concatenate([[0], np.cumsum(fill)[:-1]]).astype(np.int64)  # first sorted position per row
        rank = np.arange(rows.size) - first[sorted_rows]
        slot = np.empty(rows.size, dtype=np.int64)
        slot[order] = indptr[sorted_rows] + rank
        size = int(indptr[-1])
        data = np.zeros(size)
        rdata = np.zeros(size)
        indices = np.zeros(size, dtype=np.int64)
        data[slot] = n
        rdata[slot] = rsum
        indices[slot] = cols
        self._fill = fill.astype(np.int64)
        self._indptr = indptr
        self._slot = np.zeros(max(64, 2 * rows.size), dtype=np.int64)
        self._slot[: rows.size] = slot
        self._n_edges = rows.size
        self._data, self._rdata, self._indices = data, rdata, indices
        self._wrap()

    def _wrap(self):
        shape = (self._S * self._A, self._S)
        self._mat = sp.csr_matrix((self._data, self._indices, self._indptr), shape=shape, copy=False)
        self._rmat = sp.csr_matrix((self._rdata, self._indices, self._indptr), shape=shape, copy=False)
        # scipy may convert index dtypes: keep mutating the arrays it actually uses
        self._indices = self._mat.indices
        self._rmat.indices = self._indices
        self._rmat.indptr = self._mat.indptr
        self._data, self._rdata = self._mat.data, self._rmat.data

    def add_edge(self, e, row, col):
        """Register new edge number e (the next one) at (row, col) with value 0; see bump."""
        if self._fill[row] == self._indptr[row + 1] - self._indptr[row]:
            self._rebuild_with(e, row, col)
            return
        slot = self._indptr[row] + self._fill[row]
        self._fill[row] += 1
        self._indices[slot] = col
        if e >= self._slot.size:
            self._slot = np.concatenate([self._slot, np.zeros_like(self._slot)])
        self._slot[e] = slot
        self._n_edges = e + 1

    def _rebuild_with(self, e, row, col):
        # current edges (in edge order) from the slot layout, then the new one; its count and
        # reward follow through bump()
        k = self._n_edges
        assert e == k, "edges are numbered consecutively"
        slots = self._slot[:k]
        rows = np.searchsorted(self._indptr, slots, side="right") - 1
        cols = np.asarray(self._indices[slots], dtype=np.int64)
        n = self._data[slots].copy()
        rs = self._rdata[slots].copy()
        self._build(np.append(rows, row), np.append(cols, col), np.append(n, 0.0), np.append(rs, 0.0))

    def bump(self, e, dn, dr):
        """Add dn to edge e's count and dr to its reward sum."""
        slot = self._slot[e]
        self._data[slot] += dn
        self._rdata[slot] += dr

    def grow(self, old_S, new_S, A):
        """Append empty rows and columns for states old_S..new_S-1."""
        extra_rows = (new_S - old_S) * A
        self._S = new_S
        base = int(self._indptr[-1])
        add = np.arange(1, extra_rows + 1, dtype=np.int64) * _MIN_FREE_SLOTS + base
        self._indptr = np.concatenate([np.asarray(self._mat.indptr, dtype=np.int64), add])
        pad = extra_rows * _MIN_FREE_SLOTS
        self._data = np.concatenate([self._data, np.zeros(pad)])
        self._rdata = np.concatenate([self._rdata, np.zeros(pad)])
        self._indices = np.concatenate([np.asarray(self._indices, dtype=np.int64), np.zeros(pad, dtype=np.int64)])
        self._fill = np.concatenate([self._fill, np.zeros(extra_rows, dtype=np.int64)])
        self._wrap()

    def matrix(self):
        """scipy CSR (S*A, S) float64 counts (free slots are explicit zeros)."""
        return self._mat

    def row_reward_sums(self):
        """(S*A,) reward sums per row, added in insertion order."""
        return self._rmat @ np.ones(self._S)
