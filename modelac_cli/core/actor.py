"""Softmax actor with eligibility traces (paper, Fig. 3, equations (2) and (3)).

pi(a|s) = exp(theta[s, a] / tau) / sum_b exp(theta[s, b] / tau).

Eligibility (2): d/dtheta log pi(a|s) is zero outside row s and (onehot(a) - pi(.|s)) / tau in
row s.  Trace: e <- e + eligibility; theta += alpha * delta * e; then (3): e <- gamma lambda e.

Trace pruning.  Only rows touched recently carry a trace.  After each decay, a row whose
largest |e| falls below `prune` (default 1e-12) is set to exactly 0 and leaves the active set:
with gamma lambda = 0.9 a row untouched for ~260 steps drops out, so per-step work and the set
of rows whose policy changes stay bounded.  The effect on theta is below 1e-12 alpha |delta| per
step per pruned row.
"""

from __future__ import annotations

import numpy as np

TRACE_PRUNE = 1e-12


def softmax_rows(theta, tau: float):
    """(k, A) row-wise softmax of theta / tau, stable; each row computed independently."""
    z = theta / tau
    z = z - z.max(axis=1, keepdims=True)
    np.exp(z, out=z)
    z /= z.sum(axis=1, keepdims=True)
    return z


class SoftmaxActor:
    """theta (S, A), policy pi (S, A) kept in sync, trace e (S, A) with an active-row mask.

    tau: temperature (in units of theta).  theta: initial (S, A) or None (zeros: uniform).
    """

    def __init__(self, n_states: int, n_actions: int, tau: float = 1.0, theta=None, floor: float = 0.0):
        if not tau > 0:
            raise ValueError(f"tau must be > 0, got {tau}")
        if not 0.0 <= floor < 1.0:
            raise ValueError(f"floor must be in [0, 1), got {floor}")
        self.tau = float(tau)
        self.floor = float(floor)
        self.n_actions = int(n_actions)
        if theta is None:
            theta = np.zeros((n_states, n_actions))
        self.theta = np.array(theta, dtype=np.float64).reshape(n_states, n_actions)
        self.trace = np.zeros_like(self.theta)
        self.active = np.zeros(n_states, dtype=bool)
        self.pi = softmax_rows(self.theta, self.tau)

    @property
    def n_states(self) -> int:
        return self.theta.shape[0]

    def set_tau(self, tau: float) -> None:
        """A new temperature: pi = softmax(theta / tau) from here on (theta and traces kept)."""
        if not tau > 0:
            raise ValueError(f"tau must be > 0, got {tau}")
        self.tau = float(tau)
        self.pi = softmax_rows(self.theta, self.tau)

    def probs(self, s: int):
        """(A,) pi(.|s) (a copy)."""
        return self.pi[s].copy()

    def policy(self):
        """(S, A) the whole stochastic policy (a copy)."""
        return self.pi.copy()

    def softmax_row(self, s: int, allowed=None):
        """(A,) the softmax pi(.|s), or with allowed ((A,) bool) the softmax restricted to the
        allowed actions: pi(a|s) / sum_{b allowed} pi(b|s), 0 for the others."""
        if allowed is None:
            return self.pi[s]
        p = np.where(allowed, self.pi[s], 0.0)
        return p / p.sum()

    def row(self, s: int, allowed=None):
        """(A,) the behaviour policy in s: the (restricted) softmax, mixed with `floor` of the
        uniform distribution over the offered actions when floor > 0, so that no offered action
        falls below floor / (number offered)."""
        p = self.softmax_row(s, allowed)
        if not self.floor:
            return p
        offered = np.ones(self.n_actions, dtype=bool) if allowed is None else np.asarray(allowed, dtype=bool)
        return (1.0 - self.floor) * p + self.floor * offered / offered.sum()

    def behaviour_policy(self):
        """(S, A) the policy the actor samples (softmax, with the floor mixed in)."""
        if not self.floor:
            return self.pi
        return (1.0 - self.floor) * self.pi + self.floor / self.n_actions

    def sample(self, s: int, rng, allowed=None) -> int:
        """Draw a ~ pi(.|s) (restricted to `allowed` when given) with one uniform from rng
        (inverse CDF)."""
        p = self.row(s, allowed)
        u = rng.random()
        a = int(np.searchsorted(np.cumsum(p), u, side="right"))
        a = min(a, self.n_actions - 1)
        if allowed is not None and not allowed[a]:  # u beyond the rounded cumulative sum
            a = int(np.flatnonzero(allowed)[-1])
        return a

    def greedy(self, s: int, allowed=None) -> int:
        """argmax_a theta[s, a] over the (allowed) actions (lowest index on ties)."""
        if allowed is None:
            return int(self.theta[s].argmax())
        return int(np.where(allowed, self.theta[s], -np.inf).argmax())

    def grad_log_pi(self, s: int, a: int, allowed=None):
        """(A,) row s of d log pi(a|s) / d theta: (onehot(a) - pi(.|s)) / tau (eq. 2), with the
        restricted softmax when `allowed` is given (then 0 on the actions not allowed).

        With a floor f, log of p_a = (1 - f) q_a + f / n (q the softmax row): the gradient is
        (1 - f) q_a (onehot(a) - q) / (tau p_a).  All other rows of the gradient are zero."""
        q = self.softmax_row(s, allowed)
        g = -q.copy()
        g[a] += 1.0
        if self.floor:
            g *= (1.0 - self.floor) * q[a] / self.row(s, allowed)[a]
        return g / self.tau

    def entropy_gradient(self, s: int, allowed=None):
        """(A,) d H(pi(.|s)) / d theta[s] = -pi_a (log pi_a + H) / tau, with the restricted
        softmax when `allowed` is given (0 on the actions not allowed); the softmax's entropy,
        the floor left out."""
        p = self.softmax_row(s, allowed)
        logp = np.log(np.where(p > 0.0, p, 1.0))
        H = -float(np.dot(p, logp))
        return -p * (logp + H) / self.tau

    def add_to_rows(self, rows, delta_theta) -> None:
        """theta[rows] += delta_theta (k, A) for (k,) int rows, then refresh pi there."""
        rows = np.atleast_1d(rows)
        self.theta[rows] += np.reshape(delta_theta, (rows.size, self.n_actions))
        self.pi[rows] = softmax_rows(self.theta[rows], self.tau)

    def set_row(self, s: int, values) -> None:
        """theta[s] = values (A,), then refresh pi there."""
        self.theta[s] = values
        self.pi[s] = softmax_rows(self.theta[s : s + 1], self.tau)[0]

    def accumulate(self, s: int, a: int, allowed=None, weight: float = 1.0) -> None:
        """e <- e + weight d log pi(a_t|s_t) / d theta, at the current policy (weight: an
        importance ratio when another policy chose a_t)."""
        self.trace[s] += weight * self.grad_log_pi(s, a, allowed)
        self.active[s] = True

    def step(self, delta: float, alpha: float):
        """theta += alpha delta e on the active rows, then refresh pi there.

        Returns the (k,) int64 rows whose policy changed."""
        rows = np.flatnonzero(self.active)
        if rows.size and delta != 0.0:
            self.theta[rows] += (alpha * delta) * self.trace[rows]
            self.pi[rows] = softmax_rows(self.theta[rows], self.tau)
        return rows

    def decay(self, factor: float, prune: float = TRACE_PRUNE) -> None:
        """e <- factor e (eq. 3; factor = gamma lambda), dropping rows below `prune`."""
        rows = np.flatnonzero(self.active)
        if not rows.size:
            return
        self.trace[rows] *= factor
        dead = rows[np.abs(self.trace[rows]).max(axis=1) < prune]
        if dead.size:
            self.trace[dead] = 0.0
            self.active[dead] = False

    def clear_traces(self) -> None:
        """e <- 0 (e.g. at an episode boundary)."""
        self.trace[self.active] = 0.0
        self.active[:] = False

    def grow(self, n_states: int) -> None:
        """Append states with theta = 0 (uniform policy) and no trace."""
        extra = int(n_states) - self.n_states
        if extra < 0:
            raise ValueError("cannot shrink the actor")
        if extra:
            A = self.n_actions
            self.theta = np.concatenate([self.theta, np.zeros((extra, A))])
            self.trace = np.concatenate([self.trace, np.zeros((extra, A))])
            self.active = np.concatenate([self.active, np.zeros(extra, dtype=bool)])
            self.pi = np.concatenate([self.pi, np.full((extra, A), 1.0 / A)])


