"""A train run's learner: built from its config and input snapshots, and turned into the snapshot
groups (representation, model, learner, policy, values) every checkpoint and final snapshot holds."""

from __future__ import annotations

import numpy as np

from modelac_cli.backends.spec import RobotSpec
from modelac_cli.core import make_learner, theta_from_q
from modelac_cli.core.bias_tables import below_best, split_tables
from modelac_cli.errors import InputError
from modelac_cli.tasks import task_of
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.controllers import learner_states
from modelac_cli.pipeline.representation import Representation, new_representation
from modelac_cli import lab
from modelac_cli.pipeline.train.config import TrainConfig, uses_prev_pose

RND_DP_GREEDY_PROB = 0.9
"""rnd-dp's stored policy: softmax(theta) gives the greedy action of Q this probability in each state."""


def learner_kwargs(config: TrainConfig) -> dict:
    """make_learner's keyword arguments for `config.method`: the product's settings, then the lab
    variants' extensions and composite learner (each variant's own, modelac_cli/lab)."""
    kw = {"gamma": config.gamma, "untried": config.untried}
    if config.method != "rnd-dp":
        kw.update(alpha=config.alpha, lam=config.lam, tau=config.temperature, speed_reward=config.speed_reward,
                  prev_pose_bias=config.prev_pose_bias)
    if config.method == "ac":
        kw["beta"] = config.beta
    extensions, composite = lab.extensions(config), lab.composite(config)
    if extensions:
        kw["extensions"] = extensions
    if composite is not None:
        kw["composite"] = composite
    return kw


def input_records(config: TrainConfig) -> list[dict]:
    """The input files a run starts from (--model, --init-policy), as snapshot input records."""
    return [snapshots.input_record(path) for path in (config.model, config.init_policy) if path]


def resolve_task(config: TrainConfig, spec: RobotSpec) -> str:
    """The task a new run learns: --task, else the task of its --init-policy, else of its --model
    (unless --fresh-model takes only its representation), else the robot's ([reward] task)."""
    if config.task is not None:
        return config.task
    for path in (config.init_policy, None if config.fresh_model else config.model):
        if path:
            return task_of(snapshots.read(path).attrs)
    return spec.task


def new_learner(config: TrainConfig, spec: RobotSpec):
    """The learner and representation a run starts from: (learner, representation)."""
    if config.model:
        snap = snapshots.read(config.model)
        snapshots.robot_of(snap, spec)
        rep = snapshots.load_representation(snap)
        if rep.prev_pose and not uses_prev_pose(config):
            raise InputError(f"{config.model}: its states carry the previous pose; train on it with --prev-pose or --prev-pose-bias (ac, modelac), or give the fit-model snapshot it began from")
    else:
        rep, snap = new_representation(spec, config.init, config.threshold), None
    # --prev-pose on a plain representation: the counts of (point, pose) pairs cannot be told
    # apart by the pose before, so the model starts empty (the points are kept)
    keep_counts = snap is not None and not config.fresh_model and rep.prev_pose == uses_prev_pose(config)
    rep.prev_pose = uses_prev_pose(config)
    S, A = learner_states(rep, spec.poses.n_actions), spec.poses.n_actions
    kw = learner_kwargs(config)
    if config.init_policy:
        kw["theta"], prev = _initial_theta(config.init_policy, rep, A, spec, config)
        if prev is not None:
            kw["bias_prev"] = prev
    if keep_counts:
        own = task_of(snap.attrs)
        if own != spec.task:
            raise InputError(f"{config.model}: its model's rewards are for the task {own}, this run's task is {spec.task}: give --fresh-model "
                             f"(its representation only), or fit a model of the logs with fit-model --task {spec.task}")
        kw["model"] = snapshots.load_model(snap, untried=config.untried)
    return make_learner(config.method, S, A, **kw), rep


