"""The three learners behind one step interface (the paper's 3.3 and its baselines).

Every learner has
    act(s, rng, allowed=None) -> a        behaviour action in state s (among `allowed`, an
                                          (A,) bool mask of the actions this observation offers)
    update(s, a, r, s2, duration, allowed=None) -> dict
                                          after executing a in s: reward r (reward unit),
                                          next state s2, step duration (s); `allowed` as at act
    greedy_action(s) -> a                 action of the learned policy for evaluation
    policy() -> (S, A)                    the learned policy as probabilities
    grow(n_states)                        append states (quantiser created points); no renumbering
    end_episode()                         clear eligibility traces at an episode boundary
    state_dict() / from_state_dict(d)     plain numpy arrays and scalars (plus the strings
                                          'method' and 'untried'); restoring continues a run
                                          bit-identically, traces and V included.
so the pipeline's loop and offline replay treat them alike.  `make_learner(method, ...)` and
`learner_from_state_dict(d)` dispatch on the method name: 'modelac', 'ac', 'rnd-dp'.

All three keep a `TransitionModel` (so any run can be snapshotted and planned from).  Pass
`model=` to start from a fitted one (its untried rule then applies; the untried keywords are
ignored) and `theta=` to start the actor from a plan (`actor.theta_from_q`).

Extensions. A learner takes `extensions=`, a sequence of objects that change its step at named
points; the core defines the points and has no extension of its own (the research variants of
modelac_cli/lab provide them). Each extension has `fresh()`, a copy without history (every
learner gets its own, each of several sharing one model too), and any of these hooks; the
learner calls the ones an extension has, in the order the extensions were given:
    bind(learner)                       once the learner is built (may refuse it: ValueError)
    actor_options() -> dict             keywords of the actor's construction (SoftmaxActor,
                                        PrevPoseBiasActor)
    discount(duration) -> float         the step's discount in place of gamma (at most one)
    critic_gamma(learner) -> gamma      the critic's discount, a number or (S, A) (at most one)
    act(learner, s, rng, allowed) -> a or None
                                        the action in place of the actor's sample (None: no say)
    skip(learner, s, r, duration) -> bool
                                        after the model counted the step: True when the actor
                                        and V learn nothing from it (at most one)
    td_reward(r, duration) -> float     the reward the TD error uses (r as the learner sees it;
                                        called once per learned step, in the TD error's order)
    reward_offset(learner) -> (S, A) or None
                                        added to the model's expected rewards in the critic
    scale(delta) -> sigma               the actor steps on delta / sigma (at most one; else 1)
    actor_delta(learner, s, a, delta, sigma) -> delta
                                        the TD error the actor steps on
    after_actor_step(learner, s, allowed)
                                        after theta's step, before the traces decay
    after_learn(learner, sigma, gamma)  modelac: after the actor's update (gamma: the critic's
                                        discount of this step)
    grow(n_states)                      the learner grew
    state_dict() -> dict, load(d)       its entries of the learner's state dict, and back
`from_state_dict(d, extensions)` takes `extensions(d)`, the extensions a stored learner ran with
(read from its own entries; the pipeline passes the lab's).
"""

from __future__ import annotations

import numpy as np

from .actor import TRACE_PRUNE, PrevPoseBiasActor, SoftmaxActor
from .critic import DENSE_MAX_STATES, Backup, greedy_policy, iterate_policy, solve_policy, value_iteration
from .model import TransitionModel

_MODEL_KEYS = ("model_s", "model_a", "model_s2", "model_n", "model_rsum", "model_dsum")


def state_text(x) -> str:
    """A string from a state dict value (str, bytes or a 0-d array, as a file may give back)."""
    x = x.item() if isinstance(x, np.ndarray) else x
    return x.decode() if isinstance(x, bytes) else str(x)


def model_state(model):
    d = dict(zip(_MODEL_KEYS, model.to_coo()))
    d.update(untried=model.untried, prior_count=model.prior_count,
             optimistic_reward=np.nan if model.optimistic_reward is None else model.optimistic_reward)
    return d


def model_from_state(d):
    opt = float(d["optimistic_reward"])
    return TransitionModel.from_coo(
        int(d["n_states"]), int(d["n_actions"]), *(d[k] for k in _MODEL_KEYS),
        untried=state_text(d["untried"]), prior_count=float(d["prior_count"]),
        optimistic_reward=None if np.isnan(opt) else opt)


