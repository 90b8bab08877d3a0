"""One name, one meaning: a key or label that says forward speed holds travel along the reset
heading per second (measured here from the logged body poses), one that says reward per second
holds the reward's rate (measured here from the logged rewards), and every speed a command prints
says over what it was measured. On the real crawler."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from modelac_cli.cli.render import budget_text, rate_text
from modelac_cli.pipeline.pictures.curve import CURVE_COLUMNS, CurveRecorder, plot_curve
from modelac_cli.pipeline.inspect import forward_speed
from modelac_cli.pipeline.train.loop import TrainConfig, train
from modelac_cli.store.episode_log import read_log
from tests.conftest import load_bench, run_modelac

STEPS, EPISODE = 250, 120


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("names") / "run"
    result = run_modelac("--quiet", "train", "--steps", STEPS, "--episode-steps", EPISODE, "--seed", 2, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    return out, json.loads(result.stdout)


def reward_rate(steps, lo=0, hi=None):
    return float(steps["reward"][lo:hi].sum() / steps["duration_s"][lo:hi].sum())


def window(steps, lo, hi):
    return {k: v[lo:hi] for k, v in steps.items()}


def test_every_speed_of_the_train_summary_is_what_its_key_names(run):
    out, summary = run
    steps = read_log(out / "log.h5").steps
    speeds = {k: v for k, v in summary.items() if ("speed" in k or "per_s" in k) and k != "speeds_measured"}
    assert speeds, summary
    last = (STEPS // 100) * 100  # the curve's last full window of 100 steps
    measured = {"": (0, None), "_last_window": (last - 100, last)}
    for key, value in speeds.items():
        suffix = "_last_window" if key.endswith("_last_window") else ""
        lo, hi = measured[suffix]
        if "forward_speed" in key:
            assert value == pytest.approx(forward_speed(window(steps, lo, hi)), rel=1e-9), key
        else:
            assert "reward_per_s" in key, key
            assert value == pytest.approx(reward_rate(steps, lo, hi), rel=1e-9), key
    forward, reward = summary["train_forward_speed_mm_s"], summary["train_reward_per_s"]
    assert abs(forward - reward) > 1.0  # the crawler's reward is not its forward speed: two figures
    # the summary leads with the figure to compare, and says what its figures measured
    first = next(k for k in summary if k in speeds)
    assert first == "train_forward_speed_mm_s_last_window"
    assert summary["train_window_steps"] == 100
    assert "last_window" in summary["speeds_measured"] and "evaluate" in summary["speeds_measured"]
    assert not {"forward_speed_mm_s", "reward_per_s"} & summary["this_session"].keys()  # no second, session-only figure


def test_the_curve_table_names_the_reward_per_second(run):
    out, _ = run
    steps = read_log(out / "log.h5").steps
    with open(out / "curve.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == CURVE_COLUMNS and "reward_per_s_window" in CURVE_COLUMNS
    for row in rows:
        step = int(row["step"])
        assert float(row["reward_per_s_window"]) == pytest.approx(reward_rate(steps, step - 100, step), rel=1e-9)
        assert float(row["reward_per_s_total"]) == pytest.approx(reward_rate(steps, 0, step), rel=1e-9)


def test_curve_rows_stored_under_the_old_names_are_read(run):
    """Checkpoints and curve.csv files written before the rename: the recorder continues them."""
    old = [{"step": 100, "robot_time_s": 5.0, "n_states": 9, "speed_window_mm_s": 3.0, "speed_total_mm_s": 2.0}]
    rec = CurveRecorder.restore(100, old)
    assert rec.window_speed == 3.0 and rec.travel == pytest.approx(10.0)


def test_curve_png_labels_its_axis_reward_per_second(tmp_path):
    import matplotlib

    rows = [{"step": 100 * k, "robot_time_s": 5.0 * k, "n_states": 9, "reward_per_s_window": float(k), "reward_per_s_total": 1.0} for k in range(1, 5)]
    with matplotlib.rc_context({"svg.fonttype": "none"}):  # text stays text
        assert plot_curve(rows, tmp_path / "c.svg", "t", window_steps=100)
    svg = (tmp_path / "c.svg").read_text()
    assert "training reward per second (mm/s)" in svg and "window of 100 steps" in svg
    assert "forward speed" not in svg


def test_progress_reports_name_their_rate(tmp_path):
    seen = []
    train(TrainConfig(steps=120, out=str(tmp_path / "t")), on_progress=seen.append)
    assert all("reward_per_s" in info and "speed_mm_s" not in info for info in seen)
    assert rate_text(seen[-1]).startswith("reward ") and rate_text({"speed_mm_s": 2.0}) == "fwd +2.0 mm/s"


def test_collect_and_evaluate_say_what_their_speed_measured(tmp_path):
    collected = run_modelac("--quiet", "collect", "--steps", 40, "--out", tmp_path / "c.h5", "--json")
    c = json.loads(collected.stdout)
    assert "all 40 steps" in c["speeds_measured"] and "no warm-up" in c["speeds_measured"]
    evaluated = run_modelac("--quiet", "evaluate", "random", "--steps", 20, "--trials", 2, "--warmup-steps", 3, "--json")
    e = json.loads(evaluated.stdout)
    assert "2 trials of 20 steps" in e["speeds_measured"] and "3 random warm-up poses" in e["speeds_measured"]


def test_the_learning_benchmark_names_the_training_reward(tmp_path):
    """bench/learning.py's row: the training figure is a reward per second (it was stored as a speed)."""
    bench = load_bench("learning")
    job = {"method": "ac", "seed": 0, "minutes": 0.05, "model": None, "folder": str(tmp_path), "eval_steps": 10, "overrides": {},
           "preset": "default", "freeze": False, "robot": "crawler"}
    result = bench.trial(job)
    steps = read_log(tmp_path / "ac-s0" / "log.h5").steps
    assert result["train_reward_per_s"] == pytest.approx(reward_rate(steps), rel=1e-9)
    assert not any("speed" in k for k in result if k.startswith("train"))
    assert np.isfinite(result["greedy_mm_s"])


def test_the_bar_counts_the_budget_that_ends_the_run():
    fraction, text = budget_text({"done": 1282, "total": 100000, "robot_time_s": 450.0, "robot_time_budget_s": 900.0})
    assert fraction == pytest.approx(0.5) and text == "7.5/15 robot-min"
    fraction, text = budget_text({"done": 900, "total": 1000, "robot_time_s": 450.0, "robot_time_budget_s": 900.0})
    assert fraction == pytest.approx(0.9) and text == "900/1000 steps"
    assert budget_text({"done": 10, "total": 100, "robot_time_s": 2.0, "robot_time_budget_s": 3.0}, compact=True)[1] == "2.0/3 s"