def _initial_theta(path: str, rep: Representation, A: int, spec: RobotSpec, config: TrainConfig) -> tuple[np.ndarray, np.ndarray | None]:
    """The actor's start from a snapshot's policy, times --init-scale, zeros on the points the
    training representation has beyond it: (theta, prev). theta is (S, A); prev is None but for
    the previous-pose bias started from a plan on previous-pose states, where theta is the points'
    table and prev the (A + 1, A) previous-pose table, the two fitted to the plan's theta (floored
    at PLAN_DEPTH below each row's best) by least squares weighted by the visits of each state in
    the plan's model (_bias_start).
    With the bias, a policy on plain states is the points' table (the previous-pose table starts
    at zero); a plain policy starts --prev-pose with each point's row after every previous pose."""
    policy_snap = snapshots.read(path)
    snapshots.robot_of(policy_snap, spec)
    if "policy" not in policy_snap.groups:
        raise InputError(f"{path}: snapshot has no policy (run plan or train first)")
    own = task_of(policy_snap.attrs)
    if own != spec.task:
        raise InputError(f"{path}: its policy was learned for the task {own}, this run's task is {spec.task}: "
                         f"plan in a model of {spec.task} (fit-model LOGS --task {spec.task}, then plan)")
    theta = np.asarray(policy_snap.groups["policy"]["theta"], dtype=np.float64)
    points = policy_snap.groups["representation"]["points"]
    on_prev = bool(int(policy_snap.groups["representation"].get("prev_pose", 0)))
    pose_table = lab.pose_states(config)  # states of a point and each previous pose, one plain table
    if on_prev and not (pose_table or config.prev_pose_bias):
        raise InputError(f"{path}: its policy is on states with the previous pose; train on it with --prev-pose or the previous-pose bias")
    per_point = A + 1 if on_prev else 1
    n_points = rep.quantizer.n_states
    if theta.shape[0] > n_points * per_point or not np.array_equal(points, rep.quantizer.points[: points.shape[0]]):
        raise InputError(f"{path}: its representation differs from the training representation (plan from the same --model)")
    if on_prev and config.prev_pose_bias:
        point, prev = _bias_start(policy_snap, theta, n_points, A)
        return config.init_scale * point, config.init_scale * prev
    full = np.zeros((n_points * per_point, A))
    full[: theta.shape[0]] = config.init_scale * theta
    if pose_table and not on_prev:
        full = np.repeat(full, A + 1, axis=0)
    return full, None


def _bias_start(policy_snap, theta: np.ndarray, n_points: int, A: int) -> tuple[np.ndarray, np.ndarray]:
    """The previous-pose bias actor's (point (n_points, A), prev (A + 1, A)) tables from a policy
    theta on previous-pose states: split_tables of theta floored at PLAN_DEPTH below each row's
    best (bias_tables.below_best: a conservative plan's unsupported actions sit 20 below), weighted
    by the visits per state of the snapshot's model (all states alike where the model holds
    none); points beyond the policy's start at zero."""
    weights = None
    if "model" in policy_snap.groups:
        visits = snapshots.load_model(policy_snap).visits().sum(axis=1).astype(np.float64)
        if visits.shape[0] == theta.shape[0] and visits.sum() > 0:
            weights = visits
    point, prev = split_tables(below_best(theta), A + 1, weights)
    full = np.zeros((n_points, A))
    full[: point.shape[0]] = point
    return full, prev


def learner_groups(learner, rep: Representation, spec: RobotSpec, method: str) -> dict:
    """Snapshot groups of a learner: representation, model, learner state, policy and values."""
    groups = {
        "representation": snapshots.representation_group(rep, spec),
        "model": snapshots.model_group(learner.model),
        "learner": snapshots.learner_group(learner.state_dict()),
    }
    if method == "rnd-dp":
        V, Q = learner.finalize()
        groups["policy"] = {"theta": theta_from_q(Q, 1.0, greedy_prob=RND_DP_GREEDY_PROB), "temperature": 1.0, "source": "rnd-dp", "greedy_default": 1}
        groups["values"] = {"V": V, "Q": Q}
    else:
        groups["policy"] = {"theta": learner.actor.theta.copy(), "temperature": learner.actor.tau, "source": method, "greedy_default": 0}
        groups["values"] = {"V": learner.V.copy()}
    return groups
