"""fit-model, plan, train and evaluate through the real command line: evaluate's report,
collect --policy SNAPSHOT, and every refusal (exit 2, one line, nothing left behind)."""

import json
import shutil

import h5py
import numpy as np
import pytest

from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import FitConfig, fit_model
from modelac_cli.pipeline.plan import PlanConfig, plan
from modelac_cli.pipeline.train.loop import TrainConfig, train
from modelac_cli.store.episode_log import read_log
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import assert_one_line_error
from tests.conftest import run_modelac

EVALUATE_KEYS = {"forward_speed_mm_s", "min", "max", "trials", "n_states"}


@pytest.fixture(scope="module")
def files(random_log, tmp_path_factory):
    """Good inputs (a log, a fitted model, a plan, a trained run) and bad ones of every kind."""
    d = tmp_path_factory.mktemp("inputs")
    f = {"log": random_log, "model": d / "m13.h5", "plan": d / "plan.h5", "run": d / "run"}
    fit_model(FitConfig(logs=(str(random_log),), out=str(f["model"]), states=13))
    plan(PlanConfig(model=str(f["model"]), out=str(f["plan"])))
    train(TrainConfig(model=str(f["model"]), steps=100, seed=0, out=str(f["run"])))
    f["trained"] = f["run"] / "snapshot.h5"

    f["text"] = d / "notes.txt"
    f["text"].write_text("not hdf5\n")
    f["foreign"] = d / "foreign.h5"
    with h5py.File(f["foreign"], "w") as h:
        h["data"] = np.arange(10)
    for name in ("log", "plan"):
        data = f[name].read_bytes()
        f[f"truncated_{name}"] = d / f"truncated-{name}.h5"
        f[f"truncated_{name}"].write_bytes(data[: len(data) // 2])

    f["nan_plan"] = d / "nan-plan.h5"
    shutil.copy(f["plan"], f["nan_plan"])
    with h5py.File(f["nan_plan"], "r+") as h:
        q = h["values/Q"][()]
        q[7, 2] = np.nan
        h["values/Q"][...] = q
    f["nan_log"] = d / "nan-log.h5"
    shutil.copy(random_log, f["nan_log"])
    with h5py.File(f["nan_log"], "r+") as h:
        h["steps/next_obs"][42, 3] = np.nan

    # points, center and scale consistently 10 wide: a snapshot of some other, 10-dimensional robot
    f["narrow_plan"] = d / "narrow-plan.h5"
    shutil.copy(f["plan"], f["narrow_plan"])
    with h5py.File(f["narrow_plan"], "r+") as h:
        for key in ("points", "center", "scale"):
            value = h[f"representation/{key}"][()]
            del h[f"representation/{key}"]
            h[f"representation/{key}"] = value[..., :10]
    # points 14 wide, center and scale 12: a damaged snapshot
    f["wide_plan"] = d / "wide-plan.h5"
    shutil.copy(f["plan"], f["wide_plan"])
    with h5py.File(f["wide_plan"], "r+") as h:
        value = h["representation/points"][()]
        del h["representation/points"]
        h["representation/points"] = np.concatenate([value, value[:, :2]], axis=1)
    # a log whose observations are 10 wide
    f["narrow_log"] = d / "narrow-log.h5"
    shutil.copy(random_log, f["narrow_log"])
    with h5py.File(f["narrow_log"], "r+") as h:
        h.attrs["obs_dim"] = 10
        for key in ("obs", "next_obs"):
            value = h[f"steps/{key}"][()]
            del h[f"steps/{key}"]
            h[f"steps/{key}"] = value[:, :10]
    return f


# --- evaluate and collect --policy ------------------------------------------------------------


def test_evaluate_json_and_same_seed_same_numbers(files):
    args = ["evaluate", files["trained"], "--steps", 40, "--trials", 2, "--json"]
    first, second = run_modelac(*args, "--seed", 3), run_modelac(*args, "--seed", 3)
    assert first.returncode == 0 and second.returncode == 0, first.stderr
    a, b = json.loads(first.stdout), json.loads(second.stdout)
    assert EVALUATE_KEYS <= a.keys()
    assert a["trials"] == 2 and a["n_states"] == read_snapshot(files["trained"]).n_states
    assert a["min"] <= a["forward_speed_mm_s"] <= a["max"]
    assert a["min"] == min(a["per_trial_mm_s"]) and a["max"] == max(a["per_trial_mm_s"])
    np.testing.assert_allclose(a["forward_speed_mm_s"], np.mean(a["per_trial_mm_s"]))
    for key in ("forward_speed_mm_s", "min", "max", "per_trial_mm_s"):
        assert a[key] == b[key], key
    other = json.loads(run_modelac(*args, "--seed", 4).stdout)
    assert other["per_trial_mm_s"] != a["per_trial_mm_s"]


def test_evaluate_a_plan_is_greedy(files):
    result = run_modelac("evaluate", files["plan"], "--steps", 30, "--trials", 1, "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["greedy"] is True and info["n_states"] == 13 and info["trials"] == 1


def test_evaluate_refuses_a_snapshot_without_a_policy(files):
    assert_one_line_error(run_modelac("evaluate", files["model"], "--steps", 5, "--trials", 1), "no policy")


def test_collect_with_a_snapshot_policy_follows_it(files, tmp_path):
    out = tmp_path / "greedy.h5"
    result = run_modelac("collect", "--policy", files["plan"], "--steps", 60, "--seed", 0, "--out", out)
    assert result.returncode == 0, result.stderr
    log = read_log(out)
    assert log.n_steps == 60
    snap = read_snapshot(files["plan"])
    rep = snapshots.load_representation(snap)
    greedy = snap.groups["values"]["greedy"]
    states = [rep.state(obs, grow=False)[0] for obs in log.steps["obs"]]
    np.testing.assert_array_equal(log.steps["action"], greedy[states])  # a plan is followed greedily
    assert len(set(log.steps["action"].tolist())) > 1


# --- refusals ---------------------------------------------------------------------------------

BAD_SNAPSHOTS = [
    ("log", "not a snapshot"),
    ("text", "not an HDF5 file"),
    ("truncated_plan", "truncated"),
    ("foreign", "not a modelac file"),
    ("nan_plan", "Q holds NaN"),
    ("narrow_plan", "10 dimensions"),
    ("wide_plan", "dimensions disagree"),
]
BAD_LOGS = [
    ("model", "not an experience log"),
    ("text", "not an HDF5 file"),
    ("truncated_log", "truncated"),
    ("foreign", "not a modelac file"),
    ("nan_log", "next_obs holds NaN or infinite values (first at row 42)"),
    ("narrow_log", "dimensions"),
]


def listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def refused(tmp_path, *args, needle):
    """Run a command that must refuse; nothing may appear in tmp_path (where outputs go)."""
    before = listing(tmp_path)
    assert_one_line_error(run_modelac(*args), needle)
    assert listing(tmp_path) == before


@pytest.mark.parametrize("bad, needle", BAD_LOGS, ids=[b for b, _ in BAD_LOGS])
def test_fit_model_refuses_bad_logs(files, tmp_path, bad, needle):
    refused(tmp_path, "fit-model", files[bad], "--out", tmp_path / "m.h5", needle=needle)


@pytest.mark.parametrize("bad, needle", BAD_SNAPSHOTS, ids=[b for b, _ in BAD_SNAPSHOTS])
def test_plan_refuses_bad_snapshots(files, tmp_path, bad, needle):
    refused(tmp_path, "plan", files[bad], "--out", tmp_path / "p.h5", needle=needle)


@pytest.mark.parametrize("bad, needle", BAD_SNAPSHOTS, ids=[b for b, _ in BAD_SNAPSHOTS])
def test_evaluate_refuses_bad_snapshots(files, tmp_path, bad, needle):
    refused(tmp_path, "evaluate", files[bad], "--steps", 5, "--trials", 1, needle=needle)


@pytest.mark.parametrize("bad, needle", BAD_SNAPSHOTS, ids=[b for b, _ in BAD_SNAPSHOTS])
def test_train_refuses_bad_model_snapshots(files, tmp_path, bad, needle):
    refused(tmp_path, "train", "--model", files[bad], "--steps", 5, "--out", tmp_path / "run", needle=needle)


@pytest.mark.parametrize("bad, needle", [("log", "not a snapshot"), ("nan_plan", "NaN"), ("model", "no policy")])
def test_train_refuses_bad_init_policies(files, tmp_path, bad, needle):
    refused(tmp_path, "train", "--model", files["model"], "--init-policy", files[bad], "--steps", 5, "--out", tmp_path / "run", needle=needle)


@pytest.mark.parametrize("bad, needle", BAD_LOGS, ids=[b for b, _ in BAD_LOGS])
def test_train_replay_refuses_bad_logs(files, tmp_path, bad, needle):
    refused(tmp_path, "train", "--replay", files[bad], "--out", tmp_path / "run", needle=needle)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--states", "0"], "--states must be positive"),
        (["--threshold", "-1"], "--threshold must be positive"),
        (["--threshold", "0"], "--threshold must be positive"),
        (["--states", "13", "--threshold", "2"], "not both"),
        (["--states", "100000"], "no threshold gives exactly 100000 states"),
        (["--untried", "maybe"], "--untried must be one of"),
        (["--states", "many"], "--states"),
    ],
)
def test_fit_model_refuses_nonsense_options(files, tmp_path, args, needle):
    refused(tmp_path, "fit-model", files["log"], "--out", tmp_path / "m.h5", *args, needle=needle)


@pytest.mark.parametrize(
    "args, needle",
    [(["--gamma", "1.5"], "--gamma must be in [0, 1)"), (["--gamma", "-0.1"], "--gamma"), (["--temperature", "0"], "--temperature must be positive")],
)
def test_plan_refuses_nonsense_options(files, tmp_path, args, needle):
    refused(tmp_path, "plan", files["model"], "--out", tmp_path / "p.h5", *args, needle=needle)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["--method", "foo"], "--method must be one of"),
        (["--steps", "0"], "--steps must be positive"),
        (["--gamma", "1.5"], "--gamma must be in [0, 1)"),
        (["--threshold", "-1"], "--threshold must be positive"),
        (["--alpha", "0"], "--alpha must be positive"),
        (["--lambda", "2"], "--lambda must be in [0, 1]"),
        (["--freeze-states"], "--freeze-states needs --model"),
        (["--checkpoint-every", "0"], "--checkpoint-every"),
    ],
)
def test_train_refuses_nonsense_options(tmp_path, args, needle):
    """(--threshold and --lambda are settings train leaves to config files and `lab train`.)"""
    command = ("lab", "train") if args[0] in ("--threshold", "--lambda") else ("train",)
    refused(tmp_path, *command, "--out", tmp_path / "run", *args, needle=needle)


