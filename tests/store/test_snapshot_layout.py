"""The snapshot layout table (store/schema.SNAPSHOT_GROUPS) is what the writer and the reader both
go by: the writer refuses a member the table does not list, the reader one that lacks a member the
table requires, or holds one of another kind, each in one line naming group and member."""

import h5py
import numpy as np
import pytest

from modelac_cli.errors import InputError
from modelac_cli.store import schema
from modelac_cli.store.snapshot import read_snapshot, write_snapshot

GROUPS = {
    "representation": {"points": np.zeros((2, 12)), "center": np.zeros(12), "scale": np.ones(12), "poses_u": np.zeros((8, 8)), "threshold": 2.0, "init": "poses", "prev_pose": 0},
    "model": {k: np.zeros(1, np.int64) for k in ("s", "a", "s2")} | {"n": np.ones(1, np.int64), "reward_sum": np.zeros(1), "duration_sum": np.ones(1),
                                                                       "n_states": 2, "n_actions": 8, "untried": "optimistic", "prior_count": 1.0, "optimistic_reward": np.nan},
    "policy": {"theta": np.zeros((2, 8)), "temperature": 1.0, "source": "plan", "greedy_default": 1},
    "values": {"V": np.zeros(2), "Q": np.zeros((2, 8)), "greedy": np.zeros(2, np.int64), "gamma": 0.9},
    "learner": {"anything": np.zeros(3), "method": "modelac"},
    "progress": {"step": 10, "episode": 0, "rng_state": "{}", "robot_time_s": 1.5, "curve": "[]", "curve_state": "null", "last_pose": 8},
    "history": {"rounds": "[]", "score": "loglik", "splits_asked": 1, "splits_done": 0, "n_states_before": 2},
}
ATTRS = {"config": "{}", "inputs": "[]"}
REQUIRED = [(g, k) for g, layout in schema.SNAPSHOT_GROUPS.items() if g in GROUPS for k, m in layout.members.items() if m.required]


def test_a_snapshot_with_every_member_the_table_lists_reads_back(tmp_path):
    listed = {g: set(layout.members) for g, layout in schema.SNAPSHOT_GROUPS.items() if not layout.open}
    assert all(set(GROUPS[g]) == listed[g] for g in GROUPS if g in listed), "GROUPS here should hold every listed member"
    snap = read_snapshot(write_snapshot(tmp_path / "s.h5", ATTRS, GROUPS))
    assert set(snap.groups) == set(GROUPS)
    assert snap.groups["values"]["greedy"].dtype.kind == "i" and snap.groups["progress"]["step"] == 10


@pytest.mark.parametrize("group,key", [("model", "visits"), ("policy", "theta_old"), ("weights", "w")])
def test_the_writer_refuses_what_the_table_does_not_list(tmp_path, group, key):
    groups = {**GROUPS, group: {**GROUPS.get(group, {}), key: np.zeros(2)}}
    with pytest.raises(ValueError, match="SNAPSHOT_GROUPS"):
        write_snapshot(tmp_path / "s.h5", ATTRS, groups)
    assert not (tmp_path / "s.h5").exists()


def test_the_writer_refuses_an_attribute_the_table_has_as_a_dataset(tmp_path):
    with pytest.raises(ValueError, match="values/V"):
        write_snapshot(tmp_path / "s.h5", ATTRS, {**GROUPS, "values": {"V": 0.5}})


@pytest.mark.parametrize("group,key", REQUIRED, ids=[f"{g}/{k}" for g, k in REQUIRED])
def test_the_reader_refuses_a_snapshot_without_a_required_member(tmp_path, group, key):
    path = write_snapshot(tmp_path / "s.h5", ATTRS, GROUPS)
    with h5py.File(path, "r+") as f:
        if key in f[group]:
            del f[group][key]
        else:
            del f[group].attrs[key]
    with pytest.raises(InputError, match=f"lacks {group}/{key}"):
        read_snapshot(path)


@pytest.mark.parametrize("group,key,value", [("progress", "rng_state", "{not json"), ("policy", "greedy_default", 2),
                                             ("history", "splits_done", -1), ("representation", "init", 3)])
def test_the_reader_checks_each_attribute_by_its_kind_in_the_table(tmp_path, group, key, value):
    path = write_snapshot(tmp_path / "s.h5", ATTRS, GROUPS)
    with h5py.File(path, "r+") as f:
        f[group].attrs[key] = value
    with pytest.raises(InputError, match=key):
        read_snapshot(path)