def _given_or_new_model(model, n_states, n_actions, untried, optimistic_reward, prior_count):
    if model is None:
        return TransitionModel(n_states, n_actions, untried=untried,
                               optimistic_reward=optimistic_reward, prior_count=prior_count)
    if (model.n_states, model.n_actions) != (n_states, n_actions):
        raise ValueError(f"model is {model.n_states}x{model.n_actions}, learner {n_states}x{n_actions}")
    return model


def check_step(S, A, s, a, s2):
    if not (0 <= s < S and 0 <= s2 < S):
        raise IndexError(f"state index out of range [0, {S}); call grow() first")
    if not 0 <= a < A:
        raise IndexError(f"action {a} out of range [0, {A})")


HOOKS = ("bind", "actor_options", "discount", "critic_gamma", "act", "skip", "td_reward", "reward_offset", "scale",
         "actor_delta", "after_actor_step", "after_learn", "grow", "state_dict", "load")
"""The points where a learner calls its extensions (the module docstring)."""
SINGLE_HOOKS = ("discount", "critic_gamma", "skip", "scale")
"""The hooks at most one extension of a learner may have."""


class _ModelLearner:
    """What every learner has: a transition model (sizes come from it), the discount, a step
    count, its extensions, and the check that a state dict is its own (not a public base class)."""

    method = ""

    def __init__(self, n_states, n_actions, *, gamma, untried, optimistic_reward, prior_count, model=None,
                 extensions=()):
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma}")
        self.gamma = float(gamma)
        self.model = _given_or_new_model(model, n_states, n_actions, untried, optimistic_reward,
                                         prior_count)
        self.steps = 0
        self.extensions = [extension.fresh() for extension in extensions]
        self._hooks = {name: [getattr(e, name) for e in self.extensions if hasattr(e, name)] for name in HOOKS}
        for name in SINGLE_HOOKS:
            if len(self._hooks[name]) > 1:
                raise ValueError(f"two extensions set the learner's {name}")

    def _bind_extensions(self) -> None:
        """Each extension's `bind` hook, once the learner is built."""
        for hook in self._hooks["bind"]:
            hook(self)

    def _extension_state(self) -> dict:
        d = {}
        for hook in self._hooks["state_dict"]:
            d.update(hook())
        return d

    def _load_extensions(self, d) -> None:
        for hook in self._hooks["load"]:
            hook(d)

    @property
    def n_states(self) -> int:
        return self.model.n_states

    def discount(self, duration_s: float) -> float:
        """The discount of one step: gamma per decision step, or an extension's (e.g. one per
        second of robot time)."""
        hook = self._hooks["discount"]
        return hook[0](duration_s) if hook else self.gamma

    def critic_gamma(self):
        """The critic's discount: gamma, or an extension's (a number or (S, A) per pair)."""
        hook = self._hooks["critic_gamma"]
        return hook[0](self) if hook else self.gamma

    def pair_durations(self):
        """((S, A) mean step duration of each tried pair, 0 for the others; the mean duration of
        all tried steps, which stands in for the untried pairs; 0.05 s before any step)."""
        d = self.model.mean_duration()
        n = self.model.visits()
        return d, float((d * n).sum() / n.sum()) if n.sum() else 0.05

    def step_durations(self):
        """(S, A) the mean step duration (s) of each pair, the pairs never tried taking the mean
        of all tried steps (`pair_durations`)."""
        d, fallback = self.pair_durations()
        return np.where(d > 0.0, d, fallback)

    @property
    def n_actions(self) -> int:
        return self.model.n_actions

    @classmethod
    def _check_method(cls, d) -> None:
        if state_text(d["method"]) != cls.method:
            raise ValueError(f"state dict is for {d['method']!r}, not {cls.method!r}")


