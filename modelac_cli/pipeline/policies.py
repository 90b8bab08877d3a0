"""Fixed behaviour policies for `collect`: uniform random poses, or an open-loop cycle of poses."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from modelac_cli.backends.base import StepResult
from modelac_cli.errors import InputError


class RandomPolicy:
    """Uniform over the A poses, drawn from `rng`."""

    def __init__(self, n_actions: int, rng: np.random.Generator):
        self.n_actions = n_actions
        self.rng = rng

    def act(self, obs: np.ndarray, step: int) -> int:
        return int(self.rng.integers(self.n_actions))

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        pass


class CyclePolicy:
    """Repeat a fixed sequence of pose indices: an open-loop gait."""

    def __init__(self, sequence: list[int]):
        self.sequence = sequence

    def act(self, obs: np.ndarray, step: int) -> int:
        return self.sequence[step % len(self.sequence)]

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        pass


def parse_cycle(text: str, n_actions: int) -> list[int]:
    """'3,0,5' -> [3, 0, 5], each index checked against the pose set."""
    try:
        sequence = [int(part) for part in text.split(",") if part.strip() != ""]
    except ValueError:
        raise InputError(f"cycle policy {text!r}: give pose indices like cycle:4,0,5,1") from None
    if not sequence:
        raise InputError("cycle policy is empty: give pose indices like cycle:4,0,5,1")
    bad = [i for i in sequence if not 0 <= i < n_actions]
    if bad:
        raise InputError(f"cycle policy: pose index {bad[0]} out of range 0..{n_actions - 1}")
    return sequence


def make_policy(spec: str, n_actions: int, rng: np.random.Generator, robot=None):
    """Build a behaviour policy from its command-line form: `random`, `cycle:I,J,K,...` or a
    snapshot file holding a policy (from plan or train)."""
    if spec == "random":
        return RandomPolicy(n_actions, rng)
    if spec.startswith("cycle:"):
        return CyclePolicy(parse_cycle(spec[len("cycle:"):], n_actions))
    if spec.endswith(".h5") or Path(spec).is_file():
        from modelac_cli.pipeline import snapshots
        from modelac_cli.pipeline.evaluate import make_snapshot_policy

        snap = snapshots.read(spec)
        if snap.n_actions != n_actions:
            raise InputError(f"{spec}: snapshot has {snap.n_actions} actions, the robot's pose set {n_actions}")
        return make_snapshot_policy(snap, rng, None, robot or snapshots.robot_of(snap))[0]
    raise InputError(f"unknown policy {spec!r}: use random, cycle:I,J,K,... or a snapshot file")
