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
"""

from __future__ import annotations

import numpy as np

from .actor import TRACE_PRUNE, PrevPoseBiasActor, SoftmaxActor
from .critic import (DENSE_MAX_STATES, Backup, greedy_policy, iterate_policy, solve_policy, step_discounts,
                     value_iteration)
from .model import TransitionModel
from .trials import FlipTrials

_MODEL_KEYS = ("model_s", "model_a", "model_s2", "model_n", "model_rsum", "model_dsum")


def _text(x) -> str:
    """A string from a state dict value (str, bytes or a 0-d array, as a file may give back)."""
    x = x.item() if isinstance(x, np.ndarray) else x
    return x.decode() if isinstance(x, bytes) else str(x)


def _model_state(model):
    d = dict(zip(_MODEL_KEYS, model.to_coo()))
    d.update(untried=model.untried, prior_count=model.prior_count,
             optimistic_reward=np.nan if model.optimistic_reward is None else model.optimistic_reward)
    return d


def _model_from_state(d):
    opt = float(d["optimistic_reward"])
    return TransitionModel.from_coo(
        int(d["n_states"]), int(d["n_actions"]), *(d[k] for k in _MODEL_KEYS),
        untried=_text(d["untried"]), prior_count=float(d["prior_count"]),
        optimistic_reward=None if np.isnan(opt) else opt)


class _Members:
    """What a learner made of several `members` sharing one `model` has in common (a population,
    draws): sizes from the model, and growing the model once and every member's policy."""

    @property
    def n_states(self) -> int:
        return self.model.n_states

    @property
    def n_actions(self) -> int:
        return self.model.n_actions

    def grow(self, n_states: int) -> None:
        if int(n_states) < self.n_states:
            raise ValueError("cannot shrink a learner")
        self.model.grow(n_states)
        for member in self.members:
            member.grow_policy(n_states)


def _members_state(model, members, prefix: str) -> dict:
    """State-dict entries of learners sharing `model`: the model once, then member k's own
    entries under `prefix`k_ (a population's, or draws')."""
    shared = _model_state(model)
    d = dict(shared)
    for k, member in enumerate(members):
        d.update({f"{prefix}{k}_{key}": value for key, value in member.state_dict().items() if key not in shared})
    return d


def _members_from_state(d, cls, count: int, prefix: str, extensions=None):
    """(the shared model, the `count` members of class `cls`) that `_members_state` wrote;
    `extensions` as for `from_state_dict`."""
    model = _model_from_state(d)
    shared = {key: d[key] for key in _model_state(model)}
    members = []
    for k in range(count):
        own = f"{prefix}{k}_"
        member = cls.from_state_dict({**{key[len(own):]: v for key, v in d.items() if key.startswith(own)}, **shared}, extensions)
        member.model = model
        members.append(member)
    return model, members


def _given_or_new_model(model, n_states, n_actions, untried, optimistic_reward, prior_count):
    if model is None:
        return TransitionModel(n_states, n_actions, untried=untried,
                               optimistic_reward=optimistic_reward, prior_count=prior_count)
    if (model.n_states, model.n_actions) != (n_states, n_actions):
        raise ValueError(f"model is {model.n_states}x{model.n_actions}, learner {n_states}x{n_actions}")
    return model


def _check_step(S, A, s, a, s2):
    if not (0 <= s < S and 0 <= s2 < S):
        raise IndexError(f"state index out of range [0, {S}); call grow() first")
    if not 0 <= a < A:
        raise IndexError(f"action {a} out of range [0, {A})")


