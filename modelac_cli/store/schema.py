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
        "reward": ((), np.dtype("f8"), "forward travel during the step, in the file's reward_unit"),
        "duration_s": ((), np.dtype("f8"), "robot time the step took, s"),
        "end_reason": ((), np.dtype("i1"), "why the step ended: index into attribute end_reasons"),
        "touch": ((4,), np.dtype("i1"), "debounced foot-touch bits after the step, 1 = touching"),
        "body_pose": ((7,), np.dtype("f8"), "body x y z (m) and quaternion x y z w after the step; NaN if unknown"),
        "wall_time": ((), np.dtype("f8"), "wall clock at the end of the step, s since the Unix epoch"),
        "robot_time_s": ((), np.dtype("f8"), "robot time since the episode's reset at the end of the step, s"),
        "episode": ((), np.dtype("i4"), "episode id, counting from 0 over the whole file"),
        "substeps": ((), np.dtype("i4"), "physics or control ticks the step took"),
    }


LOG_ATTRS = {
    "kind": "always LOG_KIND",
    "schema_version": "LOG_SCHEMA_VERSION",
    "modelac_version": "package version that wrote the file",
    "robot": "robot name (robots/<robot>/)",
    "robot_digest": "hash of robot.toml",
    "joint_names": "comma-separated joint order",
    "reward_unit": "unit of `steps/reward`, mm by default",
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

# Snapshot (kind "snapshot"): written by fit-model, split, plan and train, atomically (temporary
# file, then rename). Root attributes: SNAPSHOT_ATTRS. Groups, each a dict of datasets and
# attributes (SNAPSHOT_GROUPS); `representation` and `model` are always present.
SNAPSHOT_ATTRS = {
    "kind": "always SNAPSHOT_KIND",
    "schema_version": "SNAPSHOT_SCHEMA_VERSION",
    "modelac_version": "package version that wrote the file",
    "stage": "the command that wrote it: fit-model, split, plan or train",
    "robot": "robot name, and the robot attributes of the logs (see LOG_ATTRS)",
    "seed": "seed of the command",
    "command_line": "command line",
    "config": "JSON of the resolved config",
    "inputs": "JSON list of {path, sha256, kind} of every input file",
    "created_utc": "ISO time of creation",
}

SNAPSHOT_GROUPS = {
    "representation": {
        "points": "(S, D) float64 representative points, in scaled observation space",
        "center": "(D,) float64 observation offset of the scaling z = (x - center) * scale",
        "scale": "(D,) float64 observation scale",
        "poses_u": "(A, J) float64 action targets in joint coordinates",
        "@threshold": "distance above which a new point is created",
        "@init": "how the points started: poses, none, or a file name",
    },
    "model": {
        "s": "(M,) int64 COO triplets of the transition model: state",
        "a": "(M,) int64 action",
        "s2": "(M,) int64 next state",
        "n": "(M,) int64 visits of s -> s2 under a",
        "reward_sum": "(M,) float64 summed reward of those visits, reward_unit",
        "duration_sum": "(M,) float64 summed duration, s",
        "@n_states": "S",
        "@n_actions": "A",
        "@untried": "rule for untried (s, a)",
    },
    "policy": {"theta": "(S, A) float64 actor parameters", "@temperature": "softmax temperature"},
    "values": {"V": "(S,) float64 state values", "Q": "(S, A) float64 action values (plan)"},
    "learner": {"*": "the learner's state_dict for train --resume: arrays and scalar attributes"},
    "history": {"*": "split rounds: state, score, log-likelihoods per round"},
}
