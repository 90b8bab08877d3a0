"""CLI conventions (issue 12): --version, shell completion, fixed choices shown and refused with one
line, summaries on stdout and progress on stderr, --quiet, `train --resume --steps N` extending a
run exactly, `train --config` reproducing a run, help texts whose sentences are not broken."""

import inspect
import json
import os
import re

import numpy as np
import pytest

from modelac_cli import __version__
from modelac_cli.pipeline import snapshots
from modelac_cli.store.episode_log import read_log
from tests.conftest import assert_one_line_error, run_modelac


def test_version():
    for args in (["--version"], ["version"]):
        result = run_modelac(*args)
        assert result.returncode == 0 and result.stdout.strip() == __version__


def test_shell_completion_script_and_choice_completion():
    # with shell detection on, typer asks the parent process for the shell (pytest here, or a CI
    # runner: no shell); this typer switch makes --show-completion take the shell given
    script = run_modelac("--show-completion", "bash", env={"_TYPER_COMPLETE_TEST_DISABLE_SHELL_DETECTION": "1"})
    assert script.returncode == 0 and "_MODELAC_COMPLETE" in script.stdout
    env = {"_MODELAC_COMPLETE": "complete_bash", "COMP_WORDS": "modelac train --method ", "COMP_CWORD": "3"}
    done = run_modelac(env=env)
    assert done.returncode == 0 and set(done.stdout.split()) == {"modelac", "ac", "rnd-dp", "ppo", "dqn", "a2c"}


def test_choice_tuples_match_the_pipeline():
    """The choices spelled in light modules (so --help loads no numpy) are those core and the
    pipeline use."""
    from modelac_cli.backends.spec import available_robots
    from modelac_cli.cli import options
    from modelac_cli.core import UNTRIED_RULES
    from modelac_cli.core.refine import SCORES
    from modelac_cli.lab import population
    from modelac_cli.lab.learners import population as population_learner
    from modelac_cli.pipeline.controllers import HELD_POSE_RULES
    from modelac_cli.pipeline.experiment.grid import PRESETS
    from modelac_cli.pipeline.fit_model import DEFAULT_THRESHOLD
    from modelac_cli.pipeline.interop.sb3_policy import SB3_METHODS
    from modelac_cli.pipeline.train import config

    assert config.UNTRIED_RULES == UNTRIED_RULES and config.HELD_POSE_RULES == HELD_POSE_RULES
    assert config.SB3_METHODS == SB3_METHODS and config.DEFAULT_THRESHOLD == DEFAULT_THRESHOLD
    assert population_learner.SHARES == population.SHARES
    assert options.SPLIT_SCORES == SCORES and options.PRESETS == tuple(PRESETS)
    assert options.UNTRIED_RULES == UNTRIED_RULES and options.HELD_POSE_RULES == HELD_POSE_RULES
    assert options._robot_names() == tuple(available_robots())
    from modelac_cli.cli import plot, show
    from modelac_cli.pipeline.pictures import run_curves, show as show_pipeline, state_graph

    assert show.FORMATS == show_pipeline.FORMATS and show.EDGE_RULES == state_graph.EDGE_RULES
    assert plot.CURVE_KINDS == run_curves.CURVE_KINDS
    from modelac_cli.cli import learning
    from modelac_cli.pipeline import plan

    assert learning.CONSERVATIVE_PENALTY == plan.CONSERVATIVE_PENALTY
    assert learning.FOLLOW_LAST == plan.FOLLOW_LAST


