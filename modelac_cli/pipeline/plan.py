"""`modelac plan`: value iteration in a stored model, and actor parameters that start `train`
from the plan (DESIGN 1, "Planning an initial policy")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelac_cli import checks
from modelac_cli.core import UNTRIED_RULES, greedy_policy, theta_from_q, value_iteration
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.store.outputs import check_outputs


@dataclass(frozen=True)
class PlanConfig:
    """Resolved settings of one `plan` run; stored in the snapshot."""

    model: str = "model.h5"
    """Snapshot holding the representation and model to plan in."""
    out: str = "plan.h5"
    """Snapshot to write: the input plus V*, Q*, and actor parameters."""
    gamma: float = 0.9
    """Discount per decision step."""
    temperature: float = 1.0
    """Softmax temperature of the actor parameters written for `train`."""
    greedy_prob: float = 0.7
    """Probability the written actor gives the planned action in each state with data."""
    untried: str | None = None
    """Override the model's rule for untried pairs (optimistic, self-loop, prior)."""
    force: bool = False
    """Replace an existing output file instead of refusing it (docs/guide/outputs.md)."""


def model_speed(model, pi: np.ndarray) -> float:
    """Forward speed (reward units per second) the model predicts for policy pi (S, A) in the long
    run: mean reward per step over mean duration per step under the stationary distribution of the
    states the policy reaches from the visited states."""
    P = model.P
    S = pi.shape[0]
    P_pi = np.einsum("sa,sat->st", pi, P)
    R = model.expected_reward()
    D = model.mean_duration()
    tried = model.visits() > 0
    D = np.where(tried, D, D[tried].mean() if tried.any() else 1.0)  # untried pairs: the mean step
    # power iteration from the empirical visit distribution
    visits = model.visits().sum(axis=1).astype(np.float64)
    d = visits / visits.sum() if visits.sum() > 0 else np.full(S, 1.0 / S)
    for _ in range(2000):
        d_next = d @ P_pi
        if np.abs(d_next - d).max() < 1e-12:
            break
        d = 0.5 * (d + d_next)  # lazy chain: converges on periodic chains too
    r = float(d @ (pi * R).sum(axis=1))
    t = float(d @ (pi * D).sum(axis=1))
    return r / t if t > 0 else 0.0


def check_config(config: PlanConfig) -> None:
    checks.number("--gamma", config.gamma, low=0, below=1)
    checks.number("--temperature", config.temperature, above=0)
    checks.number("--greedy-prob", config.greedy_prob, above=0, below=1)
    if config.untried is not None:
        checks.choice("--untried", config.untried, UNTRIED_RULES)


def plan(config: PlanConfig, *, command_line: str = "") -> dict:
    """Value iteration in the snapshot's model, on its states: the points, or for a snapshot of
    train --prev-pose(-bias) the points times the previous pose (evaluate follows such a plan)."""
    check_config(config)
    out = check_outputs({"--out": config.out}, force=config.force, inputs=(config.model,))["--out"]
    snap = snapshots.read(config.model)
    spec = snapshots.robot_of(snap)
    if config.greedy_prob < 1.0 / snap.n_actions:
        raise InputError(f"--greedy-prob must be at least 1/{snap.n_actions} (uniform over the {snap.n_actions} poses), got {config.greedy_prob:g}")
    model = snapshots.load_model(snap, untried=config.untried)
    V, Q = value_iteration(model, config.gamma)
    greedy = greedy_policy(Q)
    theta = theta_from_q(Q, config.temperature, greedy_prob=config.greedy_prob)
    groups = {
        "representation": snap.groups["representation"],
        "model": snapshots.model_group(model),
        "policy": {"theta": theta, "temperature": config.temperature, "source": "plan", "greedy_default": 1},
        "values": {"V": V, "Q": Q, "greedy": greedy.astype(np.int64), "gamma": config.gamma},
    }
    snapshots.save(
        out,
        stage="plan",
        spec=spec,
        config=config,
        seed=-1,
        command_line=command_line,
        inputs=[snapshots.input_record(config.model)],
        groups=groups,
    )
    pi = np.zeros_like(Q)
    pi[np.arange(len(greedy)), greedy] = 1.0
    return {
        "out": str(out),
        "n_states": int(Q.shape[0]),
        "greedy_actions": greedy.tolist(),
        "V_mean": float(V.mean()),
        "V_max": float(V.max()),
        "model_speed_mm_s": model_speed(model, pi),
    }
