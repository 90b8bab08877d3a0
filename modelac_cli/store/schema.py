"""The on-disk format of every file modelac writes, in one place (DESIGN 3, STYLE 6).

Every file carries the root attributes `kind` and `schema_version`; readers check both first and
raise `InputError` with one line for anything that is not what it should be.

Experience log (kind "experience-log"): one file per `collect` or `train` run, opened with SWMR so
a killed writer leaves a readable file. Root attributes: see LOG_ATTRS. Group `steps/` holds one
row per decision step, every dataset the same length, chunked and resizable (STEP_FIELDS). The
dataset `meta/n_committed` (1,) int64 is written last at every flush: a reader trusts only the
first `n_committed` rows, so a writer killed half-way through a flush loses at most that flush.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

LOG_KIND = "experience-log"
LOG_SCHEMA_VERSION = 1

STEPS_GROUP = "steps"
COMMITTED = "meta/n_committed"


def step_fields(n_joints: int, obs_dim: int) -> dict[str, tuple[tuple[int, ...], np.dtype, str]]:
    """Per-step datasets: name -> (row shape, dtype, meaning and unit)."""
    return {
        "obs": ((obs_dim,), np.dtype("f8"), "raw observation before the step: joint angles rad, touch bits"),
        "next_obs": ((obs_dim,), np.dtype("f8"), "raw observation after the step"),
        "action": ((), np.dtype("i4"), "index of the commanded pose in the pose set"),
        "target_u": ((n_joints,), np.dtype("f8"), "commanded pose in joint coordinates u in [0, 1]"),
        "reward": ((), np.dtype("f8"), "the step's reward for the file's task, in the file's reward_unit"),
        "duration_s": ((), np.dtype("f8"), "robot time the step took, s"),
        "end_reason": ((), np.dtype("i1"), "why the step ended: index into attribute end_reasons"),
        "touch": ((4,), np.dtype("i1"), "debounced foot-touch bits after the step, 1 = touching"),
        "body_pose": ((7,), np.dtype("f8"), "body x y z (m) and quaternion x y z w after the step; NaN if unknown"),
        "wall_time": ((), np.dtype("f8"), "wall clock at the end of the step, s since the Unix epoch"),
        "robot_time_s": ((), np.dtype("f8"), "robot time since the episode's reset at the end of the step, s"),
        "episode": ((), np.dtype("i4"), "episode id, counting from 0 over the whole file"),
        "substeps": ((), np.dtype("i4"), "physics or control ticks the step took"),
        "start_pose": ((7,), np.dtype("f8"), "body x y z (m) and quaternion x y z w at the step's start; NaN if unknown"),
        "heading": ((2,), np.dtype("f8"), "at the step's start: the body's heading at the episode's reset (rad) and the fading net "
                                          "turn since then (rad, [reward] net_turn_window_s); NaN if unknown"),
    }


LATER_STEP_FIELDS = ("start_pose", "heading")
"""Step fields added after logs were first written: a log without them reads them as NaN (unknown),
so its rewards cannot be scored for another task (pipeline/relabel.py)."""


LOG_ATTRS = {
    "kind": "always LOG_KIND",
    "schema_version": "LOG_SCHEMA_VERSION",
    "modelac_version": "package version that wrote the file",
    "robot": "robot name (robots/<robot>/)",
    "robot_digest": "hash of robot.toml",
    "joint_names": "comma-separated joint order",
    "reward_unit": "unit of `steps/reward`: mm (forward, backward), mrad (turn-left, turn-right)",
    "task": "the task `steps/reward` was paid for (modelac_cli/tasks.py); a log without it: forward",
    "poses": "comma-separated bit patterns of the pose set, in action order",
    "pose_names": "comma-separated pose names",
    "pose_margin": "u margin of the poses",
    "poses_digest": "hash of the poses file",
    "obs_dim": "observation dimension J + 4",
    "n_actions": "number of poses",
    "end_reasons": "comma-separated names of end_reason codes",
    "seed": "seed of the first run that wrote the file",
    "policy": "behaviour policy of the first run",
    "command_line": "command line of the first run",
    "config": "JSON of the first run's resolved config",
    "runs": "JSON list, one entry per run that wrote to the file (seed, policy, command line, config, start step)",
    "created_utc": "ISO time of creation",
}

SNAPSHOT_KIND = "snapshot"
SNAPSHOT_SCHEMA_VERSION = 1

SNAPSHOT_ATTRS = {
    "kind": "always SNAPSHOT_KIND",
    "schema_version": "SNAPSHOT_SCHEMA_VERSION",
    "modelac_version": "package version that wrote the file",
    "stage": "the command that wrote it: fit-model, split, plan or train",
    "robot": "robot name, and the robot attributes of the logs (see LOG_ATTRS)",
    "task": "the task its model's rewards and its critic and policy are for (modelac_cli/tasks.py); none: forward",
    "seed": "seed of the command",
    "command_line": "command line",
    "config": "JSON of the resolved config",
    "inputs": "JSON list of {path, sha256, kind} of every input file",
    "created_utc": "ISO time of creation",
}
"""Snapshot root attributes: name -> meaning."""


@dataclass(frozen=True)
class Member:
    """One member of a snapshot group: a dataset (kind "array") or an attribute. Kinds: array (a
    dataset of `ndim` dimensions whose dtype kind is one of `dtypes`), number (a finite number),
    positive (a positive finite number), count (a whole number the file's size bounds), step (a
    whole number), json (JSON text), text, flag (0 or 1), any (an attribute of any value)."""

    kind: str
    meaning: str
    required: bool = False
    ndim: int = 0
    dtypes: str = ""


def array(ndim: int, dtypes: str, meaning: str, *, required: bool = False) -> Member:
    return Member("array", meaning, required, ndim, dtypes)


def attr(kind: str, meaning: str, *, required: bool = False) -> Member:
    return Member(kind, meaning, required)


@dataclass(frozen=True)
class GroupLayout:
    """A snapshot group: what it holds, its members, whether every snapshot has it, and whether it
    takes members not listed (the learner's state_dict, whose keys are the learner's)."""

    meaning: str
    members: dict[str, Member]
    required: bool = False
    open: bool = False


SNAPSHOT_GROUPS = {
    "representation": GroupLayout("the states: representative points and the observation scaling", {
        "points": array(2, "f", "(S, D) representative points, in scaled observation space", required=True),
        "center": array(1, "f", "(D,) observation offset of the scaling z = (x - center) * scale", required=True),
        "scale": array(1, "f", "(D,) observation scale", required=True),
        "poses_u": array(2, "f", "(A, J) action targets in joint coordinates u in [0, 1]", required=True),
        "threshold": attr("positive", "distance above which a new point is created", required=True),
        "init": attr("text", "how the points started: poses, none, or a file name"),
        "prev_pose": attr("flag", "1: the learner's states are the points times the previous pose (train --prev-pose): "
                                  "state s * (A + 1) + p, p the pose commanded last, A before an episode's first step"),
    }, required=True),
    "model": GroupLayout("the transition model as COO triplets (s, a, s2) with their counts and sums", {
        "s": array(1, "iu", "(M,) int64 state", required=True),
        "a": array(1, "iu", "(M,) int64 action", required=True),
        "s2": array(1, "iu", "(M,) int64 next state", required=True),
        "n": array(1, "iu", "(M,) int64 visits of s -> s2 under a, each at least 1", required=True),
        "reward_sum": array(1, "f", "(M,) float64 summed reward of those visits, reward_unit", required=True),
        "duration_sum": array(1, "f", "(M,) float64 summed duration of those visits, s", required=True),
        "n_states": attr("count", "S", required=True),
        "n_actions": attr("count", "A", required=True),
        "untried": attr("text", "rule for untried (s, a): optimistic, self-loop or prior"),
        "prior_count": attr("number", "pseudo-count of the prior rule"),
        "optimistic_reward": attr("any", "reward the optimistic rule assumes, reward_unit; NaN: the model's largest"),
    }, required=True),
    "policy": GroupLayout("an actor: plan, train", {
        "theta": array(2, "f", "(S, A) float64 actor parameters: pi(a|s) = softmax(theta[s] / temperature)", required=True),
        "temperature": attr("positive", "softmax temperature"),
        "source": attr("text", "what made it: plan, modelac, ac or rnd-dp"),
        "greedy_default": attr("flag", "1: evaluate acts greedily unless told otherwise"),
    }),
    "values": GroupLayout("values: plan, train", {
        "V": array(1, "f", "(S,) float64 state values"),
        "Q": array(2, "f", "(S, A) float64 action values (plan, rnd-dp)"),
        "greedy": array(1, "iu", "(S,) int64 greedy action of Q (plan)"),
        "gamma": attr("number", "discount the values were computed with (plan)"),
    }),
    "support": GroupLayout("the data a conservative plan stands on (plan --conservative)", {
        "visits": array(2, "iu", "(S, A) int64 N(s, a): logged transitions from s under a", required=True),
        "supported": array(2, "iu", "(S, A) uint8 1: the plan may choose a in s", required=True),
        "penalty_applied": array(2, "f", "(S, A) float64 penalty / sqrt(N(s, a)) on supported pairs, reward_unit"),
        "penalty": attr("number", "uncertainty penalty K, reward_unit per step"),
        "min_visits": attr("step", "visits a pair needs to be supported"),
        "min_share": attr("number", "share of its state's visits a pair needs to be supported"),
        "followed": array(2, "iu", "(S, A) int64 plan --follow: the followed log's last steps from s under a (the planned action is their most taken where any)"),
        "follow_last": attr("number", "plan --follow: the share of each state's visits in the log, its last, followed"),
    }),
    "learner": GroupLayout("the learner's state_dict for train --resume (a population's too): arrays are datasets, the rest attributes", {}, open=True),
    "progress": GroupLayout("where a train run stood: train --resume continues from it", {
        "step": attr("step", "decision steps taken", required=True),
        "episode": attr("step", "episode id of the last step taken"),
        "rng_state": attr("json", "JSON of the action sampler's bit-generator state; null for SB3", required=True),
        "robot_time_s": attr("number", "robot time of the run so far, s"),
        "curve": attr("json", "JSON list of the learning-curve rows so far", required=True),
        "curve_state": attr("json", "JSON of the curve recorder's exact running totals"),
        "last_pose": attr("step", "train --prev-pose: the pose commanded last in the episode under way (A: none yet)"),
    }),
    "history": GroupLayout("split rounds", {
        "rounds": attr("json", "JSON list, per round: states, score, log-likelihoods"),
        "score": attr("text", "the split score"),
        "splits_asked": attr("step", "splits asked for"),
        "splits_done": attr("step", "splits made"),
        "n_states_before": attr("step", "states before splitting"),
    }),
    "sb3": GroupLayout("a Stable-Baselines3 model (train --method ppo|dqn|a2c)", {
        "zip": array(1, "u", "(B,) uint8 the model's SB3 zip file", required=True),
        "algo": attr("text", "ppo, dqn or a2c", required=True),
        "sb3_version": attr("text", "stable-baselines3 version that saved it"),
        "greedy_default": attr("flag", "1: evaluate acts greedily unless told otherwise"),
        "settings": attr("json", "JSON of the SB3 constructor settings"),
    }),
}
"""Snapshot (kind "snapshot"), written by fit-model, split, plan and train, atomically (a temporary
file, then a rename): root attributes SNAPSHOT_ATTRS, and these groups, each of datasets and
attributes. The writer refuses a group or member not listed here (store/snapshot.write_snapshot);
the reader checks every member listed (snapshot._check)."""
