"""Dynamic programming in the learned model: the paper's critic (its 3.3) and planning.

Policy evaluation solves, for a stochastic policy pi (S, A),

    V(s) = sum_a pi(a|s) sum_s' P(s'|s,a) [R(s,a,s') + gamma V(s')]          (paper, 3.3)

with P and R the model's *effective* quantities (untried-pair rule included, see `model`).
Methods:
  * exact: a linear solve of (I - gamma P_pi) V = r_pi; P_pi is built dense for
    S <= DENSE_MAX_STATES and sparse above; solved by dense LAPACK for S <= DENSE_SOLVE_MAX
    and scipy.sparse.linalg.spsolve beyond.
  * iterate: Jacobi sweeps V <- r_pi + gamma P_pi V warm-started from V0, stopped with the
    MacQueen-Porteus bounds: after a sweep with d = V_new - V,
        V_new + c min(d) <= V_pi <= V_new + c max(d),   c = gamma / (1 - gamma),
    so we stop when c (max d - min d) <= 2 tol and return the midpoint, whose max-norm error
    is <= tol.  The bounds remove the slow mode (a constant shift, which contracts only by
    gamma) and leave the rate set by how fast the chain mixes.  One sweep costs one sparse
    matrix-vector product over the observed edges: O(nnz + S A).
`evaluate_policy(method='auto')` solves exactly for S <= DENSE_MAX_STATES (cheaper than any
iteration there) and iterates from V0 above.

Value iteration uses the same bounds on Q <- r + gamma E[max_a' Q(s', a')].

Discounting.  `gamma` is a number (per decision step, whatever the step's duration, as in the
paper) or an (S, A) array of per-pair discounts (a semi-Markov model: a learner discounting per
second of robot time passes gamma_s ** mean_duration(s, a), see `step_discounts`).  With an
array, P_pi carries the discounts, (I - P_pi^gamma) V = r_pi is solved, and the stopping bounds
use the largest discount.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

DENSE_MAX_STATES = 128  # 'auto' evaluation: exact dense solve up to here, warm iteration above
DENSE_SOLVE_MAX = 6000  # exact solve: dense LAPACK up to here (faster than sparse LU on
#                         model graphs, whose LU fills in), sparse LU above (memory)
DEFAULT_MAX_SWEEPS = 10_000
_ROUNDING_FLOOR = 64 * np.finfo(np.float64).eps  # tol is never asked below this, relative to max|V|


class Backup:
    """E[V(s') | s, a] and r(s, a) of a model snapshot, rows r = s * A + a; reward_offset (S, A)
    is added to r (the learners' time cost: minus the reward rate times each pair's duration).

    Built once per model state (O(S A) work plus the cached count matrix); `expect(V)` is
    then one matrix-vector product.  dense: use a dense (S*A, S) count array (small S).
    """

    def __init__(self, model, dense: bool | None = None, reward_offset=None):
        self.S, self.A = model.n_states, model.n_actions
        self.dense = self.S <= DENSE_MAX_STATES if dense is None else dense
        self.coef, self.selfw, self.rbar = model.backup_terms()
        if reward_offset is not None:  # (S, A) added to every pair's expected reward (a time cost)
            self.rbar = self.rbar + np.asarray(reward_offset, dtype=np.float64).reshape(-1)
        self.counts = model.dense_counts() if self.dense else model.count_matrix()
        self.self_state = np.repeat(np.arange(self.S), self.A)

    def expect(self, V):
        """(S*A,) expected next-state value under P(.|s, a) for V (S,)."""
        return self.coef * (self.counts @ V) + self.selfw * V[self.self_state]

    def q_values(self, V, gamma):
        """(S, A) Q(s, a) = r(s, a) + gamma E[V(s') | s, a]; gamma a number or (S, A)."""
        return (self.rbar + _per_row(gamma) * self.expect(V)).reshape(self.S, self.A)

    def transition_dense(self):
        """(S*A, S) effective P, dense."""
        c = self.counts if self.dense else self.counts.toarray()
        p = c * self.coef[:, None]
        p[np.arange(self.S * self.A), self.self_state] += self.selfw
        return p

    def policy_matrix(self, pi, discount=None):
        """(P_pi, r_pi): P_pi (S, S) dense ndarray or sparse CSR, r_pi (S,).  With discount
        (S, A), P_pi[s, s'] = sum_a pi(a|s) discount(s, a) P(s'|s, a) (r_pi is unchanged)."""
        S, A = self.S, self.A
        r_pi = (pi * self.rbar.reshape(S, A)).sum(axis=1)
        if discount is not None:
            pi = pi * discount
        if self.dense:
            P = self.transition_dense().reshape(S, A, S)
            return np.matmul(pi[:, None, :], P)[:, 0, :], r_pi
        w = pi.reshape(-1) * self.coef
        mix = sp.csr_matrix((w, (self.self_state, np.arange(S * A))), shape=(S, S * A))
        P_pi = mix @ self.counts + sp.diags((pi * self.selfw.reshape(S, A)).sum(axis=1))
        return P_pi.tocsr(), r_pi


def _per_row(gamma):
    """A discount as a number, or an (S, A) array flattened to rows s * A + a."""
    return gamma.reshape(-1) if isinstance(gamma, np.ndarray) else gamma


def _split_discount(gamma):
    """(scalar factor, (S, A) discount or None, largest discount) of a number or an array."""
    if isinstance(gamma, np.ndarray):
        return 1.0, gamma, float(gamma.max()) if gamma.size else 0.0
    return float(gamma), None, float(gamma)


def step_discounts(gamma_s: float, mean_duration, fallback_s: float):
    """(S, A) per-pair discounts gamma_s ** d(s, a) for a semi-Markov model, gamma_s the discount
    per second of robot time: d the pair's mean step duration (s), `fallback_s` for pairs never
    tried (mean_duration 0).  E[gamma^d] is approximated by gamma^E[d]."""
    d = np.asarray(mean_duration, dtype=np.float64)
    return np.power(gamma_s, np.where(d > 0.0, d, fallback_s))


def _check(model, pi, gamma):
    if isinstance(gamma, np.ndarray):
        if gamma.shape != (model.n_states, model.n_actions) or not (
                gamma.size == 0 or (gamma.min() >= 0.0 and gamma.max() < 1.0)):
            raise ValueError(f"per-pair discounts must be (S, A) in [0, 1), got shape {gamma.shape}")
    elif not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    pi = np.asarray(pi, dtype=np.float64)
    if pi.shape != (model.n_states, model.n_actions):
        raise ValueError(f"pi must be (S, A) = {(model.n_states, model.n_actions)}, got {pi.shape}")
    return pi


def solve_policy(model, pi, gamma: float, backup: Backup | None = None):
    """Exact V_pi (S,) by a linear solve of (I - gamma P_pi) V = r_pi.

    Dense LAPACK for S <= DENSE_SOLVE_MAX, scipy sparse LU (spsolve) beyond.  Cold: no warm
    start.  Units: reward unit per decision step, summed with discount gamma per step.
    backup: a prebuilt `Backup` (e.g. with a reward offset).
    """
    pi = _check(model, pi, gamma)
    S = model.n_states
    if S == 0:
        return np.zeros(0)
    g, discount, _ = _split_discount(gamma)
    P_pi, r_pi = (Backup(model) if backup is None else backup).policy_matrix(pi, discount)
    if S <= DENSE_SOLVE_MAX:
        P_pi = P_pi.toarray() if sp.issparse(P_pi) else P_pi
        return np.linalg.solve(np.eye(S) - g * P_pi, r_pi)
    M = (sp.identity(S, format="csc") - g * sp.csr_matrix(P_pi)).tocsc()
    return spla.spsolve(M, r_pi)


def iterate_policy(model, pi, gamma: float, V0=None, tol: float = 1e-8,
                   max_iter: int = DEFAULT_MAX_SWEEPS, backup: Backup | None = None):
    """Warm-started policy evaluation sweeps with MacQueen-Porteus stopping.

    Returns (V (S,), sweeps).  V0 (S,) or None (zeros).  Guarantee at return:
    max_s |V(s) - V_pi(s)| <= tol (unless max_iter was hit; tol is floored at the rounding level,
    64 eps gamma/(1-gamma) max|V|, so a too small tol cannot loop forever).
    backup: a prebuilt `Backup`.
    """
    pi = _check(model, pi, gamma)
    b = Backup(model) if backup is None else backup
    S, A = b.S, b.A
    if S == 0:
        return np.zeros(0), 0
    V = np.zeros(S) if V0 is None else np.array(V0, dtype=np.float64)
    g, discount, g_max = _split_discount(gamma)
    r_pi = (pi * b.rbar.reshape(S, A)).sum(axis=1)
    if discount is not None:
        pi = pi * discount
    pc = pi.reshape(-1) * b.coef
    ps = (pi * b.selfw.reshape(S, A)).sum(axis=1)
    c = g_max / (1.0 - g_max)
    counts = b.counts
    for k in range(1, max_iter + 1):
        Vn = r_pi + g * ((pc * (counts @ V)).reshape(S, A).sum(axis=1) + ps * V)
        d = Vn - V
        lo, hi = d.min(), d.max()
        if c * (hi - lo) <= 2.0 * max(tol, _ROUNDING_FLOOR * c * np.abs(Vn).max()):
            return Vn + c * 0.5 * (lo + hi), k
        V = Vn
    return V, max_iter


def evaluate_policy(model, pi, gamma: float, V0=None, tol: float = 1e-8,
                    max_iter: int = DEFAULT_MAX_SWEEPS, method: str = "auto"):
    """V_pi (S,) of stochastic policy pi (S, A) in the model, to convergence.

    method 'solve': exact linear solve (V0 unused); 'iterate': sweeps warm-started from V0
    (zeros if None) until the error bound is <= tol; 'auto': 'solve' for
    S <= DENSE_MAX_STATES, else 'iterate'.
    """
    if method == "auto":
        method = "solve" if model.n_states <= DENSE_MAX_STATES else "iterate"
    if method == "solve":
        return solve_policy(model, pi, gamma)
    if method == "iterate":
        return iterate_policy(model, pi, gamma, V0=V0, tol=tol, max_iter=max_iter)[0]
    raise ValueError(f"method must be 'auto', 'solve' or 'iterate', got {method!r}")


def value_iteration(model, gamma: float, tol: float = 1e-8, V0=None,
                    max_iter: int = DEFAULT_MAX_SWEEPS):
    """Optimal values in the model: returns (V* (S,), Q* (S, A)).

    Sweeps V <- max_a [r(s,a) + gamma E V(s')] with MacQueen-Porteus stopping; at return
    |V - V*| <= tol (up to gamma tol for Q), and V = max_a Q.
    """
    _check(model, np.zeros((model.n_states, model.n_actions)), gamma)
    b = Backup(model)
    S = b.S
    if S == 0:
        return np.zeros(0), np.zeros((0, b.A))
    V = np.zeros(S) if V0 is None else np.array(V0, dtype=np.float64)
    g_max = _split_discount(gamma)[2]
    c = g_max / (1.0 - g_max)
    for _ in range(max_iter):
        Vn = b.q_values(V, gamma).max(axis=1)
        d = Vn - V
        lo, hi = d.min(), d.max()
        V = Vn
        if c * (hi - lo) <= 2.0 * max(tol, _ROUNDING_FLOOR * c * np.abs(Vn).max()):
            V = Vn + c * 0.5 * (lo + hi)
            break
    Q = b.q_values(V, gamma)
    return Q.max(axis=1), Q


def greedy_policy(Q):
    """(S,) int64 argmax_a Q(s, a); ties go to the lowest action index."""
    return np.asarray(Q).argmax(axis=1).astype(np.int64)


def q_values(model, V, gamma: float):
    """(S, A) Q(s, a) = r(s, a) + gamma sum_s' P(s'|s,a) V(s') for V (S,)."""
    return Backup(model).q_values(np.asarray(V, dtype=np.float64), gamma)