class _PolicyGradientLearner(_ModelLearner):
    """Shared actor bookkeeping for 'modelac' and 'ac' (not a public base class).

    Beyond the paper's actor (off by default, the paper's actor exactly):
      speed_reward D (seconds): time beyond D costs reward. The learner is paid r x D / max(d, D)
          for a step of duration d: a step up to D long its reward, a longer one what D seconds
          at its speed would earn, in the TD error and the critic. The model keeps the raw
          rewards; the learner sums each pair's paid rewards beside it (`speed_sum`, rows
          s * A + a) and the critic pays each pair their mean; the counts a learner starts with
          (a --model's: sums only) enter as `TransitionModel.speed_row_sums`. Paid the raw
          reward, a per-step learner prefers long slow steps (more distance per decision); paid
          this, a long step earns no more than D seconds at its speed, and a short one no more
          than it moves (paid its full speed, short fast steps could outweigh long slow ones
          and a robot walking backward earn a positive mean). With D about the mean step
          (0.05 s on the crawler) the rewards keep their scale, so alpha carries over.
      prev_pose_bias: the actor is a `PrevPoseBiasActor` (states are points x the pose before;
          theta, when given, is the points' table).
      extensions: the hooks of the module docstring, at the points of `ModelAC`'s step order.
    """

    _SCALARS: tuple[str, ...] = ()

    def __init__(self, n_states, n_actions, *, gamma, alpha, lam, tau, trace_prune,
                 untried, optimistic_reward, prior_count, theta=None, model=None,
                 speed_reward=0.0, prev_pose_bias=False, bias_prev=None, extensions=()):
        super().__init__(n_states, n_actions, gamma=gamma, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, model=model,
                         extensions=extensions)
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lam must be in [0, 1], got {lam}")
        if not speed_reward >= 0.0:
            raise ValueError(f"speed_reward must be >= 0, got {speed_reward}")
        self.speed_reward = float(speed_reward)
        self.speed_sum = self.model.speed_row_sums(self.speed_reward) if self.speed_reward else None
        self.alpha, self.lam = float(alpha), float(lam)
        self.trace_prune = float(trace_prune)
        self.prev_pose_bias = bool(prev_pose_bias)
        actor_options = {}
        for hook in self._hooks["actor_options"]:
            actor_options.update(hook())
        if self.prev_pose_bias:  # theta, when given, is the points' table (PrevPoseBiasActor)
            self.actor = PrevPoseBiasActor(n_states, n_actions, tau=tau, point=theta, prev=bias_prev, **actor_options)
        elif bias_prev is not None:
            raise ValueError("bias_prev is the previous-pose bias actor's table (prev_pose_bias)")
        else:
            self.actor = SoftmaxActor(n_states, n_actions, tau=tau, theta=theta, **actor_options)
        self.V = np.zeros(n_states)

    def act(self, s: int, rng, allowed=None) -> int:
        """Sample a_t ~ pi(.|s_t) (one uniform drawn from rng); `allowed` ((A,) bool) restricts
        the softmax to the actions available in this observation. An extension's `act` may choose
        instead."""
        for hook in self._hooks["act"]:
            chosen = hook(self, s, rng, allowed)
            if chosen is not None:
                return chosen
        return self.actor.sample(s, rng, allowed)

    def greedy_action(self, s: int) -> int:
        return self.actor.greedy(s)

    def policy(self):
        return self.actor.policy()

    def end_episode(self) -> None:
        self.actor.clear_traces()

    def set_temperature(self, tau: float) -> None:
        """The actor's softmax temperature from here on (a schedule: train --temperature-end)."""
        self.actor.set_tau(tau)

    def grow(self, n_states: int) -> None:
        """Append states: theta 0 (uniform), no trace, V 0, no counts."""
        if int(n_states) < self.n_states:
            raise ValueError("cannot shrink a learner")
        self.model.grow(n_states)
        self.grow_policy(n_states)
        for hook in self._hooks["grow"]:
            hook(n_states)

    def grow_policy(self, n_states: int) -> None:
        """Append states to the actor, V and the speed sums only (the model grew already: a
        shared model)."""
        if self.speed_reward:
            self.speed_sum = np.concatenate([self.speed_sum, np.zeros(int(n_states) * self.n_actions - self.speed_sum.size)])
        self.actor.grow(n_states)
        self.V = np.concatenate([self.V, np.zeros(int(n_states) - self.V.size)])

    def count_step(self, s, a, r, s2, duration) -> bool:
        """Step 1 of an update: the model (and the speed sums) count the step; then an
        extension's `skip`: True when the actor and V learn nothing from it (the step counted)."""
        check_step(self.n_states, self.n_actions, s, a, s2)
        self.model.update(s, a, s2, r, duration)
        self.record_speed(s, a, r, duration)
        skip = self._hooks["skip"]
        if not skip or not skip[0](self, s, r, duration):
            return False
        self.steps += 1
        return True

    def record_speed(self, s: int, a: int, r: float, duration: float) -> None:
        """Add this step's speed reward to its pair's sum (speed_reward only; beside the model's
        update, so the sums count the steps the model counts)."""
        if self.speed_reward:
            self.speed_sum[s * self.n_actions + a] += self.seen_reward(r, duration)

    def seen_reward(self, r: float, duration: float) -> float:
        """The reward the actor and critic learn from: r, or with speed_reward D, r x D / max(d, D)."""
        return r / max(duration, self.speed_reward) * self.speed_reward if self.speed_reward else r

    def _td_error(self, s, r, s2, duration, discount) -> float:
        """delta = r + discount V(s') - V(s) with the V before this step, r the extensions'
        `td_reward` of the seen reward."""
        for hook in self._hooks["td_reward"]:
            r = hook(r, duration)
        return r + discount * self.V[s2] - self.V[s]

    def reward_offset(self):
        """(S, A) what the critic adds to the model's expected rewards, or None: with speed_reward
        the pairs' speed rewards minus their raw rewards, then each extension's."""
        offset = None
        if self.speed_reward:
            offset = self.model.rewards_from_row_sums(self.speed_sum) - self.model.expected_reward()
        for hook in self._hooks["reward_offset"]:
            more = hook(self)
            if more is not None:
                offset = more if offset is None else offset + more
        return offset

    def td_sigma(self, delta: float) -> float:
        """sigma, the scale the actor divides the TD error by: 1.0, or an extension's `scale`."""
        scale = self._hooks["scale"]
        return scale[0](delta) if scale else 1.0

    def _actor_update(self, s, a, delta, allowed=None, sigma=1.0, discount=None, rho=1.0):
        """e <- e + grad log pi(a|s) (eq. 2); theta += alpha (delta / sigma) e; e <- gamma lambda e
        (eq. 3), gamma this step's `discount`; the extensions' `actor_delta` before and their
        `after_actor_step` before the decay.  rho < 1 (another policy acted; rho = min(1,
        pi(a|s) / pi_behaviour(a|s))): the trace is first cut to rho e and the new eligibility
        weighted by rho (off-policy actor-critic)."""
        if rho != 1.0:
            self.actor.decay(rho, self.trace_prune)
        for hook in self._hooks["actor_delta"]:
            delta = hook(self, s, a, delta, sigma)
        self.actor.accumulate(s, a, allowed, rho)
        self.actor.step(delta / sigma, self.alpha)
        for hook in self._hooks["after_actor_step"]:
            hook(self, s, allowed)
        self.actor.decay((self.gamma if discount is None else discount) * self.lam, self.trace_prune)

    def state_dict(self) -> dict:
        d = {"method": self.method, "n_states": self.n_states, "n_actions": self.n_actions,
             "gamma": self.gamma, "alpha": self.alpha, "lam": self.lam, "tau": self.actor.tau,
             "trace_prune": self.trace_prune, "steps": self.steps,
             "theta": self.actor.theta.copy(), "trace": self.actor.trace.copy(),
             "trace_active": self.actor.active.copy(), "V": self.V.copy(), "speed_reward": self.speed_reward}
        d.update({k: getattr(self, k) for k in self._SCALARS})
        d.update(model_state(self.model))
        if self.speed_reward:
            d["speed_sum"] = self.speed_sum.copy()
        if self.prev_pose_bias:
            d.update(prev_pose_bias=1, **self.actor.tables())
        d.update(self._extension_state())
        return d

    @classmethod
    def from_state_dict(cls, d, extensions=None):
        """The learner `state_dict` wrote. `extensions(d)`, when given, returns the extensions the
        stored learner ran with, read from its own entries of `d` (the core has none of its own;
        the pipeline passes the lab's, modelac_cli/lab); each then `load`s its entries."""
        cls._check_method(d)
        kw = {k: float(d[k]) for k in cls._SCALARS if k in d}
        bias = bool(int(d.get("prev_pose_bias", 0)))
        self = cls(int(d["n_states"]), int(d["n_actions"]), gamma=float(d["gamma"]),
                   alpha=float(d["alpha"]), lam=float(d["lam"]), tau=float(d["tau"]),
                   trace_prune=float(d["trace_prune"]), theta=None if bias else d["theta"],
                   speed_reward=float(d.get("speed_reward", 0.0)), prev_pose_bias=bias,  # files before it: off
                   extensions=extensions(d) if extensions is not None else (), **kw)
        if self.prev_pose_bias:
            self.actor.load_tables(d)
        self.model = model_from_state(d)
        if self.speed_reward:
            self.speed_sum = np.array(d["speed_sum"], dtype=np.float64)
        self.actor.trace = np.array(d["trace"], dtype=np.float64)
        self.actor.active = np.array(d["trace_active"], dtype=bool)
        self.V = np.array(d["V"], dtype=np.float64)
        self.steps = int(d["steps"])
        self._load_extensions(d)
        return self