class _ModelLearner:
    """What every learner has: a transition model (sizes come from it), the discount, a step
    count, and the check that a state dict is its own (not a public base class)."""

    method = ""

    def __init__(self, n_states, n_actions, *, gamma, untried, optimistic_reward, prior_count, model=None,
                 gamma_per_s=0.0):
        if not 0.0 <= gamma < 1.0:
            raise ValueError(f"gamma must be in [0, 1), got {gamma}")
        if not 0.0 <= gamma_per_s < 1.0:
            raise ValueError(f"gamma_per_s must be in [0, 1) (0: discount per step), got {gamma_per_s}")
        self.gamma = float(gamma)
        self.gamma_per_s = float(gamma_per_s)
        self.model = _given_or_new_model(model, n_states, n_actions, untried, optimistic_reward,
                                         prior_count)
        self.steps = 0

    @property
    def n_states(self) -> int:
        return self.model.n_states

    def discount(self, duration_s: float) -> float:
        """The discount of one step: gamma per decision step, or gamma_per_s ** duration_s when
        discounting by robot time (gamma_per_s > 0; a semi-Markov decision process)."""
        return self.gamma_per_s ** duration_s if self.gamma_per_s else self.gamma

    def critic_gamma(self):
        """The critic's discount: gamma, or (S, A) gamma_per_s ** mean step duration of each pair
        (pairs never tried: the mean duration of all tried steps)."""
        if not self.gamma_per_s:
            return self.gamma
        return step_discounts(self.gamma_per_s, *self.pair_durations())

    def pair_durations(self):
        """((S, A) mean step duration of each tried pair, 0 for the others; the mean duration of
        all tried steps, which stands in for the untried pairs; 0.05 s before any step)."""
        d = self.model.mean_duration()
        n = self.model.visits()
        return d, float((d * n).sum() / n.sum()) if n.sum() else 0.05

    @property
    def n_actions(self) -> int:
        return self.model.n_actions

    @classmethod
    def _check_method(cls, d) -> None:
        if _text(d["method"]) != cls.method:
            raise ValueError(f"state dict is for {d['method']!r}, not {cls.method!r}")


TD_SCALES = ("none", "rms")


