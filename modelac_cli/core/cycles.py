"""Open-loop cycles ranked by a model whose state is the pose commanded last (research: the cycle start).

A cycle c = (c_0, ..., c_{L-1}) commands c_{j+1} after c_j, round and round. The coarsest model of
the logs that can score it keeps, per ordered pair (p, a) of consecutive commands within an
episode, the mean reward and the mean duration of the step that commanded a after p. The cycle's
rate is the reward it would earn per second if every step paid its pair's mean:

    rate(c) = sum_j mean_r(c_j, c_{j+1}) / sum_j mean_d(c_j, c_{j+1})

Nothing here knows where the joints are: the pair's mean is over every context the logs saw it
in, which is why it is a screen and not a plan (docs/lab/offline-planning.md, section 6, measures
how often its first pick walks).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .actor import theta_from_q


@dataclass(frozen=True)
class PairStats:
    """Sums over consecutive command pairs (p, a) of one robot's logs: (A, A) each."""

    reward: np.ndarray
    duration: np.ndarray
    count: np.ndarray


def pair_stats(actions, rewards, durations, episodes, n_actions: int) -> PairStats:
    """Sums of the reward and duration of every step i > 0 of an episode under the pair (a[i-1], a[i])."""
    a = np.asarray(actions, dtype=np.int64)
    ep = np.asarray(episodes)
    same = ep[1:] == ep[:-1]
    prev, now = a[:-1][same], a[1:][same]
    flat = prev * n_actions + now
    size = n_actions * n_actions

    def summed(values):
        return np.bincount(flat, weights=np.asarray(values, dtype=np.float64)[1:][same], minlength=size).reshape(n_actions, n_actions)

    return PairStats(summed(rewards), summed(durations), np.bincount(flat, minlength=size).reshape(n_actions, n_actions).astype(np.int64))


def add(a: PairStats, b: PairStats) -> PairStats:
    return PairStats(a.reward + b.reward, a.duration + b.duration, a.count + b.count)


def ranked_cycles(stats: PairStats, candidates, min_count: int = 5) -> list[tuple[float, tuple[int, ...], int]]:
    """(rate, cycle, fewest visits of its pairs), best first, over the candidate cycles (e.g.
    robot_check.gait_search.cycles) whose every pair the logs hold at least min_count times (ties:
    the shorter, then the smaller cycle)."""
    n = stats.count
    mean_r = np.where(n > 0, stats.reward / np.maximum(n, 1), 0.0)
    mean_d = np.where(n > 0, stats.duration / np.maximum(n, 1), 0.0)
    rows = []
    for c in candidates:
        c = tuple(int(x) for x in c)
        pairs = [(c[j], c[(j + 1) % len(c)]) for j in range(len(c))]
        fewest = min(int(n[p]) for p in pairs)
        if fewest < min_count:
            continue
        t = sum(mean_d[p] for p in pairs)
        if t <= 0:
            continue
        rows.append((float(sum(mean_r[p] for p in pairs) / t), c, fewest))
    rows.sort(key=lambda row: (-row[0], len(row[1]), row[1]))
    return rows


def cycle_actions(n_points: int, n_actions: int, cycle) -> np.ndarray:
    """The pose `cycle` commands in each (point, pose commanded last) state, (n_points (A + 1),),
    rows s (A + 1) + p: after c_j, c_{j+1}; after any other pose (and at an episode's first step,
    p = A), c_0. It depends on p alone."""
    after = {int(c): int(cycle[(j + 1) % len(cycle)]) for j, c in enumerate(cycle)}
    per_prev = np.array([after.get(p, int(cycle[0])) for p in range(n_actions + 1)], dtype=np.int64)
    return np.tile(per_prev, n_points)


def cycle_theta(n_points: int, n_actions: int, cycle, tau: float, greedy_prob: float) -> np.ndarray:
    """Actor preferences (n_points (A + 1), A) that command `cycle_actions` with probability
    greedy_prob, the other poses sharing the rest evenly (actor.theta_from_q's bonus on a one-hot
    Q). The table depends on the pose before alone, so the previous-pose bias actor holds it exactly."""
    actions = cycle_actions(n_points, n_actions, cycle)
    chosen = np.zeros((actions.size, n_actions))
    chosen[np.arange(actions.size), actions] = 1.0
    return theta_from_q(chosen, tau, greedy_prob=greedy_prob)