class ModelAC(_PolicyGradientLearner):
    """Model-based actor-critic (the paper's method, Fig. 3).

    update(s_t, a_t, r_t, s_t+1, duration), in this order:
      1. update the model with (s_t, a_t, s_t+1, r_t, duration);
      2. TD error (eq. 1): delta = r_t + gamma V(s_t+1) - V(s_t), with V from the previous
         step's DP (before this step's DP);
      3. V <- V_pi by DP in the updated model under the current policy (before this step's
         actor update): an exact dense solve for S <= DENSE_MAX_STATES, else sweeps
         warm-started from the previous V until max-norm error <= dp_tol (see `critic`);
      4. e <- e + grad log pi(a_t|s_t) (eq. 2, at the current policy);
      5. theta += alpha delta e;
      6. e <- gamma lambda e (eq. 3), rows below trace_prune dropped;
      7. the extensions' `after_learn` (e.g. a step of the actor in the model, modelac_cli/lab).
    Paper values: gamma 0.9, alpha 0.02, lambda 1, tau 1.  Returns {'td_error', 'dp_sweeps'}
    (sweeps 0 for an exact solve).
    """

    method = "modelac"
    _SCALARS = ("dp_tol",)

    def __init__(self, n_states, n_actions, *, gamma=0.9, alpha=0.02, lam=1.0, tau=1.0,
                 dp_tol=1e-8, trace_prune=TRACE_PRUNE, untried="optimistic",
                 optimistic_reward=None, prior_count=1.0, theta=None, model=None, **actor_options):
        super().__init__(n_states, n_actions, gamma=gamma, alpha=alpha, lam=lam, tau=tau,
                         trace_prune=trace_prune, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, theta=theta,
                         model=model, **actor_options)
        self.dp_tol = float(dp_tol)
        self._bind_extensions()
        if model is not None and model.nnz:
            self.V, _ = self.evaluate()  # the first TD error already uses the model's values

    def evaluate(self, gamma=None):
        """Run the critic's DP now (step 3) and return (V, sweeps); gamma: `critic_gamma()` when
        the caller has it already."""
        pi = self.actor.behaviour_policy()
        gamma = self.critic_gamma() if gamma is None else gamma
        cost = self.reward_offset()
        if self.n_states <= DENSE_MAX_STATES:
            return solve_policy(self.model, pi, gamma, Backup(self.model, reward_offset=cost)), 0
        return iterate_policy(self.model, pi, gamma, V0=self.V, tol=self.dp_tol,
                              backup=Backup(self.model, dense=False, reward_offset=cost))

    def update(self, s, a, r, s2, duration, allowed=None) -> dict:
        if self.count_step(s, a, r, s2, duration):
            return {"td_error": 0.0, "dp_sweeps": 0}
        return self.learn(s, a, r, s2, duration, allowed)

    def learn(self, s, a, r, s2, duration, allowed=None, rho=1.0) -> dict:
        """Steps 2-7 on a model that already holds this step (`update` is step 1 plus this; a
        learner of several sharing one model learns here with its importance ratio rho). r is the
        raw reward."""
        r = self.seen_reward(r, duration)
        discount = self.discount(duration)
        delta = self._td_error(s, r, s2, duration, discount)
        gamma = self.critic_gamma()
        self.V, sweeps = self.evaluate(gamma)
        sigma = self.td_sigma(delta)
        self._actor_update(s, a, delta, allowed, sigma, discount, rho)
        for hook in self._hooks["after_learn"]:
            hook(self, sigma, gamma)
        self.steps += 1
        return {"td_error": float(delta), "dp_sweeps": sweeps}


