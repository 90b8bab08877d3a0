"""`modelac plan`: value iteration in a stored model, and actor parameters that start `train`
from the plan (DESIGN 1, "Planning an initial policy")."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from modelac_cli import checks
from modelac_cli.core import UNTRIED_RULES, greedy_policy, theta_from_q, value_iteration
from modelac_cli.core.conservative import ConservativePlan, conservative_theta, conservative_value_iteration, follow_behaviour, last_visits, support_mask
from modelac_cli.errors import InputError
from modelac_cli.pipeline import snapshots
from modelac_cli.store.outputs import check_outputs
from modelac_cli.tasks import DEFAULT_TASK, check_task, task_info


CONSERVATIVE_PENALTY = 20.0
"""Default --penalty of --conservative (docs/lab/offline-planning.md)."""
CONSERVATIVE_OPTIONS = {"penalty": "--penalty", "min_visits": "--min-visits", "min_share": "--min-share", "speed_reward": "--speed-reward",
                        "follow": "--follow", "follow_last": "--follow-last"}
FOLLOW_LAST = 0.25
"""Default --follow-last: the share of each state's visits in the followed log, its last, whose behaviour the
plan keeps (train's late cooling starts at 0.75 of the budget: a state's last quarter is the policy the
run ended with there)."""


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
    conservative: bool = False
    """Plan only on what the counts support (core/conservative): untried pairs excluded, rewards
    minus penalty / sqrt(N(s, a)), states without a supported action halts of value 0."""
    penalty: float = CONSERVATIVE_PENALTY
    """--conservative: uncertainty penalty K (reward unit per step): a pair seen N times loses K / sqrt(N)."""
    min_visits: int = 1
    """--conservative: a pair is supported only with at least this many visits."""
    min_share: float = 0.0
    """--conservative: ... and only if the logged behaviour took it in at least this share of the state's visits."""
    task: str | None = None
    """Task to plan for (tasks.py); None: the snapshot's. A model's rewards are for the task it was
    fitted for and cannot be scored anew: another task is refused (fit-model LOGS --task T relabels
    the logs; plan that model)."""
    speed_reward: float = 0.0
    """--conservative: D (s) > 0 plans on each step's reward times D / max(duration, D), the reward
    train --speed-reward pays its learner (time beyond D costs), from the model's sums; 0: reward as logged."""
    follow: str | None = None
    """--conservative: a log of the model's robot (e.g. the train run's log.h5) whose behaviour the
    plan keeps: in every state the log visited, the action its last --follow-last of the visits there
    took most often (core/conservative.last_visits, follow_behaviour); the conservative plan elsewhere."""
    follow_last: float = FOLLOW_LAST
    """--follow: the share of each state's visits in the log, its last, that are followed."""


def model_rate_key(task: str) -> str:
    """The summary key of the reward rate a model predicts: model_speed_mm_s for forward (its
    reward is forward travel less turning), model_reward_<unit>_per_s for another task (the
    reward per second in its unit, mm or mrad: never called a forward speed)."""
    return "model_speed_mm_s" if task == DEFAULT_TASK else f"model_reward_{task_info(task).reward_unit}_per_s"


