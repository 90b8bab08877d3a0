"""`modelac plot`: an experiment folder (written by hand, so every mean and spread is known) and
several real train folders, grouped by their settings but the seed, with the best-gait line on
forward-speed curves only."""

import json
import shutil

import matplotlib

import numpy as np
import pytest
from PIL import Image

from modelac_cli.errors import InputError
from modelac_cli.pipeline.pictures.plot_runs import PlotConfig, plot
from modelac_cli.pipeline.pictures.run_curves import load
from tests.conftest import assert_one_line_error, run_modelac


def write_experiment(folder, speeds, preset="default"):
    """speeds: {(method, states, seed): [speed at 1/3, 2/3, 3/3 of a 1-minute budget]}."""
    (folder / "trials").mkdir(parents=True)
    (folder / "experiment.json").write_text(json.dumps({"grid": {"robot": "crawler"}}))
    for (method, states, seed), values in speeds.items():
        trial = folder / "trials" / f"train-n{states}-{method}-s{seed}"
        trial.mkdir()
        curve = [{"fraction": (k + 1) / 3, "step": 100 * (k + 1), "robot_time_s": 20.0 * (k + 1) + seed, "speed_mm_s": v}
                 for k, v in enumerate(values)]
        window = [{"step": 50 * k, "robot_time_s": 10.0 * k, "speed_window_mm_s": float(k)} for k in range(1, 7)]  # the name results stored before the rename
        payload = {"kind": "train", "method": method, "states": states, "seed": seed, "id": trial.name, "train": {"preset": preset}}
        (trial / "result.json").write_text(json.dumps({"payload": payload, "result": {"curve": curve, "train_curve": window}}))
    other = folder / "trials" / "random-s0"
    other.mkdir()
    (other / "result.json").write_text(json.dumps({"payload": {"kind": "random", "seed": 0}, "result": {}}))


SPEEDS = {("modelac", 13, 0): [1.0, 4.0, 10.0], ("modelac", 13, 1): [3.0, 6.0, 20.0], ("ac", 13, 0): [0.0, 1.0, 2.0],
          ("modelac", 24, 0): [5.0, 5.0, 5.0]}


def test_experiment_folder_mean_and_spread_by_method_and_states(tmp_path):
    write_experiment(tmp_path / "exp", SPEEDS)
    out = tmp_path / "curves.png"
    summary = plot(PlotConfig(sources=(str(tmp_path / "exp"),), out=str(out)))
    assert summary["curve"] == "eval" and summary["runs"] == 4
    g = summary["groups"]
    assert set(g) == {"modelac, 13 states", "ac, 13 states", "modelac, 24 states"}
    assert g["modelac, 13 states"]["seeds"] == [0, 1]
    assert g["modelac, 13 states"]["final_mean"] == 15.0
    assert (g["modelac, 13 states"]["final_min"], g["modelac, 13 states"]["final_max"]) == (10.0, 20.0)
    assert g["modelac, 13 states"]["minutes"] == pytest.approx(60.5 / 60, abs=1e-3)  # mean of 60 s and 61 s
    assert summary["best_gait_mm_s"] == pytest.approx(371.48)
    with Image.open(out) as im:
        assert im.format == "PNG" and im.size[0] >= 600
    window = plot(PlotConfig(sources=(str(tmp_path / "exp"),), out=str(tmp_path / "w.svg"), curve="window", best_gait=False))
    assert window["groups"]["ac, 13 states"]["final_mean"] == 6.0 and window["best_gait_mm_s"] is None
    write_experiment(tmp_path / "paper", {("ac", 13, 0): [7.0, 8.0, 9.0]}, preset="paper")
    both = plot(PlotConfig(sources=(str(tmp_path / "exp"), str(tmp_path / "paper")), out=str(tmp_path / "both.png")))
    assert both["groups"]["ac, 13 states, paper preset"]["final_mean"] == 9.0
    assert both["groups"]["ac, 13 states, default preset"]["final_mean"] == 2.0


@pytest.fixture(scope="module")
def train_folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("plot-train")
    folders = []
    for method, seed in (("modelac", 0), ("modelac", 1), ("ac", 0)):
        out = root / f"{method}-s{seed}"
        result = run_modelac("train", "--method", method, "--steps", 300, "--seed", seed, "--out", out)
        assert result.returncode == 0, result.stderr
        folders.append(out)
    return folders


