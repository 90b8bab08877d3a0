"""What an HDF5 file holds, for comparing two files field by field in tests."""

from __future__ import annotations

import h5py
import numpy as np


def datasets(path) -> dict[str, np.ndarray]:
    """Every dataset of the file: '/group/name' -> array."""
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return out


def group_attrs(path) -> dict[str, object]:
    """Every attribute of every group below the root: 'group@key' -> value."""
    out = {}
    with h5py.File(path, "r") as f:
        def visit(name, obj):
            if isinstance(obj, h5py.Group):
                for key, value in obj.attrs.items():
                    out[f"{name}@{key}"] = value
        f.visititems(visit)
    return out


def assert_same_datasets(a, b, *, attrs: bool = True) -> None:
    """Same dataset names, shapes, dtypes and exact values (NaN equal to NaN); with attrs, the
    group attributes too (root attributes hold paths and times and are not compared)."""
    da, db = datasets(a), datasets(b)
    assert sorted(da) == sorted(db)
    assert da, f"{a} holds no datasets"
    for name in da:
        assert da[name].dtype == db[name].dtype, name
        np.testing.assert_array_equal(da[name], db[name], err_msg=name)
    if attrs:
        ga, gb = group_attrs(a), group_attrs(b)
        assert sorted(ga) == sorted(gb)
        for key in ga:
            np.testing.assert_array_equal(ga[key], gb[key], err_msg=key)


def differs(a, b) -> bool:
    """True when some dataset of a and b differs (or they hold different datasets)."""
    da, db = datasets(a), datasets(b)
    if sorted(da) != sorted(db):
        return True
    return any(da[k].shape != db[k].shape or not np.array_equal(da[k], db[k], equal_nan=True) for k in da)


def write_random_log(path, n_steps: int = 300, seed: int = 0, robot: str = "crawler"):
    """A log of `n_steps` random steps that no robot made (a fixture for readers and commands):
    random poses, joints anywhere in range, touch bits at random; obs_t = next_obs_t-1."""
    from modelac_cli.backends.spec import END_REASONS, N_TOUCH, load_robot
    from modelac_cli.pipeline.rollout import open_log

    spec = load_robot(robot)
    rng = np.random.default_rng(seed)
    x = np.concatenate([spec.u_to_angle(rng.random((n_steps + 1, spec.n_joints))),
                        rng.integers(0, 2, (n_steps + 1, N_TOUCH)).astype(np.float64)], axis=1)
    action = rng.integers(spec.poses.n_actions, size=n_steps).astype(np.int32)
    duration = rng.uniform(0.05, 0.5, n_steps)
    steps = {
        "obs": x[:-1], "next_obs": x[1:], "action": action, "target_u": spec.poses.targets_u[action],
        "reward": rng.normal(1.0, 5.0, n_steps), "duration_s": duration,
        "end_reason": rng.integers(len(END_REASONS), size=n_steps).astype(np.int8),
        "touch": x[1:, -N_TOUCH:].astype(np.int8), "body_pose": np.tile([0, 0, 0, 0, 0, 0, 1.0], (n_steps, 1)),
        "wall_time": 1.7e9 + np.cumsum(duration), "robot_time_s": np.cumsum(duration),
        "episode": np.zeros(n_steps, np.int32), "substeps": np.full(n_steps, 60, np.int32),
    }
    with open_log(path, spec, {"seed": seed, "policy": "random", "command_line": "tests", "config": {}}) as writer:
        if n_steps:
            writer.add_batch(**steps)
    return path