def theta_from_q(Q, tau: float, mode: str = "bonus", greedy_prob: float = 0.7):
    """Actor parameters (S, A) that start from a plan's Q* (S, A).

    mode 'bonus' (default): theta[s, argmax Q[s]] = tau log(greedy_prob (A-1) / (1 - greedy_prob)),
        0 elsewhere, so pi(argmax|s) = greedy_prob and the other actions share the rest evenly:
        the plan is followed but every action stays cheap to revise.  Rows where Q is constant
        (nothing known) stay uniform.
    mode 'boltzmann': theta = Q - max_a Q, so pi = softmax(Q / tau): a Boltzmann policy on Q*,
        as peaked as the value differences measured in units of tau.
    """
    Q = np.asarray(Q, dtype=np.float64)
    S, A = Q.shape
    if mode == "boltzmann":
        return Q - Q.max(axis=1, keepdims=True)
    if mode != "bonus":
        raise ValueError(f"mode must be 'bonus' or 'boltzmann', got {mode!r}")
    if not (1.0 / A <= greedy_prob < 1.0):
        raise ValueError(f"greedy_prob must be in [1/A, 1), got {greedy_prob}")
    theta = np.zeros((S, A))
    if A == 1:
        return theta
    bonus = tau * np.log(greedy_prob * (A - 1) / (1.0 - greedy_prob))
    informative = Q.max(axis=1) - Q.min(axis=1) > 1e-12 * (1.0 + np.abs(Q).max(axis=1))
    rows = np.flatnonzero(informative)
    theta[rows, Q[rows].argmax(axis=1)] = bonus
    return theta


