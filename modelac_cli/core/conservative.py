"""Conservative planning from stored experience: value iteration that trusts only what the counts
support (DESIGN 9; in the spirit of offline RL: a count penalty as MOPO's uncertainty penalty, a
support constraint as BCQ's, an absorbing halt for unknown states as MOReL's; on the discrete model).

From the counts n(s, a, s') of a `TransitionModel` (its untried-pair rule is *not* used):

  N(s, a) = sum_s' n(s, a, s')                  visits of the pair
  N(s)    = sum_a N(s, a)                       visits of the state
  b(a|s)  = N(s, a) / N(s)                      the behaviour policy that made the data

  supported(s, a)  iff  N(s, a) >= min_visits  and  b(a|s) >= min_share

  r~(s, a) = R_ML(s, a) - penalty / sqrt(N(s, a))     (R_ML = summed reward / N(s, a))
  Q(s, a)  = r~(s, a) + gamma sum_s' n(s, a, s') / N(s, a) V(s')     on supported pairs
  V(s)     = max over supported a of Q(s, a);  V(s) = 0 where no action is supported

A state without a supported action is a halt: the plan makes no promise there and counts nothing
from it (value 0, the speed of standing still); its actor follows the logged behaviour
(`conservative_theta`). Unsupported pairs are never chosen; their stored Q
is `unsupported_q` (below every supported value of the plan), so argmax ignores them.

Units: rewards in the model's reward unit per decision step (mm of forward travel on the crawler);
`penalty` in the same unit (a pair tried once loses `penalty`, four times `penalty` / 2).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

DEFAULT_MAX_SWEEPS = 10_000
TIE_BREAK = 1e-6
"""Largest shift (x tau) of actor preferences that orders the supported actions by Q."""


@dataclass(frozen=True)
class ConservativePlan:
    """The result of `conservative_value_iteration`; S states, A actions."""

    V: np.ndarray
    """(S,) conservative state values (0 at halts)."""
    Q: np.ndarray
    """(S, A) penalised action values; unsupported pairs hold `unsupported_q`."""
    supported: np.ndarray
    """(S, A) bool: the pairs the plan may choose."""
    visits: np.ndarray
    """(S, A) int64 N(s, a)."""
    greedy: np.ndarray
    """(S,) int64 planned action; -1 where no action is supported."""
    penalty_applied: np.ndarray
    """(S, A) penalty / sqrt(N(s, a)) on supported pairs, 0 elsewhere (reward unit)."""
    sweeps: int
    """Value-iteration sweeps made."""

    @property
    def unsupported_q(self) -> float:
        """The value stored for unsupported pairs: one below the smallest supported Q (0 if none)."""
        q = self.Q[self.supported]
        return float(q.min()) - 1.0 if q.size else -1.0


def support_mask(visits, min_visits: int = 1, min_share: float = 0.0) -> np.ndarray:
    """(S, A) bool: N(s, a) >= min_visits (at least 1) and N(s, a) / N(s) >= min_share."""
    visits = np.asarray(visits, dtype=np.int64)
    if min_visits < 1:
        raise ValueError(f"min_visits must be at least 1, got {min_visits}")
    if not 0.0 <= min_share <= 1.0:
        raise ValueError(f"min_share must be in [0, 1], got {min_share}")
    state_n = visits.sum(axis=1, keepdims=True)
    visit_share = np.divide(visits, state_n, out=np.zeros(visits.shape), where=state_n > 0)
    return (visits >= min_visits) & (visit_share >= min_share)


def conservative_value_iteration(model, gamma: float, *, penalty: float = 0.0, min_visits: int = 1, min_share: float = 0.0,
                                 reward_sums=None, tol: float = 1e-8, max_iter: int = DEFAULT_MAX_SWEEPS) -> ConservativePlan:
    """Value iteration on the supported pairs of `model` with rewards penalised by
    penalty / sqrt(N(s, a)) (module docstring). Stops when gamma / (1 - gamma) max|V_k+1 - V_k|
    <= tol (so |V - V*| <= tol). gamma: discount per decision step in [0, 1); penalty >= 0;
    reward_sums: (S*A,) summed reward per pair, rows s * A + a, in place of the model's (e.g.
    `model.speed_row_sums(D)`, the learners' speed reward)."""
    if not 0.0 <= gamma < 1.0:
        raise ValueError(f"gamma must be in [0, 1), got {gamma}")
    if not penalty >= 0.0:
        raise ValueError(f"penalty must be >= 0, got {penalty}")
    S, A = model.n_states, model.n_actions
    visits = model.visits()
    supported = support_mask(visits, min_visits, min_share)
    n = visits.reshape(-1).astype(np.float64)
    ok = supported.reshape(-1)
    counts = model.count_matrix()  # (S*A, S) CSR of n(s, a, s')
    rsum = _row_reward_sums(model) if reward_sums is None else np.asarray(reward_sums, dtype=np.float64).reshape(-1)
    if rsum.shape != (S * A,):
        raise ValueError(f"reward_sums must be (S*A,) = ({S * A},), got {rsum.shape}")
    inv_n = np.divide(1.0, n, out=np.zeros_like(n), where=ok)
    pen = np.where(ok, penalty * np.sqrt(inv_n), 0.0)
    reward = np.where(ok, rsum * inv_n - pen, 0.0)
    has_action = supported.any(axis=1)
    V = np.zeros(S)
    c = gamma / (1.0 - gamma) if gamma > 0 else 0.0
    sweeps = 0
    Q = np.full(S * A, -np.inf)
    for sweeps in range(1, max_iter + 1):
        Q = np.where(ok, reward + gamma * inv_n * (counts @ V), -np.inf)
        Vn = np.where(has_action, Q.reshape(S, A).max(axis=1, initial=-np.inf, where=supported), 0.0)
        done = c * np.abs(Vn - V).max(initial=0.0) <= tol
        V = Vn
        if done:
            break
    Q = np.where(ok, reward + gamma * inv_n * (counts @ V), -np.inf).reshape(S, A)
    V = np.where(has_action, Q.max(axis=1, initial=-np.inf, where=supported), 0.0)
    greedy = np.where(has_action, np.where(supported, Q, -np.inf).argmax(axis=1), -1).astype(np.int64)
    finite = Q[supported]
    floor = float(finite.min()) - 1.0 if finite.size else -1.0
    return ConservativePlan(V=V, Q=np.where(supported, Q, floor), supported=supported, visits=visits, greedy=greedy,
                            penalty_applied=pen.reshape(S, A), sweeps=sweeps)


