"""train --init-policy from a plan on previous-pose states: the default learner (ac with the
previous-pose bias) starts from the plan's theta split into its point and previous-pose tables
(core/bias_tables.split_tables), weighted by the plan model's visits per state; on the crawler."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from modelac_cli.backends.spec import load_robot
from modelac_cli.core.actor import softmax_rows
from modelac_cli.core.bias_tables import PLAN_DEPTH, below_best, split_tables
from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.fit_model import FitConfig, fit_model
from modelac_cli.pipeline.train.config import train_config
from modelac_cli.pipeline.train.learner_setup import new_learner
from modelac_cli.store.snapshot import read_snapshot
from tests.conftest import assert_one_line_error, run_modelac

SPEC = load_robot("crawler")
A = SPEC.poses.n_actions
P = A + 1


@pytest.fixture(scope="module")
def models(random_log, tmp_path_factory):
    """The random log fitted at 13 states plainly and with the previous pose (the same points),
    and a conservative plan of the previous-pose model."""
    folder = tmp_path_factory.mktemp("start")
    plain, prev, plan = folder / "m13.h5", folder / "m13p.h5", folder / "plan.h5"
    fit_model(FitConfig(logs=(str(random_log),), out=str(plain), states=13))
    fit_model(FitConfig(logs=(str(random_log),), out=str(prev), states=13, prev_pose=True))
    assert run_modelac("plan", prev, "--conservative", "--out", plan).returncode == 0
    return plain, prev, plan


def with_theta(plan, theta, path):
    """A copy of the plan snapshot whose policy is `theta`."""
    path.write_bytes(plan.read_bytes())
    with h5py.File(path, "r+") as f:
        f["policy/theta"][...] = theta
    return path


def test_both_fits_have_the_same_points(models):
    plain, prev, _ = models
    np.testing.assert_array_equal(read_snapshot(plain).groups["representation"]["points"],
                                  read_snapshot(prev).groups["representation"]["points"])


def test_an_additive_plan_comes_back_as_the_actors_policy_exactly(models, tmp_path):
    """theta[s P + p] = point[s] + prev[p] drawn at random (no preference PLAN_DEPTH below its
    row's best): the actor's two tables sum back to it on every state up to each row's mean (all
    13 points and all A + 1 poses before are visited in 2000 random steps), so its policy is the
    plan's softmax; the split puts prev's visit-weighted mean at zero."""
    plain, prev_model, plan = models
    rng = np.random.default_rng(3)
    point, prev = rng.normal(0, 0.5, (13, A)), rng.normal(0, 0.5, (P, A))
    theta = (point[:, None, :] + prev[None, :, :]).reshape(-1, A)
    assert (theta.max(axis=1) - theta.min(axis=1)).max() < PLAN_DEPTH
    additive = with_theta(plan, theta, tmp_path / "additive.h5")
    learner, rep = new_learner(train_config(model=str(plain), init_policy=str(additive)), SPEC)
    assert learner.prev_pose_bias and rep.prev_pose and learner.actor.theta.shape == theta.shape
    np.testing.assert_allclose(learner.actor.theta, theta - theta.mean(axis=1, keepdims=True), atol=1e-9)
    np.testing.assert_allclose(learner.actor.pi, softmax_rows(theta, learner.actor.tau), atol=1e-12)
    visits = snapshots.load_model(read_snapshot(prev_model)).visits().sum(axis=1).reshape(13, P)
    assert (visits.sum(axis=1) > 0).all() and (visits.sum(axis=0) > 0).all()
    np.testing.assert_allclose(visits.sum(axis=0) @ learner.actor.prev, 0.0, atol=1e-8)
    # --init-scale: pi ~ plan^scale, i.e. the preferences scaled
    half, _ = new_learner(train_config(model=str(plain), init_policy=str(additive), init_scale=0.5), SPEC)
    np.testing.assert_allclose(half.actor.theta, 0.5 * (theta - theta.mean(axis=1, keepdims=True)), atol=1e-9)


def test_a_conservative_plan_starts_the_tables_split_by_its_visits(models):
    """The conservative plan's theta is not additive, and its unsupported actions sit 20 below:
    the start is split_tables of it floored at PLAN_DEPTH below each row's best, weighted by the
    visits of each (point, pose before) state of the plan's model."""
    plain, _, plan = models
    snap = read_snapshot(plan)
    theta = snap.groups["policy"]["theta"]
    weights = snapshots.load_model(snap).visits().sum(axis=1)
    assert (theta.max(axis=1, keepdims=True) - theta).max() >= 20.0  # the unsupported actions
    floored = np.maximum(theta - theta.max(axis=1, keepdims=True), -PLAN_DEPTH)
    want_point, want_prev = split_tables(floored - floored.mean(axis=1, keepdims=True), P, weights)
    learner, _ = new_learner(train_config(model=str(plain), init_policy=str(plan)), SPEC)
    np.testing.assert_allclose(learner.actor.point, want_point, atol=1e-12)
    np.testing.assert_allclose(learner.actor.prev, want_prev, atol=1e-12)
    unweighted, _ = split_tables(below_best(theta), P)
    assert not np.allclose(unweighted, want_point)  # the weights matter


def test_train_starts_from_the_plan_on_the_crawler(models, tmp_path):
    """The command line: a 20-step run at a learning rate too small to move the tables ends with
    the tables of the planned start; the snapshot records the plan as an input."""
    plain, _, plan = models
    out = tmp_path / "run"
    result = run_modelac("train", "--model", plain, "--init-policy", plan, "--steps", 20, "--alpha", "1e-12", "--seed", 0, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    snap = read_snapshot(out / "snapshot.h5")
    plan_snap = read_snapshot(plan)
    want_point, want_prev = split_tables(below_best(plan_snap.groups["policy"]["theta"]), P, snapshots.load_model(plan_snap).visits().sum(axis=1))
    learner = snap.groups["learner"]
    n = want_point.shape[0]
    np.testing.assert_allclose(learner["bias_point"][:n], want_point, atol=1e-6)
    np.testing.assert_allclose(learner["bias_prev"], want_prev, atol=1e-6)
    assert str(plan) in snap.attrs["inputs"]


def test_init_scale_is_checked(models, tmp_path):
    """--init-scale (lab train, a --config key; reuse's own option) needs an --init-policy and is >= 0."""
    plain, _, plan = models
    assert_one_line_error(run_modelac("lab", "train", "--init-scale", "0.5", "--steps", 5, "--out", tmp_path / "t"), "--init-scale", "--init-policy")
    assert_one_line_error(run_modelac("lab", "train", "--model", plain, "--init-policy", plan, "--init-scale", "-1", "--steps", 5, "--out", tmp_path / "t"),
                          "--init-scale")
    assert not any(tmp_path.iterdir())