class PrevPoseBiasActor(SoftmaxActor):
    """A softmax actor on learner states x = s P + p (train --prev-pose-bias: s a point of the
    representation, p the pose commanded last, P = A + 1 with p = A before an episode's first
    step) whose preferences are the sum of two tables: theta[x] = point[x // P] + prev[x % P].

    A point's preferences are learned from every visit whatever the pose before, as a plain
    actor's are, and the (A + 1, A) previous-pose table is shared by all points: it can learn a
    cycle of poses (after 6 prefer 7) once, for every point. The gradient of log pi(a|x) is the
    same row for both tables, so each keeps a trace of it; the traces decay without pruning (the
    tables are small). `theta` and `pi` are kept in sync over all S P learner states, so sampling,
    the greedy action and a stored policy are those of the plain actor on them."""

    def __init__(self, n_states: int, n_actions: int, tau: float = 1.0, floor: float = 0.0, point=None, prev=None):
        """`point`: the points' table to start from ((n_states / (A + 1), A), e.g. a plan's
        theta on the plain states); None: zeros. `prev`: the previous-pose table to start from
        ((A + 1, A), e.g. bias_tables.split_tables of a plan on previous-pose states); None: zeros."""
        self.n_prev = int(n_actions) + 1
        if int(n_states) % self.n_prev:
            raise ValueError(f"{n_states} learner states are not points x {self.n_prev} previous poses")
        super().__init__(n_states, n_actions, tau, None, floor)
        shape = (int(n_states) // self.n_prev, int(n_actions))
        self.point = np.zeros(shape) if point is None else np.array(point, dtype=np.float64)
        if self.point.shape != shape:
            raise ValueError(f"the points' table must be {shape}, got {self.point.shape}")
        self.prev = np.zeros((self.n_prev, int(n_actions))) if prev is None else np.array(prev, dtype=np.float64)
        if self.prev.shape != (self.n_prev, int(n_actions)):
            raise ValueError(f"the previous-pose table must be {(self.n_prev, int(n_actions))}, got {self.prev.shape}")
        self.point_trace = np.zeros_like(self.point)
        self.prev_trace = np.zeros_like(self.prev)
        self.refresh()

    def refresh(self) -> None:
        """theta and pi from the two tables."""
        self.theta = (self.point[:, None, :] + self.prev[None, :, :]).reshape(-1, self.n_actions)
        self.pi = softmax_rows(self.theta, self.tau)
        if self.trace.shape != self.theta.shape:  # grown: the inherited per-state trace is unused
            self.trace = np.zeros_like(self.theta)
            self.active = np.zeros(self.theta.shape[0], dtype=bool)

    def accumulate(self, s: int, a: int, allowed=None, weight: float = 1.0) -> None:
        g = weight * self.grad_log_pi(s, a, allowed)
        self.point_trace[s // self.n_prev] += g
        self.prev_trace[s % self.n_prev] += g

    def step(self, delta: float, alpha: float):
        if delta != 0.0:
            self.point += (alpha * delta) * self.point_trace
            self.prev += (alpha * delta) * self.prev_trace
            self.refresh()
        return np.arange(self.n_states)

    def decay(self, factor: float, prune: float = TRACE_PRUNE) -> None:
        self.point_trace *= factor
        self.prev_trace *= factor

    def clear_traces(self) -> None:
        self.point_trace[:] = 0.0
        self.prev_trace[:] = 0.0

    def add_to_rows(self, rows, delta_theta) -> None:
        raise ValueError("the previous-pose bias actor has no free rows (entropy and the model actor are for the plain actor)")

    def set_row(self, s: int, values) -> None:
        raise ValueError("the previous-pose bias actor has no free rows")

    def grow(self, n_states: int) -> None:
        extra = int(n_states) // self.n_prev - self.point.shape[0]
        if extra < 0 or int(n_states) % self.n_prev:
            raise ValueError(f"cannot grow to {n_states} learner states")
        if extra:
            self.point = np.concatenate([self.point, np.zeros((extra, self.n_actions))])
            self.point_trace = np.concatenate([self.point_trace, np.zeros((extra, self.n_actions))])
        self.refresh()

    def tables(self) -> dict:
        return {"bias_point": self.point.copy(), "bias_prev": self.prev.copy(),
                "bias_point_trace": self.point_trace.copy(), "bias_prev_trace": self.prev_trace.copy()}

    def load_tables(self, d) -> None:
        self.point = np.array(d["bias_point"], dtype=np.float64)
        self.prev = np.array(d["bias_prev"], dtype=np.float64)
        self.point_trace = np.array(d["bias_point_trace"], dtype=np.float64)
        self.prev_trace = np.array(d["bias_prev_trace"], dtype=np.float64)
        self.refresh()
