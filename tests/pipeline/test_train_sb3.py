"""train --method ppo|dqn|a2c on the crawler with tiny budgets (marked `baselines`: needs
stable-baselines3 and torch, run by `make test-baselines`): the log holds every step the learner
took, `inspect`, `evaluate`, `collect --policy` and `experiment` read the run, same seed gives the
same log, the robot-time budget stops the run like the other methods'. One unmarked test: without
the extra, the methods fail with one line."""

import json
import subprocess
import sys

import numpy as np
import pytest

from modelac_cli.pipeline import snapshots
from modelac_cli.pipeline.pictures.curve import read_curve
from modelac_cli.store.episode_log import read_log
from tests.conftest import REPO, assert_one_line_error, run_modelac

baselines = pytest.mark.baselines


def train_cli(out, *args):
    result = run_modelac("train", "--robot", "crawler", "--out", out, "--json", *args)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout)


@pytest.fixture(scope="module")
def ppo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sb3") / "ppo"
    return out, train_cli(out, "--method", "ppo", "--steps", 300, "--checkpoint-every", 100, "--seed", 3)


@baselines
def test_a_short_ppo_run_writes_a_log_inspect_reads(ppo_run):
    out, summary = ppo_run
    assert summary["steps"] == 300
    assert {p.name for p in out.iterdir()} >= {"config.json", "log.h5", "snapshot.h5", "sb3_model.zip", "curve.csv", "curve.png", "checkpoints"}
    info = json.loads(run_modelac("inspect", out / "log.h5", "--json").stdout)
    assert info["n_steps"] == 300 and info["policy"] == "train:ppo" and info["robot"] == "crawler"
    log = read_log(out / "log.h5")
    st = log.steps
    np.testing.assert_array_equal(st["next_obs"][:-1], st["obs"][1:])  # one unbroken episode: every step is there
    assert summary["robot_time_s"] == pytest.approx(st["duration_s"].sum())
    assert summary["train_reward_per_s"] == pytest.approx(st["reward"].sum() / st["duration_s"].sum())
    snap = snapshots.read(out / "snapshot.h5")
    assert int(snap.groups["model"]["n"].sum()) == 300  # the counted model holds every logged step
    assert snap.groups["sb3"]["algo"] == "ppo"
    assert json.loads(run_modelac("inspect", out / "snapshot.h5", "--json").stdout)["sb3_algo"] == "ppo"
    assert [int(r["step"]) for r in read_curve(out / "curve.csv")] == [100, 200, 300]
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["step-0000100.h5", "step-0000200.h5", "step-0000300.h5"]


@baselines
def test_evaluate_and_collect_run_the_stored_model(ppo_run, tmp_path):
    out, _ = ppo_run
    runs = [json.loads(run_modelac("evaluate", out / "snapshot.h5", "--steps", 30, "--trials", 2, "--seed", 1, "--json").stdout) for _ in range(2)]
    assert runs[0]["trials"] == 2 and runs[0]["greedy"] is False
    assert runs[0]["per_trial_mm_s"] == runs[1]["per_trial_mm_s"]  # the trial seed fixes the draws
    greedy = json.loads(run_modelac("evaluate", out / "checkpoints" / "step-0000100.h5", "--steps", 30, "--trials", 1, "--greedy", "--json").stdout)
    assert greedy["greedy"] is True
    collected = tmp_path / "by-ppo.h5"
    result = run_modelac("collect", "--policy", out / "snapshot.h5", "--steps", 20, "--out", collected)
    assert result.returncode == 0, result.stderr
    assert read_log(collected).n_steps == 20


@baselines
def test_same_seed_gives_the_same_log(ppo_run, tmp_path):
    out, _ = ppo_run
    again = tmp_path / "again"
    train_cli(again, "--method", "ppo", "--steps", 300, "--checkpoint-every", 100, "--seed", 3)
    a, b = read_log(out / "log.h5").steps, read_log(again / "log.h5").steps
    for key in a:
        if key != "wall_time":
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert (out / "curve.csv").read_text() == (again / "curve.csv").read_text()


