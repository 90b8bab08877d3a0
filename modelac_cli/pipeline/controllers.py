"""Every controller the decision loop (`rollout`, train's loop, offline replay) drives: a learner
or a stored policy behind a representation, and the fixed behaviour policies of `collect`
(uniform random poses, an open-loop cycle). Each has act(obs, step) -> pose index and
observe(obs, action, result)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from modelac_cli.backends.base import StepResult
from modelac_cli.backends.spec import RobotSpec
from modelac_cli.core import SoftmaxActor
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.representation import Representation
from modelac_cli.store.snapshot import Snapshot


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


class PrevPose:
    """The pose commanded last, as part of the state (train --prev-pose).

    The learner's state is s * (A + 1) + p: s the representation's state of the observation, p the
    pose commanded at the step before in this episode, or A at an episode's first step. A policy on
    these states can follow a cycle of poses whatever the observation, and tell apart postures the
    robot passes through mid-motion going different ways
    (docs/lab/notebook.md#27-the-heading-the-toss-and-the-pose-before)."""

    def __init__(self, n_actions: int):
        self.n_actions = int(n_actions)
        self.last = self.n_actions

    @staticmethod
    def n_states(n_points: int, n_actions: int) -> int:
        return int(n_points) * (int(n_actions) + 1)

    def state(self, s: int, last: int | None = None) -> int:
        """The learner's state of representation state s after pose `last` (default: the one remembered)."""
        return s * (self.n_actions + 1) + (self.last if last is None else int(last))

    def forget(self) -> None:
        """An episode begins: no pose commanded yet."""
        self.last = self.n_actions


def learner_states(rep: Representation, n_actions: int) -> int:
    """How many states a learner on `rep` has: its points, times (A + 1) with the previous pose."""
    n = rep.quantizer.n_states
    return PrevPose.n_states(n, n_actions) if rep.prev_pose else n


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
        self.prev = PrevPose(learner.n_actions) if rep.prev_pose else None
        grow = learner.grow if self.prev is None else (lambda n: learner.grow(PrevPose.n_states(n, learner.n_actions)))
        self.states = StateCache(rep, grow=not freeze_states, on_new_state=grow)

    @property
    def rep(self) -> Representation:
        return self.states.rep

    def allowed(self, obs: np.ndarray):
        return None if self.held is None else self.held.allowed(obs)

    def state(self, obs: np.ndarray) -> int:
        """The learner's state of an observation (with --prev-pose, after the pose remembered)."""
        s = self.states.state(obs)
        return s if self.prev is None else self.prev.state(s)

    def act(self, obs: np.ndarray, step: int) -> int:
        return int(self.learner.act(self.state(obs), self.rng, self.allowed(obs)))

    def learn(self, obs: np.ndarray, action: int, reward: float, next_obs: np.ndarray, duration_s: float) -> None:
        s = self.state(obs)
        s2 = self.states.state(next_obs)
        if self.prev is not None:
            s2 = self.prev.state(s2, action)
            self.prev.last = int(action)
        self.learner.update(s, int(action), float(reward), s2, float(duration_s), self.allowed(obs))

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        self.learn(obs, action, result.reward, result.obs, result.duration_s)

    def end_episode(self) -> None:
        """The episode ended: clear the learner's traces; the next step belongs to episode + 1."""
        self.learner.end_episode()
        if self.prev is not None:
            self.prev.forget()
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
        self.prev = PrevPose(theta.shape[1]) if rep.prev_pose else None

    def act(self, obs: np.ndarray, step: int) -> int:
        s = self.states.state(obs)
        if self.prev is not None:
            s = self.prev.state(s)
        allowed = None if self.held is None else self.held.allowed(obs)
        if self.greedy:
            return self.actor.greedy(s, allowed)
        return self.actor.sample(s, self.rng, allowed)

    def observe(self, obs: np.ndarray, action: int, result: StepResult) -> None:
        if self.prev is not None:
            self.prev.last = int(action)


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
        snap = snapshots.read(spec)
        if snap.n_actions != n_actions:
            raise InputError(f"{spec}: snapshot has {snap.n_actions} actions, the robot's pose set {n_actions}")
        return make_snapshot_policy(snap, rng, None, robot or snapshots.robot_of(snap))[0]
    raise InputError(f"unknown policy {spec!r}: use random, cycle:I,J,K,... or a snapshot file")


def policy_of(snap: Snapshot, greedy: bool | None) -> tuple[np.ndarray | None, float, bool]:
    if "sb3" in snap.groups:  # an SB3 model (train --method ppo|dqn|a2c): no theta
        return None, 1.0, bool(int(snap.groups["sb3"].get("greedy_default", 0))) if greedy is None else greedy
    if "policy" not in snap.groups:
        raise InputError(f"{snap.path}: snapshot has no policy (stage {snap.attrs.get('stage')}); run plan or train first")
    pol = snap.groups["policy"]
    use_greedy = bool(int(pol.get("greedy_default", 0))) if greedy is None else greedy
    return pol["theta"], float(pol.get("temperature", 1.0)), use_greedy


def make_snapshot_policy(snap: Snapshot, rng: np.random.Generator, greedy: bool | None, spec: RobotSpec, held_pose: str = "exclude"):
    if "sb3" in snap.groups:
        from modelac_cli.pipeline.interop.sb3_policy import make_sb3_controller

        return make_sb3_controller(snap, rng, greedy, HeldPose.of(spec, held_pose))
    theta, tau, use_greedy = policy_of(snap, greedy)
    held = HeldPose.of(spec, held_pose)
    return PolicyController(theta, tau, snapshots.load_representation(snap), rng, greedy=use_greedy, held=held), use_greedy
