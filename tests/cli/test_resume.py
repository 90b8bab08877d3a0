"""`train --resume` on the real crawler: a finished run resumed changes no file, a run's --steps
and --minutes budgets can be raised and the result is the uninterrupted run with that budget, and
every bad resume (BAD_RESUME) is one line, exit 2, with the run folders left as they were."""

from __future__ import annotations

import hashlib
import json
import shutil
from pathlib import Path

import h5py
import pytest

from tests.cli.test_conventions import same_run
from tests.conftest import assert_one_line_error, run_modelac

QUIET = ("--quiet", "train", "--seed", 1, "--checkpoint-every", 20, "--temperature-end", 0)
"""The runs here: a constant temperature, so that a raised budget leaves the steps before it as they were."""


def train(out, *args):
    result = run_modelac(*QUIET, "--out", out, *args)
    assert result.returncode == 0, result.stderr
    return out


def files(folder: Path) -> dict[str, tuple[str, int]]:
    """Every file below `folder`: its content's hash and its modification time (ns)."""
    return {str(p.relative_to(folder)): (hashlib.sha256(p.read_bytes()).hexdigest(), p.stat().st_mtime_ns)
            for p in sorted(folder.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Finished runs: `steps` (60 steps, no time budget), `minutes` (stopped by --minutes 0.03),
    `both` (stopped by --steps 40 under a --minutes 10 budget), and copies of `steps` with damage."""
    root = tmp_path_factory.mktemp("resume")
    found = {"dir": str(root)}
    found["steps"] = train(root / "steps", "--steps", 60)
    found["minutes"] = train(root / "minutes", "--steps", 5000, "--minutes", 0.03)
    found["both"] = train(root / "both", "--steps", 40, "--minutes", 10)
    (root / "empty").mkdir()
    found["empty"] = root / "empty"

    def copy(name, edit=None, config=None):
        out = root / name
        shutil.copytree(found["steps"], out)
        if config is not None:
            path = out / "config.json"
            data = json.loads(path.read_text())
            path.write_text(config(data) if callable(config) else config)
        if edit is not None:
            edit(out)
        found[name] = out

    def setting(key, value):
        def edit(data):
            data["config"][key] = value
            return json.dumps(data)
        return edit

    copy("config_not_json", config="{not json")
    copy("config_no_config", config='{"command_line": "modelac train"}')
    copy("config_not_table", config='{"config": [1, 2]}')
    copy("config_steps_text", config=setting("steps", "many"))
    copy("config_alpha_null", config=setting("alpha", None))
    copy("config_method_bogus", config=setting("method", "bogus"))
    copy("config_gamma_5", config=setting("gamma", 5.0))
    copy("config_other_robot", config=setting("robot", "a1"))
    copy("no_log", edit=lambda out: (out / "log.h5").unlink())
    copy("truncated_log", edit=lambda out: (out / "log.h5").write_bytes((out / "log.h5").read_bytes()[:3000]))

    def cut(out):  # killed after 30 steps: not finished, its robot is opened on resume
        (out / "snapshot.h5").unlink()
        with h5py.File(out / "log.h5", "r+") as f:
            f["meta/n_committed"][0] = 30

    copy("cut", edit=cut)

    def cut_afresh(out):  # killed after 30 steps, before its first checkpoint: the whole log is replayed
        cut(out)
        shutil.rmtree(out / "checkpoints")

    copy("cut_other_seed", edit=cut_afresh, config=setting("seed", 7))
    return {k: str(v) for k, v in found.items()}


# --- a finished run resumed is left as it is ----------------------------------------------------


@pytest.mark.parametrize("name,args", [("steps", []), ("steps", ["--steps", 60]), ("minutes", []), ("minutes", ["--minutes", 0.03]),
                                       ("both", ["--minutes", 10])])
def test_resuming_a_finished_run_changes_no_file(runs, name, args):
    """"nothing left to run": every file of the folder keeps its bytes and its modification time
    (it used to rewrite snapshot.h5 with the resume's command line and creation time)."""
    folder = Path(runs[name])
    before = files(folder)
    result = run_modelac("--quiet", "train", "--resume", "--out", folder, *args, "--json")
    assert result.returncode == 0, result.stderr
    summary = json.loads(result.stdout)
    assert summary["this_session"]["note"] == "nothing left to run"
    assert summary["steps"] == json.loads((folder / "config.json").read_text())["config"]["steps"] or name != "steps"
    assert files(folder) == before


# --- raising a budget on resume -------------------------------------------------------------


def test_a_run_stopped_by_its_minutes_budget_resumed_with_more_minutes_is_the_longer_run(tmp_path):
    """--minutes 0.03, then --resume --minutes 0.06: the run the straight --minutes 0.06 one is
    (log, snapshot, curve); the same for raising --steps of a run stopped by its steps."""
    whole = train(tmp_path / "whole", "--steps", 5000, "--minutes", 0.06)
    short = train(tmp_path / "short", "--steps", 5000, "--minutes", 0.03)
    more = run_modelac("--quiet", "train", "--resume", "--out", short, "--minutes", 0.06, "--json")
    assert more.returncode == 0, more.stderr
    summary = json.loads(more.stdout)
    assert summary["robot_time_s"] >= 0.06 * 60 and summary["this_session"]["n_steps"] > 0
    same_run(short, whole)
    stored = json.loads((short / "config.json").read_text())
    assert stored["config"]["minutes"] == 0.06 and len(stored["extended_by"]) == 1
    # both budgets raised at once on a run stopped by its steps
    both = train(tmp_path / "both", "--steps", 40, "--minutes", 0.03)
    assert run_modelac("--quiet", "train", "--resume", "--out", both, "--steps", 5000, "--minutes", 0.06).returncode == 0
    same_run(both, whole)


# --- bad resumes ------------------------------------------------------------------------------

BAD_RESUME = [
    # budgets
    ("--out {steps} --steps 0", "--steps must be positive"),
    ("--out {steps} --steps -3", "--steps"),
    ("--out {steps} --steps 30", "already has 60 steps"),
    ("--out {steps} --minutes 5", "no --minutes budget"),
    ("--out {steps} --minutes 0", "--minutes must be positive"),
    ("--out {steps} --minutes nan", "--minutes must be a finite number"),
    ("--out {steps} --minutes inf", "--minutes must be a finite number"),
    ("--out {minutes} --steps 9000", "--minutes 0.03 budget"),
    ("--out {minutes} --minutes 0.01", "cannot shrink"),
    ("--out {both} --minutes 20", "--steps 40 budget"),
    # options the stored run settles
    ("--out {steps} --alpha 0.1", "--alpha"),
    ("--out {steps} --method modelac", "--method"),
    ("--out {steps} --seed 3", "--seed"),
    ("--out {steps} --preset paper", "--preset"),
    ("--out {steps} --model {steps}/snapshot.h5", "--model"),
    ("--out {steps} --episode-steps 10", "--episode-steps"),
    ("--out {steps} --config {steps}/config.json", "--config starts a new run"),
    ("--out {steps} --replay {steps}/log.h5", "--replay and --resume"),
    ("--out {cut} --port /dev/null", "--port"),
    # folders of another kind
    ("--out {steps}/log.h5", "not a train run folder"),
    ("--out {steps}/snapshot.h5", "not a train run folder"),
    ("--out {steps}/checkpoints", "not a train run folder"),
    ("--out {empty}", "not a train run folder"),
    ("--out {dir}/nosuch", "not a train run folder"),
    ("--out {no_log}", "no log.h5 to resume from"),
    ("--out {truncated_log}", "log.h5"),
    # a damaged or edited config.json
    ("--out {config_not_json}", "damaged run config"),
    ("--out {config_no_config}", "damaged run config"),
    ("--out {config_not_table}", "must be a table"),
    ("--out {config_steps_text}", "damaged run config (steps must be a whole number, got 'many')"),
    ("--out {config_alpha_null}", "damaged run config (alpha must be a number, got None)"),
    ("--out {config_method_bogus}", "damaged run config (--method must be one of"),
    ("--out {config_gamma_5}", "damaged run config (--gamma"),
    ("--out {cut_other_seed}", "not made by this run's config and seed"),
    ("--out {config_other_robot}", "log.h5"),
]


def test_the_resume_table_is_long_enough():
    assert len(BAD_RESUME) >= 10


@pytest.mark.parametrize("line,needle", BAD_RESUME, ids=[line for line, _ in BAD_RESUME])
def test_bad_resume(runs, line, needle):
    root = Path(runs["dir"])
    before = files(root)
    result = run_modelac("train", "--resume", *[part.format(**runs) for part in line.split()])
    assert_one_line_error(result, needle)
    assert files(root) == before, "a refused resume created or changed a file"