@baselines
@pytest.mark.parametrize("method", ["dqn", "a2c"])
def test_dqn_and_a2c_stop_at_the_robot_time_budget(method, tmp_path):
    out = tmp_path / method
    summary = train_cli(out, "--method", method, "--steps", 100000, "--minutes", 0.1, "--episode-steps", 40, "--seed", 0)
    st = read_log(out / "log.h5").steps
    assert summary["robot_time_s"] >= 6.0 > summary["robot_time_s"] - st["duration_s"][-1]  # the step that crossed 6 s was the last
    lengths = np.bincount(st["episode"])  # --episode-steps resets the robot (a new episode), as in collect
    ended_by_fall = st["end_reason"][np.cumsum(lengths) - 1] == 4
    assert lengths.max() <= 40 and np.all((lengths[:-1] == 40) | ended_by_fall[:-1]) and len(lengths) >= summary["steps"] // 40
    ev = json.loads(run_modelac("evaluate", out / "snapshot.h5", "--steps", 20, "--trials", 1, "--json").stdout)
    assert ev["greedy"] is (method == "dqn")


@baselines
def test_an_experiment_trial_runs_ppo(tmp_path):
    from modelac_cli.pipeline.experiment.trial import run_trial

    payload = {"id": "train-n13-ppo-s0", "kind": "train", "seed": 0, "method": "ppo", "states": 13, "minutes": 0.05, "curve_points": 2,
               "train": {}, "robot": "crawler", "random_steps": 300, "data_seed": 1000, "eval_steps": 20, "eval_trials": 1}
    result = run_trial(payload, work_dir=str(tmp_path / "trial"))["result"]
    assert result["train"]["robot_time_s"] >= 3.0 and result["train"]["n_states"] == 13
    assert result["curve"][-1]["fraction"] == 1.0 and np.isfinite(result["final"]["speed_mm_s"])


@baselines
def test_refusals_for_what_sb3_runs_cannot_do(ppo_run, tmp_path):
    assert_one_line_error(run_modelac("lab", "train", "--method", "dqn", "--gamma-per-s", 0.5, "--out", tmp_path / "g"), "--gamma-per-s")
    out, _ = ppo_run
    assert_one_line_error(run_modelac("train", "--resume", "--out", out), "--resume")
    assert_one_line_error(run_modelac("train", "--replay", out / "log.h5", "--out", tmp_path / "r"), "--replay")
    assert_one_line_error(run_modelac("train", "--method", "ppo", "--init-policy", out / "snapshot.h5", "--out", tmp_path / "p"), "--init-policy")
    assert not (tmp_path / "p").exists()


def test_without_the_extra_the_methods_fail_with_one_line(tmp_path):
    code = ("import sys; sys.modules['stable_baselines3'] = None; sys.argv = ['modelac'] + sys.argv[1:];"
            "from modelac_cli.cli.main import main; main()")
    out = tmp_path / "run"
    result = subprocess.run([sys.executable, "-c", code, "train", "--method", "ppo", "--steps", "10", "--out", str(out)],
                            capture_output=True, text=True, cwd=REPO, timeout=120)
    assert_one_line_error(result, "make baselines")
    assert not out.exists()


def test_outside_a_checkout_the_missing_extra_is_named_for_pip(tmp_path):
    """An installed wheel has no Makefile: the line names the extra (issue 29: it said make baselines)."""
    code = ("import sys; sys.modules['stable_baselines3'] = None; sys.argv = ['modelac'] + sys.argv[1:];"
            "from modelac_cli.pipeline.interop import sb3_policy; sb3_policy.in_checkout = lambda: False;"
            "from modelac_cli.cli.main import main; main()")
    out = tmp_path / "run"
    result = subprocess.run([sys.executable, "-c", code, "train", "--method", "ppo", "--steps", "10", "--out", str(out)],
                            capture_output=True, text=True, cwd=REPO, timeout=120)
    assert_one_line_error(result, "pip install 'modelac[baselines]'")
    assert "make" not in result.stderr and not out.exists()
    from modelac_cli.pipeline.interop.sb3_policy import in_checkout

    assert in_checkout()  # the tests run from one


def test_experiment_grids_accept_the_sb3_methods_and_the_paper_preset_keeps_its_own(tmp_path):
    from modelac_cli.pipeline.experiment.grid import ExperimentConfig, expand, resolve_grid

    grid = tmp_path / "sb3.toml"
    grid.write_text('methods = ["modelac", "ppo", "dqn"]\nstates = [13]\n')
    payloads = expand(resolve_grid(ExperimentConfig(preset=None, grid_file=str(grid), trials=2)))
    assert sorted({p["method"] for p in payloads if p["kind"] == "train"}) == ["dqn", "modelac", "ppo"]
    paper = resolve_grid(ExperimentConfig(preset="paper"))
    assert paper.methods == ("modelac", "ac", "rnd-dp")
