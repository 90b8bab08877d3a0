"""Controllers that put a representation in front of a learner or a stored policy, so the
decision loop (`rollout`), offline replay and evaluation all drive them the same way."""

from __future__ import annotations

import numpy as np

from modelac_cli.backends.base import StepResult
from modelac_cli.core import SoftmaxActor
from modelac_cli.pipeline.representation import Representation


class StateCache:
    """Quantise raw observations, growing the representation (and the learner) when allowed.
    The last observation's state is cached: the loop asks for the same one twice per step."""

    def __init__(self, rep: Representation, *, grow: bool, on_new_state=None):
        self.rep = rep
        self.grow = grow
        self.on_new_state = on_new_state
        self._last_obs = None
        self._last_state = -1

    def state(self, obs: np.ndarray) -> int:
        if self._last_obs is not None and np.array_equal(obs, self._last_obs):
            return self._last_state
        s, created = self.rep.state(obs, grow=self.grow)
        if created and self.on_new_state is not None:
            self.on_new_state(self.rep.quantizer.n_states)
        self._last_obs, self._last_state = np.array(obs, copy=True), s
        return s


HELD_POSE_RULES = ("exclude", "allow")


class HeldPose:
    """Which poses an observation offers as actions (DESIGN 7: commanding the pose the robot
    already holds is a no-op that makes standing still cheap). With rule "exclude", a pose whose
    every joint target lies within `tolerance_rad` of the current joint angles is not offered:
    actions are moves to *other* poses, as in the paper and StateNet. "allow" offers all."""

    def __init__(self, targets_q: np.ndarray, tolerance_rad: float, rule: str = "exclude"):
        if rule not in HELD_POSE_RULES:
            raise ValueError(f"held-pose rule must be one of {HELD_POSE_RULES}, got {rule!r}")
        self.targets_q = np.asarray(targets_q, dtype=np.float64)
        self.tolerance = float(tolerance_rad)
        self.rule = rule

    @classmethod
    def of(cls, spec, rule: str = "exclude") -> "HeldPose":
        return cls(spec.u_to_angle(spec.poses.targets_u), spec.step.tolerance_rad, rule)

    def allowed(self, obs: np.ndarray) -> np.ndarray | None:
        """(A,) bool, or None when every action is offered."""
        if self.rule == "allow":
            return None
        q = obs[: self.targets_q.shape[1]]
        held = np.all(np.abs(self.targets_q - q) <= self.tolerance, axis=1)
        return None if not held.any() else ~held


class LearningController:
    """A learner acting and learning on quantised observations (used by train and replay).

    Per step (the order of DESIGN 1): s_t = state(obs_t); a_t = learner.act(s_t, rng);
    execute; s_t+1 = state(obs_t+1) (may create a state; learner grows first); learner.update.
    """

    def __init__(self, learner, rep: Representation, rng: np.random.Generator, *, freeze_states: bool, held: HeldPose | None = None,
                 episode: int = 0):
        self.learner = learner
        self.episode = episode
        self.rng = rng
        self.held = held
        self.states = StateCache(rep, grow=not freeze_states, on_new_state=learner.grow)

    @property
    def rep(self) -> Representation:
        return self.states.rep

    def allowed(self, obs: np.ndarray):
        return None if self.held is None else self.held.allowed(obs)

    def act(self, obs: np.ndarray, step: int) -> int:
        return int(self.learner.act(self.states.state(obs), self.rng, self.allowed(obs)))

    def learn(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, duration_s: float) -> None:
        s = self.states.state(obs)
        s2 = self.states.state(next_obs)
        self.learner.update(s, int(action), float(reward), s2, float(duration_s), self.allowed(obs))

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        self.learn(obs, action, result.reward, result.obs, result.duration_s)

    def end_episode(self) -> None:
        """The episode ended: clear the learner's traces; the next step belongs to episode + 1."""
        self.learner.end_episode()
        self.episode += 1


class PolicyController:
    """A stored policy on a frozen representation: greedy argmax of theta, or a sample of
    softmax(theta / temperature) drawn from rng."""

    def __init__(self, theta: np.ndarray, temperature: float, rep: Representation, rng: np.random.Generator, *, greedy: bool, held: HeldPose | None = None):
        self.actor = SoftmaxActor(theta.shape[0], theta.shape[1], tau=temperature, theta=theta)
        self.rng = rng
        self.greedy = greedy
        self.held = held
        self.states = StateCache(rep, grow=False)

    def act(self, obs: np.ndarray, step: int) -> int:
        s = self.states.state(obs)
        allowed = None if self.held is None else self.held.allowed(obs)
        if self.greedy:
            return self.actor.greedy(s, allowed)
        return self.actor.sample(s, self.rng, allowed)

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        pass