def _row_reward_sums(model) -> np.ndarray:
    """(S*A,) summed reward of each pair's observed transitions."""
    s, a, _, _, rsum, _ = model.to_coo()
    rows = np.asarray(s, dtype=np.int64) * model.n_actions + np.asarray(a, dtype=np.int64)
    return np.bincount(rows, weights=np.asarray(rsum, dtype=np.float64), minlength=model.n_states * model.n_actions)


def conservative_theta(plan: ConservativePlan, tau: float, greedy_prob: float = 0.7, unsupported_logit: float = 20.0) -> np.ndarray:
    """Actor parameters (S, A) of a conservative plan: in a state with supported actions the
    planned action has probability greedy_prob and the other supported ones share the rest
    evenly; unsupported actions sit `unsupported_logit` x tau below the supported ones (probability
    about e^-20: never sampled in practice, and never the greedy choice while a supported action is
    offered). At a halt (no supported action) the plan has no opinion and the actor follows the
    logged behaviour, Laplace-smoothed: pi(a|s) = (N(s, a) + 1) / (N(s) + A) (uniform where the
    state was never visited; greedy: its most logged action)."""
    S, A = plan.Q.shape
    n = plan.visits.astype(np.float64)
    theta = tau * np.log((n + 1.0) / (n.sum(axis=1, keepdims=True) + A))
    theta -= theta.max(axis=1, keepdims=True)
    for s in np.flatnonzero(plan.greedy >= 0):
        ok = plan.supported[s]
        k = int(ok.sum())
        theta[s] = 0.0
        theta[s, ~ok] = -unsupported_logit * tau
        # ties among the other supported actions broken by Q (a shift of at most TIE_BREAK tau):
        # where the planned pose is not offered (the pose held), greedy takes the next best
        order = np.argsort(np.argsort(plan.Q[s, ok], kind="stable"), kind="stable")
        theta[s, ok] = TIE_BREAK * tau * order / max(k, 1)
        if k > 1:
            theta[s, plan.greedy[s]] = tau * np.log(greedy_prob * (k - 1) / (1.0 - greedy_prob))
    return theta


def follow_behaviour(plan: ConservativePlan, counts) -> ConservativePlan:
    """The plan, except that in every state where `counts` (S, A), the actions a log's steps took
    there (plan --follow: its last part), holds a visit, the planned action is the one taken most
    often (ties: the lowest action), and that pair counts as supported; states the counts never
    visited keep the plan's action (or halt). Values and penalties stay the plan's."""
    counts = np.asarray(counts)
    if counts.shape != plan.visits.shape:
        raise ValueError(f"counts of shape {counts.shape} do not match the plan's {plan.visits.shape}")
    seen = np.flatnonzero(counts.sum(axis=1) > 0)
    greedy = plan.greedy.copy()
    greedy[seen] = counts[seen].argmax(axis=1)
    supported = plan.supported.copy()
    supported[seen, greedy[seen]] = True
    return replace(plan, greedy=greedy, supported=supported)


def last_visits(states, actions, n_states: int, n_actions: int, last: float) -> np.ndarray:
    """(S, A) counts of the actions of each state's own last `last` share of its visits (at least one),
    from steps in the log's order: states (n,) and actions (n,) ints (plan --follow's window: a
    state the run left early keeps the behaviour it had when it was last there)."""
    states, actions = np.asarray(states, dtype=np.int64), np.asarray(actions, dtype=np.int64)
    counts = np.zeros((n_states, n_actions), dtype=np.int64)
    order = np.argsort(states, kind="stable")  # each state's visits together, in the log's order
    starts = np.searchsorted(states[order], np.arange(n_states + 1))
    for s in np.flatnonzero(np.diff(starts)):
        at = order[starts[s]:starts[s + 1]]
        keep = at[len(at) - max(1, int(round(len(at) * last))):]
        np.add.at(counts[s], actions[keep], 1)
    return counts
