"""Several policies improved at once from shared experience (the paper's remedy for local optima).

The paper (its part 5) proposes "holding several policies and improving them concurrently using
techniques such as importance sampling". `ModelACPopulation` holds K `ModelAC` policies over one
shared `TransitionModel`:

  * behaviour: the policies take turns on the robot, `segment_steps` decision steps each;
  * every step updates the shared model once, then every policy k: its own critic V_k by DP in
    the shared model (the model is what lets K critics learn from one stream of experience), its
    TD error, and its actor with the importance ratio rho_k = min(1, pi_k(a|s) / pi_b(a|s)) of the
    behaviour policy b (rho = 1 for b itself; see `ModelAC.learn`);
  * each policy is scored by its reward per second over its own segments (an average of its
    last two: new = (old + latest) / 2);
  * the best-scored policy is the one kept: `act` samples the behaviour policy, while
    `greedy_action`, `policy`, `actor` and `V` are the best one's (what a snapshot stores);
  * with `cull_after_s`, at the end of the first segment that finishes past that much robot time
    the best-scored policy is chosen for good: from then on it alone acts and learns, and it is
    the one kept whatever the others scored (a selection among independent starts, the rest of
    the budget spent on the winner).

With share 'own' the policies share only the model: policy k learns from its own segments alone
(no importance-weighted updates from the others' steps; its traces are cleared and its critic
recomputed when its turn starts), so the K policies stay independent searches that differ by
their start and their experience, and the shared model still gives each critic every step.

Policies start from theta plus a fixed perturbation (policy k >= 1: N(0, init_noise^2) drawn from
a generator seeded by k), so that they differ: identical policies would receive identical
updates.  K = 1 is plain `ModelAC` (the lab does not wrap it). The population is a composite of
core's factory: `ModelACPopulation.build(member, ...)` gets the function that makes one learner.
"""

from __future__ import annotations

import numpy as np

from modelac_cli.core.learners import ModelAC, check_step, state_text
from modelac_cli.lab.learners.members import Members, members_from_state, members_state
SHARES = ("is", "own")
"""What the policies learn from (lab/population.py spells them for --help; tests/cli/test_conventions.py)."""

_OWN = ("policies", "segment_steps", "init_noise", "share", "behaviour", "seg_steps", "seg_reward", "seg_time", "steps",
        "cull_after_s", "robot_time", "culled")


