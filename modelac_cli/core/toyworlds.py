"""Tiny pure-numpy worlds with known answers, for tests and benchmarks.

`ChainWorld`: states 0..N-1 in a row, action 0 = left, 1 = right.  Moving right from the last
state keeps the robot there and pays `goal_reward`; moving left from state 0 keeps it there and
pays `trap_reward` (a small, tempting local optimum, like standing still on the crawler).  With
probability `slip` the other action is executed.  Every step takes `step_s` seconds.  With
goal_reward / (1 - gamma) discounted from the far end beating trap_reward / (1 - gamma), the best
policy is "always right".

`random_sparse_model`: COO arrays of a random model where each (s, a) has 1..k next states, like
counts from real data.
"""

from __future__ import annotations

import numpy as np

LEFT, RIGHT = 0, 1


class ChainWorld:
    """A chain MDP.  n_states >= 2; reward unit: 1 per goal step."""

    n_actions = 2

    def __init__(self, n_states: int = 5, slip: float = 0.0, goal_reward: float = 1.0,
                 trap_reward: float = 0.0, step_s: float = 0.1):
        if n_states < 2:
            raise ValueError("a chain needs at least 2 states")
        self.n_states = int(n_states)
        self.slip = float(slip)
        self.goal_reward = float(goal_reward)
        self.trap_reward = float(trap_reward)
        self.step_s = float(step_s)

    def _move(self, s, a):
        if a == RIGHT:
            return min(s + 1, self.n_states - 1), self.goal_reward if s == self.n_states - 1 else 0.0
        return max(s - 1, 0), self.trap_reward if s == 0 else 0.0

    def step(self, s: int, a: int, rng):
        """One decision step: returns (s2, reward, duration_s).  Draws from rng only if slip > 0."""
        if self.slip > 0.0 and rng.random() < self.slip:
            a = 1 - a
        s2, r = self._move(s, a)
        return s2, r, self.step_s

    def true_model(self):
        """(P (S, 2, S), R (S, 2, S)): exact transition probabilities and rewards."""
        S = self.n_states
        P = np.zeros((S, 2, S))
        R = np.zeros((S, 2, S))
        for s in range(S):
            for a in (LEFT, RIGHT):
                for executed, p in ((a, 1.0 - self.slip), (1 - a, self.slip)):
                    s2, r = self._move(s, executed)
                    P[s, a, s2] += p
                    R[s, a, s2] = r  # the move to s2 pays the same whichever action led there
        return P, R

    def best_actions(self):
        """(S,) int64 the optimal action per state: always RIGHT (for the default rewards)."""
        return np.full(self.n_states, RIGHT, dtype=np.int64)


def random_sparse_model(n_states: int, n_actions: int, rng, max_next: int = 5,
                        visits_per_edge: int = 3, reward_scale: float = 1.0):
    """COO arrays (s, a, s2, n, rsum, dsum) of a random model, for TransitionModel.from_coo.

    Each (s, a) gets 1..max_next distinct next states, each seen 1..2*visits_per_edge times,
    with mean reward ~ N(0, reward_scale) and 0.1 s per step.
    """
    S, A = n_states, n_actions
    k = rng.integers(1, max_next + 1, size=S * A)
    rows = np.repeat(np.arange(S * A), k)
    cols = np.empty(rows.size, dtype=np.int64)
    pos = 0
    for i, ki in enumerate(k):
        cols[pos : pos + ki] = rng.choice(S, size=min(ki, S), replace=False) if ki <= S else np.arange(S)
        pos += ki
    n = rng.integers(1, 2 * visits_per_edge + 1, size=rows.size)
    rsum = rng.normal(0.0, reward_scale, size=rows.size) * n
    dsum = 0.1 * n
    return rows // A, rows % A, cols, n, rsum, dsum
