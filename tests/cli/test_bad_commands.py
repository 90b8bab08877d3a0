"""Bad command lines across every subcommand (issue 14): each gives exit 2 with one stderr line
"modelac: error: ...", no traceback, no new file, and leaves its inputs as they were.

The commands run in-process through `modelac_cli.cli.main.main`, the console entry point, so the
exit-code mapping is the one users get. Placeholders in the command lines name fixture files:
{log} a 300-step log, {model} a fit-model snapshot, {plan} a plan of it, {dir} the fixture folder,
{hard_log} / {hard_model} hard links to the log and the model, {empty_log} a 0-step log, and edited
or damaged copies (see `files`).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

from tests.conftest import assert_one_line_error, run_modelac
from tests.h5data import write_random_log

CASE_TIMEOUT_S = 60

BAD = [
    # collect
    ("collect --seed -1 --out {dir}/n.h5", "--seed"),
    ("collect --seed 18446744073709551616 --out {dir}/n.h5", "--seed"),
    ("collect --seed 99999999999999999999999 --out {dir}/n.h5", "--seed"),
    ("collect --steps 0 --out {dir}/n.h5", "--steps"),
    ("collect --steps -5 --out {dir}/n.h5", "--steps"),
    ("collect --steps abc --out {dir}/n.h5", "--steps"),
    ("collect --episode-steps -1 --out {dir}/n.h5", "--episode-steps"),
    ("collect --out /proc/o.h5 --steps 3", "not writable"),
    ("collect --out {dir}/missing/o.h5 --steps 3", "does not exist"),
    ("collect --out {log} --steps 3", "already exists"),
    ("collect --out {dir} --steps 3", "folder"),
    ("collect --robot nosuch --out {dir}/n.h5", "nosuch"),
    ("collect --policy bogus --out {dir}/n.h5 --steps 3", "policy"),
    ("collect --policy cycle:99 --out {dir}/n.h5 --steps 3", "99"),
    ("collect --policy cycle: --out {dir}/n.h5 --steps 3", "cycle"),
    ("collect --append --out {dir}/n.h5 --steps 3", "--append"),
    ("collect --append --out {model} --steps 3", "snapshot"),
    ("collect --port /dev/null --out {dir}/n.h5 --steps 3", "--port"),
    ("collect --gui --out {dir}/n.h5 --steps 3", "--gui"),
    ("collect --robot real4leg --out {dir}/n.h5 --steps 3", "--port"),
    ("collect --bogus --out {dir}/n.h5", "--bogus"),
    # fit-model
    ("fit-model {log} --out {log}", "also an input"),
    ("fit-model {log} --out {hard_log}", "also an input"),
    ("fit-model {log} --out {dir}/./log.h5", "also an input"),
    ("fit-model {log} {empty_log} --out {log}", "also an input"),
    ("fit-model {log} --init {points} --out {points}", "also an input"),
    ("fit-model {log} --states 0 --out {dir}/n.h5", "--states"),
    ("fit-model {log} --threshold -1 --out {dir}/n.h5", "--threshold"),
    ("fit-model {log} --threshold nan --out {dir}/n.h5", "--threshold"),
    ("fit-model {log} --threshold inf --out {dir}/n.h5", "--threshold"),
    ("fit-model {log} --threshold 1 --states 5 --out {dir}/n.h5", "--states"),
    ("fit-model {log} --untried bogus --out {dir}/n.h5", "--untried"),
    ("fit-model {log} --adjust -1 --out {dir}/n.h5", "--adjust"),
    ("fit-model {log} --init {dir}/nosuch.toml --out {dir}/n.h5", "--init"),
    ("fit-model {model} --out {dir}/n.h5", "snapshot"),
    ("fit-model {dir}/nosuch.h5 --out {dir}/n.h5", "no such file"),
    ("fit-model {dir} --out {dir}/n.h5", "folder"),
    ("fit-model {empty_file} --out {dir}/n.h5", "empty"),
    ("fit-model {text_file} --out {dir}/n.h5", "not an HDF5"),
    ("fit-model {log} --out /proc/o.h5", "not writable"),
    ("fit-model {log} --out {dir}/missing/n.h5", "does not exist"),
    ("fit-model {log} --states 100000 --out {dir}/n.h5", "100000"),
    ("fit-model {truncated_log} --out {dir}/n.h5", "truncated_log"),
    ("fit-model {log_no_joint_names} --out {dir}/n.h5", "joint_names"),
    ("fit-model {log_obs_dim_text} --out {dir}/n.h5", "obs_dim"),
    ("fit-model {empty_log} --out {dir}/n.h5", "no steps"),
    ("fit-model --out {dir}/n.h5", "logs"),
    # split
    ("split {model} {log} --out {model}", "also an input"),
    ("split {model} {log} --out {log}", "also an input"),
    ("split {model} {log} --out {hard_model}", "also an input"),
    ("split {model} {log} --splits -1 --out {dir}/n.h5", "--splits"),
    ("split {model} {log} --folds 1 --out {dir}/n.h5", "--folds"),
    ("split {model} {log} --folds 100000 --out {dir}/n.h5", "--folds"),
    ("split {model} {log} --min-visits 0 --out {dir}/n.h5", "--min-visits"),
    ("split {model} {log} --score bogus --out {dir}/n.h5", "--score"),
    ("split {model} {log} --restarts 0 --out {dir}/n.h5", "--restarts"),
    ("split {model} {log} --smoothing 0 --out {dir}/n.h5", "--smoothing"),
    ("split {model} {log} --smoothing nan --out {dir}/n.h5", "--smoothing"),
    ("split {model} {log} --min-gain -1 --out {dir}/n.h5", "--min-gain"),
    ("split {model} {log} --min-gain inf --out {dir}/n.h5", "--min-gain"),
    ("split {model} {log} --seed -1 --out {dir}/n.h5", "--seed"),
    ("split {log} {log} --out {dir}/n.h5", "experience-log"),
    ("split {model} {model} --out {dir}/n.h5", "snapshot"),
    ("split {model_n_states_text} {log} --out {dir}/n.h5", "n_states"),
    # plan
    ("plan {model} --out {model}", "also an input"),
    ("plan {model} --out {hard_model}", "also an input"),
    ("plan {model} --greedy-prob 2 --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --greedy-prob nan --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --greedy-prob 0 --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --greedy-prob 0.01 --out {dir}/n.h5", "--greedy-prob"),
    ("plan {model} --untried bogus --out {dir}/n.h5", "--untried"),
    ("plan {model} --gamma 1 --out {dir}/n.h5", "--gamma"),
    ("plan {model} --gamma -0.1 --out {dir}/n.h5", "--gamma"),
    ("plan {model} --temperature inf --out {dir}/n.h5", "--temperature"),
    ("plan {model} --temperature 0 --out {dir}/n.h5", "--temperature"),
    ("plan {log} --out {dir}/n.h5", "experience-log"),
    ("plan {model_n_states_text} --out {dir}/n.h5", "n_states"),
    ("plan {model_bad_json} --out {dir}/n.h5", "inputs"),
    # train
    ("train --seed -1 --out {dir}/t", "--seed"),
    ("train --out {log}/t", "is not a folder"),
    ("train --temperature-end -1 --out {dir}/t", "--temperature-end"),
    ("train --temperature-end nan --out {dir}/t", "--temperature-end"),
    ("train --method rnd-dp --temperature-end 0.5 --out {dir}/t", "--temperature-end"),
    ("train --reset-warmup -2 --out {dir}/t", "--reset-warmup"),
    ("train --rate-baseline 1 --out {dir}/t", "--rate-baseline"),
    ("train --rate-baseline nan --out {dir}/t", "--rate-baseline"),
    ("train --method ppo --rate-baseline 0.01 --out {dir}/t", "--rate-baseline"),
    ("train --speed-reward -0.05 --out {dir}/t", "--speed-reward"),
    ("train --speed-reward inf --out {dir}/t", "--speed-reward"),
    ("train --method rnd-dp --speed-reward 0.1 --out {dir}/t", "--speed-reward"),
    ("train --method ppo --speed-reward 0.1 --out {dir}/t", "--speed-reward"),
    ("train --method dqn --reset-warmup 3 --out {dir}/t", "--reset-warmup"),
    ("train --flip-trials 3 --out {dir}/t", "--flip-trials"),
    ("train --flip-trials -1 --out {dir}/t", "--flip-trials"),
    ("train --flip-trials 100 --policies 2 --out {dir}/t", "--flip-trials"),
    ("train --cull-after 5 --out {dir}/t", "--cull-after"),
    ("train --draws -1 --out {dir}/t", "--draws"),
    ("train --draws 2 --minutes 15 --draw-floor nan --out {dir}/t", "--draw-floor"),
    ("train --draws 2 --minutes 15 --draw-resets --episode-steps 0 --out {dir}/t", "--draw-resets"),
    ("train --draws 3 --minutes 15 --out {dir}/t", "--draws"),
    ("train --draws 2 --out {dir}/t", "--draws"),
    ("train --draws 2 --minutes 15 --draw-minutes 0 --out {dir}/t", "--draw-minutes"),
    ("train --draws 2 --minutes 15 --method rnd-dp --out {dir}/t", "--draws"),
    ("train --draws 2 --minutes 15 --method ppo --out {dir}/t", "--draws"),
    ("train --temperature-from 1 --temperature-end 0.3 --out {dir}/t", "--temperature-from"),
    ("train --cull-after -1 --method modelac --policies 2 --out {dir}/t", "--cull-after"),
    ("train --method rnd-dp --flip-trials 100 --out {dir}/t", "--flip-trials"),
    ("train --method ppo --flip-trials 100 --out {dir}/t", "--flip-trials"),
    ("train --method a2c --temperature-end 0.5 --out {dir}/t", "--temperature-end"),
    ("train --seed 1180591620717411303424 --out {dir}/t", "--seed"),
    ("train --alpha inf --out {dir}/t", "--alpha"),
    ("train --alpha nan --out {dir}/t", "--alpha"),
    ("train --alpha 0 --out {dir}/t", "--alpha"),
    ("train --temperature inf --out {dir}/t", "--temperature"),
    ("train --gamma 1.5 --out {dir}/t", "--gamma"),
    ("train --lambda 5 --out {dir}/t", "--lambda"),
    ("train --beta -1 --out {dir}/t", "--beta"),
    ("train --threshold nan --out {dir}/t", "--threshold"),
    ("train --episode-steps -1 --out {dir}/t", "--episode-steps"),
    ("train --steps 0 --out {dir}/t", "--steps"),
    ("train --minutes 0 --out {dir}/t", "--minutes"),
    ("train --minutes nan --out {dir}/t", "--minutes"),
    ("train --method bogus --out {dir}/t", "--method"),
    ("train --untried bogus --out {dir}/t", "--untried"),
    ("train --held-pose bogus --out {dir}/t", "--held-pose"),
    ("train --port socket://127.0.0.1:1 --out {dir}/t", "--port"),
    ("train --robot real4leg --port socket://127.0.0.1:1 --steps 5 --out {dir}/t", "serial port"),
    ("train --out /proc/t", "not writable"),
    ("train --out {log}", "already exists"),
    ("train --replay {empty_log} --out {dir}/t", "no steps"),
    ("train --replay {log} --resume --out {dir}/t", "--resume"),
    ("train --resume --out {dir}/nosuch", "config.json"),
    ("train --freeze-states --out {dir}/t", "--freeze-states"),
    ("train --model {log} --out {dir}/t", "experience-log"),
    ("train --init-policy {model} --model {model} --out {dir}/t", "no policy"),
    ("train --checkpoint-every 0 --out {dir}/t", "--checkpoint-every"),
    ("train --gui --steps 3 --out {dir}/t", "--gui"),
    # evaluate
    ("evaluate random --seed -1", "--seed"),
    ("evaluate random --steps 0", "--steps"),
    ("evaluate random --trials 0", "--trials"),
    ("evaluate random --warmup-steps -1", "--warmup-steps"),
    ("evaluate random --held-pose bogus", "--held-pose"),
    ("evaluate random --seed 4294967295 --trials 2", "--seed"),
    ("evaluate random --port /dev/null --steps 2 --trials 1", "--port"),
    ("evaluate {model}", "no policy"),
    ("evaluate {log}", "experience-log"),
    ("evaluate {dir}/nosuch.h5", "no such file"),
    # inspect
    ("inspect {dir}/nosuch.h5", "no such file"),
    ("inspect {dir}", "folder"),
    ("inspect {empty_file}", "empty"),
    ("inspect {text_file}", "not an HDF5"),
    ("inspect {truncated_log}", "truncated_log"),
    ("inspect {log_no_joint_names}", "joint_names"),
    ("inspect {log_obs_dim_text}", "obs_dim"),
    ("inspect {model_n_states_text}", "n_states"),
    ("inspect {model_bad_json}", "inputs"),
    ("inspect {grid_lam}", "not an HDF5"),
    # experiment
    ("experiment --out {dir}/e", "preset"),
    ("experiment paper --grid {grid_lam} --out {dir}/e", "not both"),
    ("experiment bogus --out {dir}/e", "bogus"),
    ("experiment --grid {grid_trials_text} --out {dir}/e", "--trials"),
    ("experiment --grid {grid_train_number} --out {dir}/e", "[train]"),
    ("experiment --grid {grid_not_utf8} --out {dir}/e", "UTF-8"),
    ("experiment --grid {dir} --out {dir}/e", "folder"),
    ("experiment --grid {grid_lam} --out {dir}/e", "--lambda"),
    ("experiment --grid {grid_methods_text} --out {dir}/e", "methods"),
    ("experiment --grid {grid_preset_bogus} --out {dir}/e", "--preset"),
    ("experiment --grid {grid_model_actor_ac} --out {dir}/e", "--model-actor"),
    ("experiment --grid {grid_unknown_key} --out {dir}/e", "unknown key"),
    ("experiment --grid {dir}/nosuch.toml --out {dir}/e", "no such file"),
    ("experiment paper --jobs 0 --out {dir}/e", "--jobs"),
    ("experiment paper --scheduler tcp://127.0.0.1:1 --out {dir}/e", "--scheduler"),
    ("experiment paper --scheduler tcp://nohost --out {dir}/e", "--scheduler"),
    ("experiment paper --trials 0 --out {dir}/e", "--trials"),
    ("experiment paper --minutes nan --out {dir}/e", "--minutes"),
    ("experiment paper --out {log}", "not a folder"),
    ("experiment fig7 --trials 1 --out /proc/e", "cannot create"),
    # emulate
    ("emulate --speed nan", "--speed"),
    ("emulate --speed inf", "--speed"),
    ("emulate --speed 0", "--speed"),
    ("emulate --port socket://127.0.0.1:99999", "--port"),
    ("emulate --port bogus", "--port"),
    ("emulate --record {dir}/missing/r.jsonl", "--record"),
    ("emulate --record {dir}", "--record"),
    ("emulate --die-after nan", "--die-after"),
    ("emulate --die-after -1", "--die-after"),
    ("emulate --corrupt-rate 2", "--corrupt-rate"),
    ("emulate --drop-rate nan", "--drop-rate"),
    ("emulate --die-after-frames -1", "--die-after-frames"),
    ("emulate --seed -1", "--seed"),
    ("emulate --robot crawler", "serial"),
    # check-robot
    ("check-robot nosuch", "nosuch"),
    ("check-robot {dir}", "robot.toml"),
    ("check-robot real4leg", "serial"),
    ("check-robot crawler --random-steps 0", "--random-steps"),
    ("check-robot crawler --max-length 5", "--max-length"),
    ("check-robot crawler --screen-steps 0", "--screen-steps"),
    ("check-robot crawler --jobs 0", "--jobs"),
    ("check-robot crawler --hold nan", "--hold"),
    ("check-robot crawler --seed -1", "--seed"),
    ("check-robot crawler --poses {dir}/nosuch.toml", "nosuch.toml"),
    ("bogus-command", "bogus-command"),
]

GRIDS = {
    "grid_lam": "trials = 1\n[train]\nlam = 5.0\n",
    "grid_trials_text": 'trials = "5"\n',
    "grid_train_number": "train = 5\n",
    "grid_methods_text": 'methods = "modelac"\n',
    "grid_unknown_key": "bogus = 1\n",
    "grid_preset_bogus": 'trials = 1\n[train]\npreset = "bogus"\n',
    "grid_model_actor_ac": 'trials = 1\nmethods = ["ac"]\n[train]\nmodel_actor = 0.5\n',
}


def _edit(src: Path, dst: Path, fn) -> str:
    dst.write_bytes(src.read_bytes())
    with h5py.File(dst, "r+") as f:
        fn(f)
    return str(dst)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, str]:
    from modelac_cli.pipeline.fit_model import FitConfig, fit_model
    from modelac_cli.pipeline.plan import PlanConfig, plan

    d = tmp_path_factory.mktemp("bad-commands")
    log, model, planned = d / "log.h5", d / "model.h5", d / "plan.h5"
    write_random_log(log, 300)
    fit_model(FitConfig(logs=(str(log),), out=str(model), states=13))
    plan(PlanConfig(model=str(model), out=str(planned)))
    out = {"dir": str(d), "log": str(log), "model": str(model), "plan": str(planned)}
    os.link(log, d / "hard-log.h5")
    os.link(model, d / "hard-model.h5")
    out.update(hard_log=str(d / "hard-log.h5"), hard_model=str(d / "hard-model.h5"))
    out["empty_log"] = str(write_random_log(d / "empty-log.h5", 0))
    (d / "points.toml").write_text("[[point]]\nu = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5, 0.5]\ntouch = [1, 1, 1, 1]\n")
    out["points"] = str(d / "points.toml")
    (d / "empty.h5").write_bytes(b"")
    (d / "text.h5").write_text("not hdf5\n")
    (d / "truncated_log.h5").write_bytes(log.read_bytes()[: log.stat().st_size // 3])
    out.update(empty_file=str(d / "empty.h5"), text_file=str(d / "text.h5"), truncated_log=str(d / "truncated_log.h5"))
    out["log_no_joint_names"] = _edit(log, d / "log-no-joints.h5", lambda f: f.attrs.__delitem__("joint_names"))
    out["log_obs_dim_text"] = _edit(log, d / "log-obs-text.h5", lambda f: f.attrs.__setitem__("obs_dim", "twelve"))
    out["model_n_states_text"] = _edit(model, d / "model-states-text.h5", lambda f: f["model"].attrs.__setitem__("n_states", "many"))
    out["model_bad_json"] = _edit(model, d / "model-bad-json.h5", lambda f: f.attrs.__setitem__("inputs", "[{"))
    for name, text in GRIDS.items():
        (d / f"{name}.toml").write_text(text)
        out[name] = str(d / f"{name}.toml")
    (d / "grid_not_utf8.toml").write_bytes(b"trials = 1\nname = \"\xff\xfe\"\n")
    out["grid_not_utf8"] = str(d / "grid_not_utf8.toml")
    return out


def tree(folder: Path) -> dict[str, str]:
    """Every file below the folder with a hash of its content."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.rglob("*")) if p.is_file()}