@pytest.mark.parametrize("args, needle", [(["--steps", "0"], "--steps must be positive"), (["--trials", "0"], "--trials"), (["--robot", "real4leg"], "not 'real4leg'")])
def test_evaluate_refuses_nonsense_options(files, tmp_path, args, needle):
    refused(tmp_path, "evaluate", files["plan"], *args, needle=needle)


def test_missing_output_folder_is_refused(files, tmp_path):
    missing = tmp_path / "nowhere"
    refused(tmp_path, "fit-model", files["log"], "--out", missing / "m.h5", needle="does not exist")
    refused(tmp_path, "plan", files["model"], "--out", missing / "p.h5", needle="does not exist")
    refused(tmp_path, "train", "--steps", 5, "--out", missing / "run", needle="does not exist")
    refused(tmp_path, "train", "--replay", files["run"] / "log.h5", "--out", missing / "run", needle="does not exist")


def test_train_refuses_an_existing_run_folder(files, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "keep.txt").write_text("mine\n")
    refused(tmp_path, "train", "--steps", 5, "--out", run, needle="already exists and is not empty")
    refused(tmp_path, "train", "--replay", files["run"] / "log.h5", "--out", run, needle="already exists and is not empty")
    assert (run / "keep.txt").read_text() == "mine\n"


def test_resume_refuses_a_folder_that_is_not_a_run(tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    refused(tmp_path, "train", "--resume", "--out", empty, needle="not a train run folder")
    stray = tmp_path / "stray"
    stray.mkdir()
    (stray / "notes.txt").write_text("x\n")
    refused(tmp_path, "train", "--resume", "--out", stray, needle="not a train run folder")
    refused(tmp_path, "train", "--resume", "--out", tmp_path / "missing", needle="not a train run folder")
    damaged = tmp_path / "damaged"
    damaged.mkdir()
    (damaged / "config.json").write_text("{ not json")
    refused(tmp_path, "train", "--resume", "--out", damaged, needle="damaged run config")
