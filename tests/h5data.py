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