class ActorCritic(_PolicyGradientLearner):
    """Baseline 'ac': the same actor with a TD(0) critic.

    update order: model update (kept for snapshots, not used for learning); delta = r_t +
    gamma V(s_t+1) - V(s_t) (eq. 1); V(s_t) += beta delta; then the actor as in `ModelAC`
    steps 4-6.  Defaults gamma 0.9, alpha 0.02, beta 0.4, lambda 1, tau 1.
    """

    method = "ac"
    _SCALARS = ("beta",)

    def __init__(self, n_states, n_actions, *, gamma=0.9, alpha=0.02, beta=0.4, lam=1.0,
                 tau=1.0, trace_prune=TRACE_PRUNE, untried="optimistic",
                 optimistic_reward=None, prior_count=1.0, theta=None, model=None, **actor_options):
        super().__init__(n_states, n_actions, gamma=gamma, alpha=alpha, lam=lam, tau=tau,
                         trace_prune=trace_prune, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, theta=theta,
                         model=model, **actor_options)
        self.beta = float(beta)
        self._bind_extensions()

    def critic_state(self, s: int) -> int:
        """Where V is kept for learner state s: s itself, or with prev_pose_bias the point's
        first state (the critic values points, whatever the pose before)."""
        if not self.prev_pose_bias:
            return s
        return s - s % self.actor.n_prev

    def update(self, s, a, r, s2, duration, allowed=None) -> dict:
        if self.count_step(s, a, r, s2, duration):
            return {"td_error": 0.0}
        discount = self.discount(duration)
        vs, vs2 = self.critic_state(s), self.critic_state(s2)
        delta = self._td_error(vs, self.seen_reward(r, duration), vs2, duration, discount)
        self.V[vs] += self.beta * delta
        self._actor_update(s, a, delta, allowed, self.td_sigma(delta), discount)
        self.steps += 1
        return {"td_error": float(delta)}