def test_help_loads_no_numpy():
    """`modelac --help` and `modelac train --help` load none of numpy, h5py, scipy, matplotlib,
    pybullet or gymnasium (a fresh interpreter: the test process has them loaded)."""
    import subprocess
    import sys

    code = ("import sys; from modelac_cli.cli import main; "
            "sys.argv = ['modelac', '--help']\n"
            "try: main.main(['train', '--help'])\nexcept SystemExit: pass\n"
            "heavy = {m.split('.')[0] for m in sys.modules} & {'numpy', 'h5py', 'scipy', 'matplotlib', 'pybullet', 'gymnasium'}\n"
            "print('HEAVY', sorted(heavy))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120).stdout
    assert "HEAVY []" in out, out[-300:]


@pytest.mark.parametrize("args, option, shown", [
    (["train", "--out", "x", "--method", "sarsa"], "--method", "modelac|ac|rnd-dp|ppo|dqn|a2c"),
    (["fit-model", "l.h5", "--out", "m.h5", "--untried", "zero"], "--untried", "optimistic|self-loop|prior"),
    (["split", "m.h5", "l.h5", "--out", "s.h5", "--score", "aic"], "--score", "heldout|bic"),
    (["evaluate", "random", "--held-pose", "keep"], "--held-pose", "exclude|allow"),
])
def test_fixed_choices_are_listed_and_others_refused_in_one_line(tmp_path, args, option, shown):
    """(--robot takes a name or a folder: tests/cli/test_robot_folders.py refuses an unknown one.)"""
    assert_one_line_error(run_modelac(*args, cwd=tmp_path), f"{option} must be one of {shown.replace('|', ', ')}, got")
    help_text = run_modelac(args[0], "--help", env={"COLUMNS": "200"}).stdout
    assert shown in help_text
    assert list(tmp_path.iterdir()) == []


def test_summary_on_stdout_progress_on_stderr_and_quiet(tmp_path):
    result = run_modelac("collect", "--steps", 30, "--out", tmp_path / "a.h5", env={"COLUMNS": "120"})
    assert result.returncode == 0
    assert "collected 30 steps" in result.stdout and "n_steps_in_log" in result.stdout
    assert "collected" not in result.stderr and "30/30" in result.stderr  # the bar's last state
    for k, args in enumerate((["--quiet", "collect"], ["collect", "--quiet"])):
        quiet = run_modelac(*args, "--steps", 30, "--out", tmp_path / f"q{k}.h5")
        assert quiet.returncode == 0 and quiet.stderr == "" and "collected 30 steps" in quiet.stdout


def same_run(a, b):
    la, lb = read_log(a / "log.h5"), read_log(b / "log.h5")
    assert la.n_steps == lb.n_steps
    for key in la.steps:
        if key != "wall_time":
            np.testing.assert_array_equal(la.steps[key], lb.steps[key], err_msg=key)
    sa, sb = snapshots.read(a / "snapshot.h5"), snapshots.read(b / "snapshot.h5")
    np.testing.assert_array_equal(sa.groups["policy"]["theta"], sb.groups["policy"]["theta"])
    assert (a / "curve.csv").read_text() == (b / "curve.csv").read_text()


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("conv") / "straight"
    # a cooling schedule spans the run's budget, so a run extended with --steps cools differently
    # from a straight one: these runs keep a constant temperature
    assert run_modelac("--quiet", "train", "--steps", 300, "--seed", 4, "--temperature-end", 0, "--out", out).returncode == 0
    return out


def test_resume_with_more_steps_extends_a_finished_run_exactly(straight_run, tmp_path):
    run = tmp_path / "extended"
    assert run_modelac("--quiet", "train", "--steps", 150, "--seed", 4, "--temperature-end", 0, "--out", run).returncode == 0
    more = run_modelac("--quiet", "train", "--resume", "--out", run, "--steps", 300, "--json")
    assert more.returncode == 0, more.stderr
    assert json.loads(more.stdout)["steps"] == 300
    same_run(run, straight_run)
    assert json.loads((run / "config.json").read_text())["config"]["steps"] == 300
    again = run_modelac("--quiet", "train", "--resume", "--out", run, "--json")
    assert json.loads(again.stdout)["this_session"]["note"] == "nothing left to run"
    assert_one_line_error(run_modelac("train", "--resume", "--out", run, "--steps", 100), "already has 300 steps")
    assert_one_line_error(run_modelac("train", "--resume", "--out", run, "--alpha", 0.1), "takes --steps", "--alpha")
    budget = tmp_path / "budget"
    assert run_modelac("--quiet", "train", "--steps", 5000, "--minutes", 0.05, "--out", budget).returncode == 0
    assert_one_line_error(run_modelac("train", "--resume", "--out", budget, "--steps", 9000), "--minutes 0.05 budget")


def test_config_rerun_reproduces_a_run(straight_run, tmp_path):
    rerun = tmp_path / "rerun"
    result = run_modelac("--quiet", "train", "--config", straight_run / "config.json", "--out", rerun)
    assert result.returncode == 0, result.stderr
    same_run(rerun, straight_run)
    toml = tmp_path / "settings.toml"
    toml.write_text('[train]\nseed = 4\nsteps = 300\nmethod = "ac"\ntemperature_end = 0.0\n')
    from_toml = tmp_path / "from-toml"
    assert run_modelac("--quiet", "train", "--config", toml, "--out", from_toml).returncode == 0
    same_run(from_toml, straight_run)
    override = tmp_path / "override"
    assert run_modelac("--quiet", "train", "--config", toml, "--steps", 100, "--out", override).returncode == 0
    assert json.loads((override / "config.json").read_text())["config"]["steps"] == 100
    (tmp_path / "bad.toml").write_text("seed = 1\nstepz = 3\n")
    assert_one_line_error(run_modelac("train", "--config", tmp_path / "bad.toml", "--out", tmp_path / "b"), "no train setting named stepz")
    (tmp_path / "type.toml").write_text('steps = "many"\n')
    assert_one_line_error(run_modelac("train", "--config", tmp_path / "type.toml", "--out", tmp_path / "b"), "steps must be")
    assert_one_line_error(run_modelac("train", "--config", toml, "--resume", "--out", rerun), "--config starts a new run")


def test_config_reads_every_train_config_field():
    """Generic over TrainConfig: each field's default written to a file comes back unchanged."""
    from dataclasses import asdict, fields

    from modelac_cli.pipeline.train.run_config import load_train_config
    from modelac_cli.pipeline.train.loop import TrainConfig

    import tempfile
    with tempfile.TemporaryDirectory() as tmp:
        changed = {f.name: (not f.default if isinstance(f.default, bool) else f.default) for f in fields(TrainConfig)}
        path = os.path.join(tmp, "c.json")
        with open(path, "w") as fh:
            json.dump({"config": changed}, fh)
        loaded = asdict(load_train_config(path, out="o"))
    for name in changed:
        if name not in ("out", "gui", "port"):
            assert loaded[name] == changed[name], name


def _prose(text: str) -> list[str]:
    """Paragraphs of a docstring that are prose (not indented examples), whitespace collapsed."""
    paragraphs = inspect.cleandoc(text).split("\n\n")
    return [" ".join(p.split()) for p in paragraphs if p.strip() and not p.startswith("    ")]


def _plain(text: str) -> str:
    return text.replace("`", "").replace("\\", "")


def test_help_sentences_are_not_broken_mid_line():
    """On a terminal wide enough for any paragraph, every prose paragraph of a command's docstring
    and every option's help stands on one line: the help keeps no hard line break of the source."""
    from modelac_cli.cli.main import app

    for command in app.registered_commands:
        name = command.name or command.callback.__name__.replace("_", "-")
        result = run_modelac(name, "--help", env={"COLUMNS": "1000"})
        assert result.returncode == 0, name
        lines = [_plain(" ".join(line.strip(" │").split())) for line in result.stdout.splitlines()]
        for paragraph in _prose(command.callback.__doc__ or ""):
            assert any(_plain(paragraph) in line for line in lines), (name, paragraph)
        for match in re.finditer(r'help="((?:[^"\\]|\\.)*)"', inspect.getsource(command.callback)):
            text = _plain(" ".join(match.group(1).split()))
            assert any(text[:60] in line for line in lines), (name, text)


def test_config_file_and_presets(tmp_path):
    from modelac_cli.pipeline.train.run_config import load_train_config
    from modelac_cli.pipeline.train.loop import PAPER_SETTINGS, TrainConfig

    legacy = tmp_path / "legacy.json"  # a run stored before presets: read like --resume reads it
    legacy.write_text(json.dumps({"config": {"seed": 1, "steps": 50}}))
    old = load_train_config(legacy, out="o")
    assert old.preset == "paper" and old.alpha == PAPER_SETTINGS["alpha"] and old.seed == 1
    toml = tmp_path / "p.toml"
    toml.write_text('preset = "paper"\nalpha = 0.5\n')
    mine = load_train_config(toml, out="o")
    assert mine.preset == "paper" and mine.alpha == 0.5 and mine.gamma == PAPER_SETTINGS["gamma"]
    plain = tmp_path / "d.toml"
    plain.write_text("seed = 3\n")
    assert load_train_config(plain, out="o") == TrainConfig(seed=3, out="o")
    to_paper = load_train_config(plain, preset="paper", out="o", steps=10)
    assert to_paper.preset == "paper" and to_paper.alpha == PAPER_SETTINGS["alpha"] and to_paper.steps == 10
