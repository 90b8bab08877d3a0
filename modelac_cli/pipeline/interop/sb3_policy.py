"""SB3 baselines on the policy side: the settings each method trains with, and a stored SB3 model
acting in modelac's decision loop (evaluate, collect --policy, experiment).

A snapshot written by `train --method ppo|dqn|a2c` holds, besides the representation and the
transition counts of its experience, a group `sb3`: `zip` (uint8, the bytes of SB3's own
`model.save` file, also kept as sb3_model.zip in the run folder), `@algo`, `@sb3_version`,
`@greedy_default` (1 for dqn), `@settings` (JSON of the keyword arguments below).

Acting: the action distribution is read from the network (PPO and A2C: the categorical
probabilities; DQN: the Q-values) and the draw is made with modelac's `rng`, so a trial's seed
fixes it. Greedy takes the argmax; stochastic samples the probabilities (DQN: epsilon-greedy with
its final exploration rate). The held-pose rule masks the pose the robot already holds exactly as
for the paper's methods (DESIGN 7), so every method is evaluated by the same rules.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from modelac_cli.backends.base import StepResult
from modelac_cli.errors import InputError

SB3_METHODS = ("ppo", "dqn", "a2c")

NET_ARCH = [64, 64]
"""Hidden layers of every SB3 network: SB3's MlpPolicy default, ample for 12 inputs and 8 actions."""


def sb3_settings(method: str, gamma: float) -> dict:
    """Keyword arguments of the SB3 constructor for a budget of ~10,000-20,000 decision steps
    (15 minutes of crawler robot time). Why each differs from SB3's default: docs/decisions-sb3.md."""
    if method == "ppo":
        return {"n_steps": 256, "batch_size": 64, "n_epochs": 10, "learning_rate": 3e-4, "gamma": gamma,
                "gae_lambda": 0.95, "clip_range": 0.2, "ent_coef": 0.01, "policy_kwargs": {"net_arch": NET_ARCH}}
    if method == "a2c":
        return {"n_steps": 8, "learning_rate": 7e-4, "gamma": gamma, "gae_lambda": 1.0, "ent_coef": 0.01,
                "policy_kwargs": {"net_arch": NET_ARCH}}
    if method == "dqn":
        return {"learning_rate": 5e-4, "buffer_size": 20_000, "learning_starts": 500, "batch_size": 64, "gamma": gamma,
                "train_freq": 1, "gradient_steps": 1, "target_update_interval": 500, "exploration_initial_eps": 1.0,
                "exploration_final_eps": 0.05, "policy_kwargs": {"net_arch": NET_ARCH}}
    raise InputError(f"unknown SB3 method {method!r}: use {', '.join(SB3_METHODS)}")


DQN_EXPLORATION_FRACTION = 0.25
"""DQN's epsilon falls from 1 to its final value over this fraction of the run's budget (robot
time when --minutes is given, else steps)."""

NORMALIZE_REWARD = True
"""Train PPO, A2C and DQN on rewards scaled by a running estimate of the return's spread
(SB3's VecNormalize, observations untouched); the log keeps the raw rewards."""


def in_checkout() -> bool:
    """True when modelac runs from a source checkout (its Makefile and pyproject.toml beside the
    package), False from an installed wheel."""
    root = Path(__file__).resolve().parents[3]
    return (root / "Makefile").is_file() and (root / "pyproject.toml").is_file()


def baselines_hint() -> str:
    """How to get the baselines extra where modelac runs: make in a checkout, pip for a wheel."""
    if in_checkout():
        return "run `make baselines` (pip install -e '.[baselines]')"
    return "pip install 'modelac[baselines]'"


def import_sb3():
    """stable_baselines3 and torch (one thread: the machines are small and shared), or one clear line."""
    try:
        import stable_baselines3
        import torch
    except ImportError:
        raise InputError(f"the SB3 baselines need the baselines extra: {baselines_hint()}") from None
    torch.set_num_threads(1)
    return stable_baselines3


def algo_class(method: str):
    sb3 = import_sb3()
    return {"ppo": sb3.PPO, "dqn": sb3.DQN, "a2c": sb3.A2C}[method]


def model_bytes(model) -> np.ndarray:
    """SB3's save file as a uint8 array (the callable DQN schedule is left out: it is rebuilt)."""
    buf = io.BytesIO()
    model.save(buf, exclude=["exploration_schedule"])
    return np.frombuffer(buf.getvalue(), dtype=np.uint8).copy()


def sb3_group(model, method: str, settings: dict) -> dict:
    return {"zip": model_bytes(model), "algo": method, "sb3_version": import_sb3().__version__,
            "greedy_default": int(method == "dqn"), "settings": json.dumps(settings)}


def load_model(snap):
    group = snap.groups["sb3"]
    method = str(group.get("algo", ""))
    if method not in SB3_METHODS:
        raise InputError(f"{snap.path}: sb3 group names algorithm {method!r}")
    try:
        return algo_class(method).load(io.BytesIO(np.asarray(group["zip"], dtype=np.uint8).tobytes()), device="cpu"), method
    except InputError:
        raise
    except Exception as exc:
        raise InputError(f"{snap.path}: the stored SB3 model cannot be loaded ({exc})") from None


class SB3Controller:
    """A stored SB3 model acting on raw observations (see the module docstring); `held` (a
    controllers.HeldPose, or None to offer every pose) masks the pose the robot holds."""

    def __init__(self, model, method: str, rng: np.random.Generator, *, greedy: bool, held=None):
        self.model, self.method, self.rng, self.greedy, self.held = model, method, rng, greedy, held
        self.epsilon = float(getattr(model, "exploration_final_eps", 0.0))

    def scores(self, obs: np.ndarray) -> np.ndarray:
        """(A,) action probabilities (ppo, a2c) or Q-values (dqn) at this observation."""
        import torch

        with torch.no_grad():
            obs_t = self.model.policy.obs_to_tensor(np.asarray(obs, dtype=np.float64))[0]
            if self.method == "dqn":
                return self.model.policy.q_net(obs_t)[0].cpu().numpy().astype(np.float64)
            return self.model.policy.get_distribution(obs_t).distribution.probs[0].cpu().numpy().astype(np.float64)

    def act(self, obs: np.ndarray, step: int) -> int:
        scores = self.scores(obs)
        allowed = None if self.held is None else self.held.allowed(obs)
        ok = np.ones(len(scores), dtype=bool) if allowed is None else allowed
        if self.method == "dqn":
            if not self.greedy and self.rng.random() < self.epsilon:
                return int(self.rng.choice(np.flatnonzero(ok)))
            return int(np.flatnonzero(ok)[np.argmax(scores[ok])])
        p = np.where(ok, scores, 0.0)
        if p.sum() <= 0:
            p = ok.astype(np.float64)
        p = p / p.sum()
        if self.greedy:
            return int(np.argmax(p))
        return int(self.rng.choice(len(p), p=p))

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        pass


def make_sb3_controller(snap, rng: np.random.Generator, greedy: bool | None, held):
    """(controller, greedy used) for a snapshot holding an `sb3` group."""
    model, method = load_model(snap)
    use_greedy = bool(int(snap.groups["sb3"].get("greedy_default", 0))) if greedy is None else greedy
    return SB3Controller(model, method, rng, greedy=use_greedy, held=held), use_greedy
