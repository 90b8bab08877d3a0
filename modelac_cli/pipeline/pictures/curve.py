"""Learning curves: the reward per second of robot time (the learning signal's rate, in the
robot's reward unit: mm of forward travel minus the turning penalty on the crawler) against
decision steps and robot time. Not a forward speed: `evaluate` measures that."""

from __future__ import annotations

import csv
from pathlib import Path

from modelac_cli.store.atomic import AtomicFile

CURVE_COLUMNS = ("step", "robot_time_s", "n_states", "reward_per_s_window", "reward_per_s_total")
"""curve.csv's columns: reward_per_s_window over the row's `every` steps, reward_per_s_total since the start."""
OLD_COLUMNS = {"speed_window_mm_s": "reward_per_s_window", "speed_total_mm_s": "reward_per_s_total"}
"""The names the two reward columns had before (curve.csv, checkpoints, experiment results), read as the new ones."""


def renamed(row: dict) -> dict:
    """A curve row with the columns of OLD_COLUMNS under their present names."""
    return {OLD_COLUMNS.get(k, k): v for k, v in row.items()}


class CurveRecorder:
    """One row every `every` steps: the reward per second over those steps (window) and since the start."""

    def __init__(self, every: int, rows: list[dict] | None = None):
        self.every = max(1, int(every))
        self.rows = [renamed(r) for r in rows or []]
        last = self.rows[-1] if self.rows else None
        self.step = int(last["step"]) if last else 0
        self.robot_time = float(last["robot_time_s"]) if last else 0.0
        self.travel = float(last["reward_per_s_total"]) * self.robot_time if last else 0.0
        self._w_travel = 0.0
        self._w_time = 0.0

    def add(self, reward: float, duration_s: float, n_states: int) -> None:
        self.step += 1
        self.robot_time += duration_s
        self.travel += reward
        self._w_travel += reward
        self._w_time += duration_s
        if self.step % self.every == 0:
            self.rows.append(
                {
                    "step": self.step,
                    "robot_time_s": round(self.robot_time, 6),
                    "n_states": int(n_states),
                    "reward_per_s_window": self._w_travel / self._w_time if self._w_time > 0 else 0.0,
                    "reward_per_s_total": self.travel / self.robot_time if self.robot_time > 0 else 0.0,
                }
            )
            self._w_travel = self._w_time = 0.0

    def state(self) -> dict:
        """The exact running totals, for checkpoints: the rows alone round robot time and lose
        the steps of an unfinished window."""
        return {"step": self.step, "robot_time": self.robot_time, "travel": self.travel, "w_travel": self._w_travel, "w_time": self._w_time}

    @classmethod
    def restore(cls, every: int, rows: list[dict], state: dict | None = None) -> "CurveRecorder":
        """A recorder continuing from checkpointed rows and, when stored, its exact `state()`."""
        rec = cls(every, rows)
        if state:
            rec.step, rec.robot_time, rec.travel = int(state["step"]), float(state["robot_time"]), float(state["travel"])
            rec._w_travel, rec._w_time = float(state["w_travel"]), float(state["w_time"])
        return rec

    @property
    def window_speed(self) -> float:
        """Reward per second of the last full window (0 before the first)."""
        return float(self.rows[-1]["reward_per_s_window"]) if self.rows else 0.0

    def write_csv(self, path: Path) -> None:
        with AtomicFile(path) as tmp, open(tmp, "w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=CURVE_COLUMNS)
            writer.writeheader()
            for row in self.rows:
                writer.writerow(row)


def read_curve(path: Path) -> list[dict]:
    with open(path, newline="") as fh:
        return [renamed({k: float(v) for k, v in row.items()}) for row in csv.DictReader(fh)]


def plot_curve(rows: list[dict], path: Path, title: str, *, window_steps: int, reward_unit: str = "mm") -> bool:
    """PNG of the reward per second against robot time (and steps on a second axis). False when
    matplotlib is missing or there is nothing to plot."""
    if not rows:
        return False
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    minutes = [r["robot_time_s"] / 60.0 for r in rows]
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(minutes, [r["reward_per_s_window"] for r in rows], lw=1, alpha=0.6, label=f"window of {window_steps} steps")
    ax.plot(minutes, [r["reward_per_s_total"] for r in rows], lw=2, label="since start")
    ax.set_xlabel("robot time (min)")
    ax.set_ylabel(f"training reward per second ({reward_unit}/s)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    top = ax.secondary_xaxis("top", functions=(lambda m: m, lambda m: m))
    top.set_xticks(minutes[:: max(1, len(minutes) // 5)])
    top.set_xticklabels([str(int(r["step"])) for r in rows[:: max(1, len(rows) // 5)]])
    top.set_xlabel("decision steps")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return True