class RandomDP(_ModelLearner):
    """Baseline 'rnd-dp': uniform random behaviour learns the model; the policy is greedy in
    Q* from value iteration on it (recomputed lazily after the model changed).

    update returns {} ; `finalize()` runs value iteration and returns (V*, Q*).
    """

    method = "rnd-dp"

    def __init__(self, n_states, n_actions, *, gamma=0.9, vi_tol=1e-8, untried="optimistic",
                 optimistic_reward=None, prior_count=1.0, model=None, extensions=()):
        super().__init__(n_states, n_actions, gamma=gamma, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, model=model,
                         extensions=extensions)
        self.vi_tol = float(vi_tol)
        self._plan = None  # (V*, Q*) valid for the current model
        self._bind_extensions()

    def act(self, s: int, rng, allowed=None) -> int:
        """Uniform random action (one integer drawn from rng), among the allowed ones if given."""
        if allowed is None:
            return int(rng.integers(self.n_actions))
        choices = np.flatnonzero(allowed)
        return int(choices[rng.integers(choices.size)])

    def update(self, s, a, r, s2, duration, allowed=None) -> dict:
        check_step(self.n_states, self.n_actions, s, a, s2)
        self.model.update(s, a, s2, r, duration)
        self.steps += 1
        self._plan = None
        return {}

    def finalize(self):
        """(V* (S,), Q* (S, A)) by value iteration in the current model."""
        if self._plan is None:
            self._plan = value_iteration(self.model, self.critic_gamma(), tol=self.vi_tol)
        return self._plan

    def greedy_action(self, s: int) -> int:
        return int(self.finalize()[1][s].argmax())

    def policy(self):
        """(S, A) deterministic greedy policy in Q* (one-hot rows, ties to the lowest index)."""
        Q = self.finalize()[1]
        pi = np.zeros_like(Q)
        pi[np.arange(Q.shape[0]), greedy_policy(Q)] = 1.0
        return pi

    def end_episode(self) -> None:
        pass

    def grow(self, n_states: int) -> None:
        self.model.grow(n_states)
        self._plan = None

    def state_dict(self) -> dict:
        V, Q = self.finalize()
        d = {"method": self.method, "n_states": self.n_states, "n_actions": self.n_actions,
             "gamma": self.gamma, "vi_tol": self.vi_tol, "steps": self.steps, "V": V.copy(), "Q": Q.copy()}
        d.update(model_state(self.model))
        d.update(self._extension_state())
        return d

    @classmethod
    def from_state_dict(cls, d, extensions=None):
        """The learner `state_dict` wrote; `extensions` as for the actor-critics' (rnd-dp uses
        their discount hooks only)."""
        cls._check_method(d)
        self = cls(int(d["n_states"]), int(d["n_actions"]), gamma=float(d["gamma"]),
                   vi_tol=float(d["vi_tol"]), extensions=extensions(d) if extensions is not None else ())
        self.model = model_from_state(d)
        self.steps = int(d["steps"])
        self._plan = (np.array(d["V"], dtype=np.float64), np.array(d["Q"], dtype=np.float64))
        self._load_extensions(d)
        return self


LEARNERS = {"modelac": ModelAC, "ac": ActorCritic, "rnd-dp": RandomDP}