class _PolicyGradientLearner(_ModelLearner):
    """Shared actor bookkeeping for 'modelac' and 'ac' (not a public base class).

    Actor options beyond the paper (all off by default, the paper's actor exactly):
      td_scale 'rms': the actor steps on delta / sigma, sigma the running RMS of the TD errors
          (an exponential average of delta^2 with rate td_scale_rate, bias-corrected as in
          Adam), so alpha is in units of "one typical TD error" and a run is invariant to the
          reward's unit. The critic keeps the raw TD errors.
      entropy c: after the trace step, theta[s_t] += alpha c dH/dtheta[s_t], H the entropy of
          pi(.|s_t) over the offered actions, dH/dtheta_a = -pi_a (log pi_a + H) / tau: a pull
          toward uniform that keeps every action tried (exploration that does not collapse).
      prob_floor f: the actor acts with (1 - f) pi + f uniform over the offered actions, and its
          eligibility and the critic's policy are those of that mixture: in every state every
          offered action keeps at least f / (number offered), however peaked theta gets.
          Snapshots keep theta; a stored policy is the softmax without the floor.
      count_bonus c: the actor steps on delta + c / sqrt(n(s_t, a_t)), n the model's count of the
          pair including this step: a rarely tried pose is credited for being rare, so the actor
          keeps trying it until its count makes the bonus small (the critic sees real rewards).
      time_cost: an extension that charges time (None: none). Every reward the learner sees (TD
          error and critic) is then r - rho d, d the step's duration and rho = time_cost.rate()
          before this step; after the TD error the step goes into it (time_cost.track(r, d)),
          and the critic's model subtracts rho times each pair's mean duration. The object
          offers fresh() (a copy without history: each learner of draws or a population gets
          its own), rate(), track(r, d), state_dict() (entries of the learner's) and load(d).
          The lab's variants provide them (modelac_cli/lab), the core none.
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
      flip_trials L (from flip_trials_after_s seconds of robot time on): segments of L steps,
          one normal and two trials in turn; a trial always gives one state one other pose and
          keeps the change if it earns more reward per second than the baseline (the normal
          segment before it, or the last winning trial) (`trials.FlipTrials`); only the model
          learns from trial steps.
    """

    @property
    def prob_floor(self) -> float:
        return self.actor.floor

    _SCALARS: tuple[str, ...] = ()
    _ACTOR_SCALARS = ("td_scale_rate", "entropy", "td_ms", "td_n", "gamma_per_s", "prob_floor", "count_bonus",
                      "speed_reward")

    def __init__(self, n_states, n_actions, *, gamma, alpha, lam, tau, trace_prune,
                 untried, optimistic_reward, prior_count, theta=None, model=None,
                 td_scale="none", td_scale_rate=0.01, entropy=0.0, gamma_per_s=0.0, prob_floor=0.0,
                 count_bonus=0.0, time_cost=None, speed_reward=0.0, flip_trials=0, flip_trials_after_s=0.0,
                 flip_trials_polish=False, prev_pose_bias=False, bias_prev=None):
        super().__init__(n_states, n_actions, gamma=gamma, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, model=model,
                         gamma_per_s=gamma_per_s)
        if not 0.0 <= lam <= 1.0:
            raise ValueError(f"lam must be in [0, 1], got {lam}")
        if td_scale not in TD_SCALES:
            raise ValueError(f"td_scale must be one of {TD_SCALES}, got {td_scale!r}")
        if not 0.0 < td_scale_rate <= 1.0:
            raise ValueError(f"td_scale_rate must be in (0, 1], got {td_scale_rate}")
        if not entropy >= 0.0:
            raise ValueError(f"entropy must be >= 0, got {entropy}")
        if not count_bonus >= 0.0:
            raise ValueError(f"count_bonus must be >= 0, got {count_bonus}")
        if not speed_reward >= 0.0:
            raise ValueError(f"speed_reward must be >= 0, got {speed_reward}")
        self.speed_reward = float(speed_reward)
        self.speed_sum = self.model.speed_row_sums(self.speed_reward) if self.speed_reward else None
        self.count_bonus = float(count_bonus)
        self.time_cost = time_cost.fresh() if time_cost is not None else None
        self.alpha, self.lam = float(alpha), float(lam)
        self.trace_prune = float(trace_prune)
        self.td_scale, self.td_scale_rate, self.entropy = td_scale, float(td_scale_rate), float(entropy)
        self.td_ms, self.td_n = 0.0, 0  # running mean of delta^2 (uncorrected) and its count
        self.prev_pose_bias = bool(prev_pose_bias)
        if self.prev_pose_bias:  # theta, when given, is the points' table (PrevPoseBiasActor)
            if entropy:
                raise ValueError("prev_pose_bias has no entropy pull")
            self.actor = PrevPoseBiasActor(n_states, n_actions, tau=tau, floor=prob_floor, point=theta, prev=bias_prev)
        elif bias_prev is not None:
            raise ValueError("bias_prev is the previous-pose bias actor's table (prev_pose_bias)")
        else:
            self.actor = SoftmaxActor(n_states, n_actions, tau=tau, theta=theta, floor=prob_floor)
        self.V = np.zeros(n_states)
        self.trials = FlipTrials(n_states, n_actions, int(flip_trials), after_s=flip_trials_after_s,
                                 polish=flip_trials_polish) if flip_trials else None

    def act(self, s: int, rng, allowed=None) -> int:
        """Sample a_t ~ pi(.|s_t) (one uniform drawn from rng); `allowed` ((A,) bool) restricts
        the softmax to the actions available in this observation. In a flip trial, the trial's
        state gets the trial's pose."""
        if self.trials is not None:
            forced = self.trials.forced(s, self.actor.theta, rng, allowed)
            if forced is not None:
                return forced
            if self.trials.polish and self.trials.started():
                return self.actor.greedy(s, allowed)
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
        if self.trials is not None:
            self.trials.grow(n_states)

    def grow_policy(self, n_states: int) -> None:
        """Append states to the actor, V and the speed sums only (the model grew already: a
        shared model)."""
        if self.speed_reward:
            self.speed_sum = np.concatenate([self.speed_sum, np.zeros(int(n_states) * self.n_actions - self.speed_sum.size)])
        self.actor.grow(n_states)
        self.V = np.concatenate([self.V, np.zeros(int(n_states) - self.V.size)])

    def count_step(self, s, a, r, s2, duration) -> bool:
        """Step 1 of an update: the model (and the speed sums) count the step; then
        `on_trial`: True when the actor and V learn nothing from it."""
        _check_step(self.n_states, self.n_actions, s, a, s2)
        self.model.update(s, a, s2, r, duration)
        self.record_speed(s, a, r, duration)
        return self.on_trial(s, r, duration)

    def on_trial(self, s, r, duration) -> bool:
        """Count the step in the flip trials (if any); True when the actor and V learn nothing
        from it (a trial step; with polish, every step once the trials began)."""
        if self.trials is None or not self.trials.record(s, r, duration, self.actor):
            return False
        self.steps += 1
        return True

    def reward_rate(self) -> float:
        """rho: the reward per second the time cost charges (0 without one)."""
        return self.time_cost.rate() if self.time_cost is not None else 0.0

    def record_speed(self, s: int, a: int, r: float, duration: float) -> None:
        """Add this step's speed reward to its pair's sum (speed_reward only; beside the model's
        update, so the sums count the steps the model counts)."""
        if self.speed_reward:
            self.speed_sum[s * self.n_actions + a] += self.seen_reward(r, duration)

    def seen_reward(self, r: float, duration: float) -> float:
        """The reward the actor and critic learn from: r, or with speed_reward D, r x D / max(d, D)."""
        return r / max(duration, self.speed_reward) * self.speed_reward if self.speed_reward else r

    def _td_error(self, s, r, s2, duration, discount) -> float:
        """delta = r - rho d + discount V(s') - V(s) with the V and rho before this step (rho 0
        without a time cost); then this step's reward and duration go into the time cost."""
        delta = r - self.reward_rate() * duration + discount * self.V[s2] - self.V[s]
        if self.time_cost is not None:
            self.time_cost.track(r, duration)
        return delta

    def reward_offset(self):
        """(S, A) what the critic adds to the model's expected rewards, or None: with speed_reward
        the pairs' speed rewards minus their raw rewards; with a time cost minus rho x each
        pair's mean duration (untried pairs: the mean of all steps)."""
        offset = None
        if self.speed_reward:
            offset = self.model.rewards_from_row_sums(self.speed_sum) - self.model.expected_reward()
        if self.time_cost is not None:
            d, fallback = self.pair_durations()
            cost = -self.reward_rate() * np.where(d > 0.0, d, fallback)
            offset = cost if offset is None else offset + cost
        return offset

    def td_sigma(self, delta: float) -> float:
        """Fold delta into the running mean square and return sigma (1.0 unless td_scale 'rms')."""
        if self.td_scale == "none":
            return 1.0
        self.td_n += 1
        self.td_ms += self.td_scale_rate * (delta * delta - self.td_ms)
        ms = self.td_ms / (1.0 - (1.0 - self.td_scale_rate) ** self.td_n)
        return float(np.sqrt(ms)) if ms > 0.0 else 1.0

    def _actor_update(self, s, a, delta, allowed=None, sigma=1.0, discount=None, rho=1.0):
        """e <- e + grad log pi(a|s) (eq. 2); theta += alpha (delta / sigma) e; the entropy pull
        on row s; e <- gamma lambda e (eq. 3), gamma this step's `discount`.  rho < 1 (another
        policy acted; rho = min(1, pi(a|s) / pi_behaviour(a|s))): the trace is first cut to
        rho e and the new eligibility weighted by rho (off-policy actor-critic)."""
        if rho != 1.0:
            self.actor.decay(rho, self.trace_prune)
        if self.count_bonus:
            delta = delta + sigma * self.count_bonus / np.sqrt(max(self.model.count(s, a), 1.0))
        self.actor.accumulate(s, a, allowed, rho)
        self.actor.step(delta / sigma, self.alpha)
        if self.entropy:
            self.actor.add_to_rows(s, self.alpha * self.entropy * self.actor.entropy_gradient(s, allowed))
        self.actor.decay((self.gamma if discount is None else discount) * self.lam, self.trace_prune)

    def state_dict(self) -> dict:
        d = {"method": self.method, "n_states": self.n_states, "n_actions": self.n_actions,
             "gamma": self.gamma, "alpha": self.alpha, "lam": self.lam, "tau": self.actor.tau,
             "trace_prune": self.trace_prune, "steps": self.steps, "td_scale": self.td_scale,
             "theta": self.actor.theta.copy(), "trace": self.actor.trace.copy(),
             "trace_active": self.actor.active.copy(), "V": self.V.copy()}
        d.update({k: getattr(self, k) for k in (*self._SCALARS, *self._ACTOR_SCALARS)})
        d.update(_model_state(self.model))
        d.update(self.trials.state_dict() if self.trials is not None else {"trial_length": 0})
        if self.speed_reward:
            d["speed_sum"] = self.speed_sum.copy()
        if self.prev_pose_bias:
            d.update(prev_pose_bias=1, **self.actor.tables())
        if self.time_cost is not None:
            d.update(self.time_cost.state_dict())
        return d

    @classmethod
    def from_state_dict(cls, d, extensions=None):
        """The learner `state_dict` wrote. `extensions(d)`, when given, returns the extension
        keywords (time_cost) the stored learner ran with, read from its own entries of `d` (the
        core has none of its own; the pipeline passes the lab's, modelac_cli/lab)."""
        cls._check_method(d)
        kw = {k: float(d[k]) for k in cls._SCALARS if k in d}
        # files written before the actor options: the paper's actor
        opts = {"td_scale": _text(d["td_scale"]) if "td_scale" in d else "none",
                "td_scale_rate": float(d.get("td_scale_rate", 0.01)), "entropy": float(d.get("entropy", 0.0)),
                "gamma_per_s": float(d.get("gamma_per_s", 0.0)), "prob_floor": float(d.get("prob_floor", 0.0)),
                "count_bonus": float(d.get("count_bonus", 0.0)),
                "speed_reward": float(d.get("speed_reward", 0.0)), "prev_pose_bias": bool(int(d.get("prev_pose_bias", 0)))}
        self = cls(int(d["n_states"]), int(d["n_actions"]), gamma=float(d["gamma"]),
                   alpha=float(d["alpha"]), lam=float(d["lam"]), tau=float(d["tau"]),
                   trace_prune=float(d["trace_prune"]), theta=None if opts["prev_pose_bias"] else d["theta"], **opts, **kw,
                   **(extensions(d) if extensions is not None else {}))
        if self.prev_pose_bias:
            self.actor.load_tables(d)
        self.td_ms, self.td_n = float(d.get("td_ms", 0.0)), int(d.get("td_n", 0))
        if self.time_cost is not None:
            self.time_cost.load(d)
        self.model = _model_from_state(d)
        if self.speed_reward:
            self.speed_sum = np.array(d["speed_sum"], dtype=np.float64)
        self.actor.trace = np.array(d["trace"], dtype=np.float64)
        self.actor.active = np.array(d["trace_active"], dtype=bool)
        self.V = np.array(d["V"], dtype=np.float64)
        self.steps = int(d["steps"])
        self.trials = FlipTrials.from_state_dict(d)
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
      7. with model_actor eta > 0 (beyond the paper): the model improves the actor in every
         state, not only along the path: theta[s, a] += eta (Q_pi(s, a) - V_pi(s)) / sigma for
         every tried pair, Q_pi = R + gamma P V_pi from this step's V (a step of soft policy
         iteration in the learned model; sigma as in step 5 with td_scale 'rms', else 1).
    Paper values: gamma 0.9, alpha 0.02, lambda 1, tau 1, model_actor 0.  Returns
    {'td_error', 'dp_sweeps'} (sweeps 0 for an exact solve).
    """

    method = "modelac"
    _SCALARS = ("dp_tol", "model_actor")

    def __init__(self, n_states, n_actions, *, gamma=0.9, alpha=0.02, lam=1.0, tau=1.0,
                 dp_tol=1e-8, trace_prune=TRACE_PRUNE, untried="optimistic",
                 optimistic_reward=None, prior_count=1.0, theta=None, model=None,
                 model_actor=0.0, **actor_options):
        super().__init__(n_states, n_actions, gamma=gamma, alpha=alpha, lam=lam, tau=tau,
                         trace_prune=trace_prune, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, theta=theta,
                         model=model, **actor_options)
        if not model_actor >= 0.0:
            raise ValueError(f"model_actor must be >= 0, got {model_actor}")
        self.dp_tol = float(dp_tol)
        self.model_actor = float(model_actor)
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
        policy of a population learns here with its importance ratio rho). r is the raw reward."""
        r = self.seen_reward(r, duration)
        discount = self.discount(duration)
        delta = self._td_error(s, r, s2, duration, discount)
        gamma = self.critic_gamma()
        self.V, sweeps = self.evaluate(gamma)
        sigma = self.td_sigma(delta)
        self._actor_update(s, a, delta, allowed, sigma, discount, rho)
        if self.model_actor:
            self._model_actor_step(sigma, gamma)
        self.steps += 1
        return {"td_error": float(delta), "dp_sweeps": sweeps}

    def _model_actor_step(self, sigma: float, gamma) -> None:
        """Step 7: theta += eta A_pi / sigma on every tried pair of the model (gamma: this
        step's critic discount)."""
        tried = self.model.visits() > 0
        rows = np.flatnonzero(tried.any(axis=1))
        if not rows.size:
            return
        Q = Backup(self.model, reward_offset=self.reward_offset()).q_values(self.V, gamma)
        adv = np.where(tried, Q - self.V[:, None], 0.0)
        self.actor.add_to_rows(rows, (self.model_actor / sigma) * adv[rows])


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
                 optimistic_reward=None, prior_count=1.0, model=None, gamma_per_s=0.0):
        super().__init__(n_states, n_actions, gamma=gamma, untried=untried,
                         optimistic_reward=optimistic_reward, prior_count=prior_count, model=model,
                         gamma_per_s=gamma_per_s)
        self.vi_tol = float(vi_tol)
        self._plan = None  # (V*, Q*) valid for the current model

    def act(self, s: int, rng, allowed=None) -> int:
        """Uniform random action (one integer drawn from rng), among the allowed ones if given."""
        if allowed is None:
            return int(rng.integers(self.n_actions))
        choices = np.flatnonzero(allowed)
        return int(choices[rng.integers(choices.size)])

    def update(self, s, a, r, s2, duration, allowed=None) -> dict:
        _check_step(self.n_states, self.n_actions, s, a, s2)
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
             "gamma": self.gamma, "gamma_per_s": self.gamma_per_s, "vi_tol": self.vi_tol, "steps": self.steps,
             "V": V.copy(), "Q": Q.copy()}
        d.update(_model_state(self.model))
        return d

    @classmethod
    def from_state_dict(cls, d, extensions=None):
        """(rnd-dp takes no extensions.)"""
        cls._check_method(d)
        self = cls(int(d["n_states"]), int(d["n_actions"]), gamma=float(d["gamma"]),
                   vi_tol=float(d["vi_tol"]), gamma_per_s=float(d.get("gamma_per_s", 0.0)))
        self.model = _model_from_state(d)
        self.steps = int(d["steps"])
        self._plan = (np.array(d["V"], dtype=np.float64), np.array(d["Q"], dtype=np.float64))
        return self


LEARNERS = {"modelac": ModelAC, "ac": ActorCritic, "rnd-dp": RandomDP}