def run_main(argv: list[str]) -> tuple[int, str, str]:
    """main(argv) in this process: (exit code, stdout, stderr)."""
    result = run_modelac(*argv, timeout=CASE_TIMEOUT_S)
    return result.returncode, result.stdout, result.stderr


def test_at_least_a_hundred_cases_over_every_subcommand():
    commands = {line.split()[0] for line, _ in BAD}
    assert len(BAD) >= 100
    assert {"collect", "fit-model", "split", "plan", "train", "evaluate", "inspect", "experiment", "emulate"} <= commands


@pytest.mark.parametrize("line,needle", BAD, ids=[line for line, _ in BAD])
def test_bad_command_line(line, needle, files, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("MODELAC_DEBUG", raising=False)
    monkeypatch.chdir(files["dir"])
    argv = [part.format(**files) for part in line.split()]
    before = tree(Path(files["dir"]))
    code, out, err = run_main(argv)
    lines = [x for x in err.splitlines() if x.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1, err
    assert lines[0].startswith("modelac: error:"), lines[0]
    assert "Traceback" not in err
    assert needle in lines[0], lines[0]
    assert out == ""
    assert tree(Path(files["dir"])) == before, "a bad command line created or changed a file"


@pytest.mark.parametrize("args,needle", [
    (["emulate", "--speed", "nan"], "--speed"),  # pybullet's build banner used to come first
    (["emulate", "--port", "socket://127.0.0.1:99999"], "--port"),
    (["collect", "--gui", "--steps", "3", "--out", "g.h5"], "--gui"),  # used to hang without a display
])
def test_one_line_from_the_real_command(args, needle, tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "DISPLAY"}
    result = subprocess.run([sys.executable, "-m", "modelac_cli", *args], capture_output=True, text=True, cwd=tmp_path,
                            timeout=CASE_TIMEOUT_S, env={**env, "PYTHONPATH": str(Path(__file__).resolve().parents[2])})
    assert_one_line_error(result, needle)
    assert list(tmp_path.iterdir()) == []