class ModelACPopulation(Members):
    """K model-based actor-critics sharing one model; the best one is kept (module docstring)."""

    method = "modelac"

    @classmethod
    def build(cls, member, **options) -> "ModelACPopulation":
        """The population of `member()`s (core's make_learner composite); options: __init__'s."""
        return cls(member, **options)

    def __init__(self, member, *, policies=4, segment_steps=300, init_noise=1.0, share="is", cull_after_s=0.0):
        """member(**overrides): one ModelAC of the run's settings (core's make_learner), with a
        shared `model=` or another `theta=`."""
        if int(policies) < 2:
            raise ValueError(f"a population needs at least 2 policies, got {policies}")
        if int(segment_steps) < 1:
            raise ValueError(f"segment_steps must be >= 1, got {segment_steps}")
        if not init_noise >= 0.0:
            raise ValueError(f"init_noise must be >= 0, got {init_noise}")
        if share not in SHARES:
            raise ValueError(f"share must be one of {SHARES}, got {share!r}")
        if not cull_after_s >= 0.0:
            raise ValueError(f"cull_after_s must be >= 0, got {cull_after_s}")
        self.policies, self.segment_steps, self.init_noise = int(policies), int(segment_steps), float(init_noise)
        self.share = share
        first = member()
        if not isinstance(first, ModelAC):
            raise ValueError("several policies (policies > 1) are for method 'modelac'")
        self.model = first.model
        self.members = [first]
        for k in range(1, self.policies):
            noise = np.random.default_rng(k).normal(0.0, self.init_noise, size=first.actor.theta.shape)
            self.members.append(member(theta=first.actor.theta + noise, model=self.model))
        self.behaviour = 0
        self.seg_steps, self.seg_reward, self.seg_time = 0, 0.0, 0.0
        self.scores = np.zeros(self.policies)  # reward per second of own segments, where `scored`
        self.scored = np.zeros(self.policies, dtype=bool)
        self.steps = 0
        self.cull_after_s, self.robot_time = float(cull_after_s), 0.0
        self.culled = -1  # the policy chosen for good, -1 while none

    def best(self) -> ModelAC:
        """The policy chosen for good, else the one with the highest score (the first one before
        any was scored)."""
        if self.culled >= 0:
            return self.members[self.culled]
        if not self.scored.any():
            return self.members[0]
        return self.members[int(np.where(self.scored, self.scores, -np.inf).argmax())]

    @property
    def actor(self):
        return self.best().actor

    @property
    def V(self):
        return self.best().V

    def act(self, s: int, rng, allowed=None) -> int:
        return self.members[self.behaviour].act(s, rng, allowed)

    def set_temperature(self, tau: float) -> None:
        for member in self.members:
            member.set_temperature(tau)

    def greedy_action(self, s: int) -> int:
        return self.best().greedy_action(s)

    def policy(self):
        return self.best().policy()

    def update(self, s, a, r, s2, duration, allowed=None) -> dict:
        check_step(self.n_states, self.n_actions, s, a, s2)
        self.model.update(s, a, s2, r, duration)
        for member in self.members:
            member.record_speed(s, a, r, duration)
        p_behaviour = self.members[self.behaviour].actor.row(s, allowed)[a]
        info = {}
        for k, member in enumerate(self.members):
            if k != self.behaviour and self.share == "own":
                continue
            rho = 1.0 if k == self.behaviour else min(1.0, member.actor.row(s, allowed)[a] / p_behaviour)
            out = member.learn(s, a, r, s2, duration, allowed, rho)
            if k == self.behaviour:
                info = out
        self.steps += 1
        self.robot_time += float(duration)
        self.seg_steps += 1
        self.seg_reward += float(r)
        self.seg_time += float(duration)
        if self.seg_steps >= self.segment_steps:
            self._end_segment()
        return {**info, "behaviour": self.behaviour}

    def _end_segment(self) -> None:
        rate = self.seg_reward / self.seg_time if self.seg_time > 0 else 0.0
        b = self.behaviour
        self.scores[b] = 0.5 * (self.scores[b] + rate) if self.scored[b] else rate
        self.scored[b] = True
        self.seg_steps, self.seg_reward, self.seg_time = 0, 0.0, 0.0
        if self.culled >= 0:
            return
        if self.cull_after_s and self.robot_time >= self.cull_after_s:
            self.culled = self.members.index(self.best())
            self.behaviour = self.culled
        else:
            self.behaviour = (self.behaviour + 1) % self.policies
        if self.behaviour == b:
            return
        if self.share == "own":
            self.members[b].end_episode()
            nxt = self.members[self.behaviour]
            nxt.V, _ = nxt.evaluate()

    def end_episode(self) -> None:
        for member in self.members:
            member.end_episode()

    def state_dict(self) -> dict:
        d = {"method": self.method, "n_states": self.n_states, "n_actions": self.n_actions}
        d.update({k: getattr(self, k) for k in _OWN})
        d["scores"], d["scored"] = self.scores.copy(), self.scored.copy()
        d.update(members_state(self.model, self.members, "p"))
        return d

    @classmethod
    def from_state_dict(cls, d, member):
        """The population `state_dict` wrote; member(d_k) rebuilds one policy (core's
        learner_from_state_dict)."""
        K = int(d["policies"])
        self = cls.__new__(cls)
        self.policies, self.segment_steps, self.init_noise = K, int(d["segment_steps"]), float(d["init_noise"])
        self.share = state_text(d["share"]) if "share" in d else "is"
        self.model, self.members = members_from_state(d, member, K, "p")
        self.behaviour, self.seg_steps = int(d["behaviour"]), int(d["seg_steps"])
        self.seg_reward, self.seg_time = float(d["seg_reward"]), float(d["seg_time"])
        self.scores = np.array(d["scores"], dtype=np.float64)
        self.scored = np.array(d["scored"], dtype=bool)
        self.steps = int(d["steps"])
        self.cull_after_s, self.robot_time = float(d.get("cull_after_s", 0.0)), float(d.get("robot_time", 0.0))
        self.culled = int(d.get("culled", -1))
        return self