def test_several_train_folders(train_folders, tmp_path):
    out = tmp_path / "runs.png"
    result = run_modelac("plot", *train_folders, "--out", out, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["curve"] == "window" and summary["runs"] == 3 and out.stat().st_size > 5000
    modelac = [g for label, g in summary["groups"].items() if label.startswith("modelac")]
    assert len(modelac) == 1 and modelac[0]["seeds"] == [0, 1]  # states grown online: one group per method
    curves, _ = load([str(f) for f in train_folders[:2]], None)
    end = min(c.minutes[-1] for c in curves)  # the group's curve stops where its shortest run does
    speeds = [np.interp(end, c.minutes, c.speed) for c in curves]
    assert modelac[0]["final_mean"] == pytest.approx(np.mean(speeds), abs=1e-3)
    assert modelac[0]["final_min"] == pytest.approx(min(speeds), abs=1e-3)


def test_plot_refusals(train_folders, tmp_path):
    assert_one_line_error(run_modelac("plot", train_folders[0], "--out", tmp_path / "x.png", "--curve", "eval"), "experiment folders only")
    assert_one_line_error(run_modelac("plot", tmp_path, "--out", tmp_path / "x.png"), "neither a train run folder")
    assert_one_line_error(run_modelac("plot", train_folders[0], "--out", tmp_path / "x.gif"), ".png")
    with pytest.raises(InputError, match="at least one"):
        plot(PlotConfig(sources=(), out=str(tmp_path / "x.png")))


def svg_text(path) -> str:
    return path.read_text()


def plot_svg(sources, path, **kw):
    """plot() to an SVG whose text stays text, so legend and title can be read back."""
    with matplotlib.rc_context({"svg.fonttype": "none"}):
        summary = plot(PlotConfig(sources=tuple(str(s) for s in sources), out=str(path), **kw))
    return summary, path.read_text()


def test_runs_that_differ_in_more_than_the_seed_are_not_seeds_of_one_group(train_folders, random_log, tmp_path):
    """ac seed 0 without and with --model: two groups, each of one seed, labelled by the model
    (they used to be `ac (2 seeds)` with seeds [0, 0]); the title says what the groups differ in."""
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model

    model = tmp_path / "m13.h5"
    fit_model(FitConfig(logs=(str(random_log),), out=str(model), states=13))
    with_model = tmp_path / "ac-model-s0"
    assert run_modelac("--quiet", "train", "--method", "ac", "--steps", 300, "--seed", 0, "--model", model, "--out", with_model).returncode == 0
    summary, svg = plot_svg([train_folders[2], with_model], tmp_path / "two.svg")
    assert summary["groups_differ_in"] == ["model"]
    assert [g["seeds"] for g in summary["groups"].values()] == [[0], [0]]
    assert set(summary["groups"]) == {"ac, states grown online, model none", f"ac, states grown online, model {model}"}
    assert "groups differ in model" in svg and "model none (1 seed)" in svg
    # the same settings and seed twice: one group, whose legend says these are two runs of one seed
    again = tmp_path / "ac-s0-again"
    shutil.copytree(train_folders[2], again)
    summary, svg = plot_svg([train_folders[2], again], tmp_path / "same.svg")
    assert summary["groups_differ_in"] == [] and list(summary["groups"].values())[0]["seeds"] == [0, 0]
    assert "2 runs, seeds 0, 0" in svg


def test_the_best_gait_line_is_drawn_only_against_forward_speed(train_folders, tmp_path):
    """Training windows are reward per second: no gait line there (it was drawn on a reward axis);
    evaluated checkpoints are forward speed: the line is drawn."""
    summary, svg = plot_svg(train_folders, tmp_path / "window.svg")
    assert summary["quantity"] == "reward_per_s" and summary["best_gait_mm_s"] is None
    assert "best open-loop gait" not in svg and "training reward per second" in svg
    write_experiment(tmp_path / "exp", SPEEDS)
    summary, svg = plot_svg([tmp_path / "exp"], tmp_path / "eval.svg")
    assert summary["quantity"] == "forward_speed_mm_s" and summary["best_gait_mm_s"] == pytest.approx(371.48)
    assert "best open-loop gait" in svg and "forward speed (mm/s)" in svg