def model_speed(model, pi: np.ndarray) -> float:
    """Reward per second (forward: speed, reward units per second) the model predicts for policy pi (S, A) in the long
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
    checks.number("--penalty", config.penalty, low=0)
    checks.integer("--min-visits", config.min_visits, low=1)
    checks.number("--min-share", config.min_share, low=0, high=1)
    checks.number("--speed-reward", config.speed_reward, low=0)
    checks.number("--follow-last", config.follow_last, above=0, high=1)
    if config.task is not None:
        check_task(config.task)
    if not config.conservative:
        given = [flag for key, flag in CONSERVATIVE_OPTIONS.items() if getattr(config, key) != getattr(PlanConfig, key)]
        if given:
            raise InputError(f"{given[0]} is a setting of --conservative planning; add --conservative")
    elif config.untried is not None:
        raise InputError("--untried does not apply with --conservative: untried pairs are never planned on")


def plan(config: PlanConfig, *, command_line: str = "") -> dict:
    """Value iteration in the snapshot's model, on its states: the points, or for a snapshot of
    train --prev-pose(-bias) the points times the previous pose (evaluate follows such a plan)."""
    check_config(config)
    out = check_outputs({"--out": config.out}, force=config.force, inputs=(config.model,))["--out"]
    snap = snapshots.read(config.model)
    spec = snapshots.robot_of(snap)  # paid for the snapshot's task
    if config.task is not None and config.task != spec.task:
        raise InputError(f"{config.model}: its model's rewards are for the task {spec.task}, not {config.task}; a model cannot be "
                         f"scored anew: fit a model of the logs with fit-model LOGS --task {config.task}, then plan that")
    if config.greedy_prob < 1.0 / snap.n_actions:
        raise InputError(f"--greedy-prob must be at least 1/{snap.n_actions} (uniform over the {snap.n_actions} poses), got {config.greedy_prob:g}")
    if config.conservative:
        return _plan_conservative(config, snap, spec, out, command_line)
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
        "task": spec.task,
        model_rate_key(spec.task): model_speed(model, pi),
    }


def _plan_conservative(config: PlanConfig, snap, spec, out, command_line: str) -> dict:
    """plan --conservative: conservative value iteration on the counts; refuses where the counts
    support no action at all. Stores the plan with the data it stands on (group `support`)."""
    model = snapshots.load_model(snap, untried="self-loop")  # the rule is unused by the plan; self-loop for model_speed
    visits = model.visits()
    if visits.sum() == 0:
        raise InputError(f"{config.model}: the model holds no transitions: no data to plan on")
    supported = support_mask(visits, config.min_visits, config.min_share)
    if not supported.any():
        raise InputError(f"{config.model}: no state has an action with at least {config.min_visits} visits"
                         + (f" and a share of {config.min_share:g}" if config.min_share else "") + ": the data support no policy (lower --min-visits or --min-share)")
    followed = follow_counts(config, snap, spec) if config.follow else None  # the log is checked before any planning
    sums = model.speed_row_sums(config.speed_reward) if config.speed_reward else None
    result = conservative_value_iteration(model, config.gamma, penalty=config.penalty, min_visits=config.min_visits, min_share=config.min_share,
                                          reward_sums=sums)
    if followed is not None:
        result = follow_behaviour(result, followed)
    theta = conservative_theta(result, config.temperature, greedy_prob=config.greedy_prob)
    groups = {
        "representation": snap.groups["representation"],
        "model": snap.groups["model"],
        "policy": {"theta": theta, "temperature": config.temperature, "source": "plan-conservative", "greedy_default": 1},
        "values": {"V": result.V, "Q": result.Q, "greedy": result.greedy, "gamma": config.gamma},
        "support": {"visits": result.visits.astype(np.int64), "supported": result.supported.astype(np.uint8),
                    "penalty_applied": result.penalty_applied, "penalty": config.penalty, "min_visits": config.min_visits,
                    "min_share": config.min_share, **({} if followed is None else {"followed": followed, "follow_last": config.follow_last})},
    }
    snapshots.save(out, stage="plan", spec=spec, config=config, seed=-1, command_line=command_line,
                   inputs=[snapshots.input_record(p) for p in (config.model, config.follow) if p], groups=groups)
    pi = np.full(visits.shape, 1.0 / visits.shape[1])  # halts: uniform
    planned = result.greedy >= 0
    pi[planned] = 0.0
    pi[np.flatnonzero(planned), result.greedy[planned]] = 1.0
    per_state = state_support(result, followed)
    state_n = visits.sum(axis=1)
    follow = {} if followed is None else {"follow": config.follow, "follow_last": config.follow_last, "follow_steps": int(followed.sum()),
                                           "states_followed": int((followed.sum(axis=1) > 0).sum())}
    return {
        "out": str(out),
        "conservative": True,
        "penalty": config.penalty,
        "min_visits": config.min_visits,
        "min_share": config.min_share,
        "speed_reward": config.speed_reward,
        **follow,
        "n_states": int(visits.shape[0]),
        "states_planned": int(planned.sum()),
        "states_halted": int((~planned).sum()),
        "visits_in_planned_states": float(state_n[planned].sum() / state_n.sum()),
        "supported_pairs": int(result.supported.sum()),
        "greedy_actions": result.greedy.tolist(),
        "V_mean": float(result.V.mean()),
        "V_max": float(result.V.max()),
        "task": spec.task,
        model_rate_key(spec.task): model_speed(model, pi),
        "states": per_state,
    }


def follow_counts(config: PlanConfig, snap, spec) -> np.ndarray:
    """(S, A) actions of each of the snapshot's states' own last config.follow_last of its visits
    in config.follow's steps (follow_steps; core/conservative.last_visits)."""
    s, actions = follow_steps(config, snap, spec)
    return last_visits(s, actions, int(snap.groups["model"]["n_states"]), snap.n_actions, config.follow_last)  # the model's states (points x the pose before)


def follow_steps(config: PlanConfig, snap, spec) -> tuple[np.ndarray, np.ndarray]:
    """The snapshot's state (its points, times the pose commanded last where its states carry it;
    each observation assigned to its nearest point, none added) and the action of every step of
    config.follow, in the log's order. One line where the log is not of the snapshot's robot and
    pose set, or holds no step."""
    from modelac_cli.pipeline.fit_model import prev_pose_states, quantise_steps
    from modelac_cli.store.episode_log import read_log

    log = read_log(config.follow, obs_dim=spec.obs_dim, n_actions=snap.n_actions, fields=("obs", "next_obs", "action", "episode"))
    for key in ("robot", "poses_digest"):
        if key in log.attrs and key in snap.attrs and str(log.attrs[key]) != str(snap.attrs[key]):
            raise InputError(f"--follow {config.follow}: its {key.replace('_', ' ')} {log.attrs[key]!r} is not the model's {snap.attrs[key]!r}")
    steps = log.steps
    if len(steps["action"]) == 0:
        raise InputError(f"--follow {config.follow}: the log holds no step to follow")
    rep = snapshots.load_representation(snap)
    s, s2 = quantise_steps(rep, steps["obs"], steps["next_obs"], grow=False)
    if int(snap.groups["representation"].get("prev_pose", 0)):
        s, _ = prev_pose_states(s, s2, steps["action"], steps["episode"], snap.n_actions)
    return np.asarray(s, dtype=np.int64), np.asarray(steps["action"], dtype=np.int64)


def state_support(result: ConservativePlan, followed: np.ndarray | None = None) -> list[dict]:
    """Per state: the data it stands on (visits, supported actions with their visits), the planned
    action (None at a halt), its value and the penalty paid on it; with --follow, the followed
    log's steps there (the planned action is then theirs where any)."""
    rows = []
    for s in range(result.visits.shape[0]):
        ok = np.flatnonzero(result.supported[s])
        a = int(result.greedy[s])
        extra = {} if followed is None else {"followed_steps": int(followed[s].sum())}
        rows.append({**extra,
            "state": s,
            "visits": int(result.visits[s].sum()),
            "supported": ok.tolist(),
            "supported_visits": result.visits[s, ok].astype(int).tolist(),
            "action": None if a < 0 else a,
            "V": float(result.V[s]),
            "penalty": 0.0 if a < 0 else float(result.penalty_applied[s, a]),
        })
    return rows
