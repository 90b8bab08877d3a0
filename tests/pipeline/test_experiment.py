"""experiment on the real crawler with tiny budgets: the local process pool and a dask cluster give
identical trial results; a second run skips finished trials and reruns only a deleted one; a
failing trial is recorded with its error while the others finish; grid and resume refusals."""

import json
import shutil
from pathlib import Path

import pytest

from modelac_cli.errors import InputError
from modelac_cli.pipeline.experiment.grid import ExperimentConfig, expand, resolve_grid, run_experiment
from tests.conftest import run_modelac

TINY = """
methods = ["modelac", "rnd-dp"]
states = [13]
stages = ["base", "Adj", "AdjSp1"]
random_steps = 300
eval_steps = 40
eval_trials = 1
curve_points = 3
adjust = 2
min_visits = 10
"""


def tiny_config(tmp_path, out, text=TINY, **kw) -> ExperimentConfig:
    grid = tmp_path / "grid.toml"
    if not grid.exists():
        grid.write_text(text)
    return ExperimentConfig(preset=None, grid_file=str(grid), out=str(out), trials=2, minutes=0.05, jobs=2, **kw)


def trial_results(folder):
    """{trial id: result} of every result.json, without the machine-dependent wall time."""
    return {p.parent.name: json.loads(p.read_text())["result"] for p in sorted((folder / "trials").glob("*/result.json"))}


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("exp")
    config = tiny_config(tmp, tmp / "local")
    events = []
    summary = run_experiment(config, on_progress=events.append)
    return tmp, config, summary, events


def test_local_pool_runs_every_trial_and_writes_the_report(local_run):
    tmp, config, summary, events = local_run
    out = tmp / "local"
    ids = [p["id"] for p in expand(resolve_grid(config))]
    assert len(ids) == 2 * (2 + 1 + 1)  # seeds x (2 methods + the plan trial + random)
    assert summary["trials_failed"] == 0 and sorted(summary["ran"]) == sorted(ids)
    assert sorted(trial_results(out)) == sorted(ids)
    train = json.loads((out / "trials" / "train-n13-modelac-s0" / "result.json").read_text())["result"]
    assert [p["fraction"] for p in train["curve"]] == pytest.approx([1 / 3, 2 / 3, 1.0])
    steps = [p["step"] for p in train["curve"]]
    assert steps == sorted(steps) and steps[-1] == train["train"]["steps"]
    assert train["train"]["robot_time_s"] >= 0.05 * 60
    plan = json.loads((out / "trials" / "plan-n13-s1" / "result.json").read_text())["result"]
    assert set(plan["stages"]) == {"base", "Adj", "AdjSp1"} and plan["stages"]["base"]["n_states"] == 13
    report = (out / "report.md").read_text()
    assert "| 13 | modelac | 2 |" in report and "| Adj |" in report and "best-gait reference" in report.lower()
    assert (out / "curves-13-states.png").stat().st_size > 1000 and (out / "stages.png").is_file()
    final = events[-1]
    assert final["done"] == len(ids) and final["running"] == 0 and final["failed"] == 0
    assert max(e["running"] for e in events) <= config.jobs


@pytest.mark.slow  # starts a dask cluster and reruns the grid: make test-slow
def test_dask_cluster_gives_identical_results(local_run):
    distributed = pytest.importorskip("distributed")
    tmp, config, _, _ = local_run
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        summary = run_experiment(tiny_config(tmp, tmp / "dask", scheduler=cluster.scheduler_address))
    assert summary["trials_failed"] == 0 and summary["trials_run"] == summary["trials_total"]
    assert not (tmp / "dask" / "trials" / "train-n13-modelac-s0" / "run").exists()  # trials ran in worker temp folders
    assert trial_results(tmp / "dask") == trial_results(tmp / "local")


def test_resume_skips_finished_trials(local_run):
    tmp, config, _, _ = local_run
    out = tmp / "resume"
    shutil.copytree(tmp / "local", out)
    before = trial_results(out)
    again = run_experiment(tiny_config(tmp, out))
    assert again["trials_run"] == 0 and again["trials_skipped"] == again["trials_total"]
    (out / "trials" / "train-n13-rnd-dp-s1" / "result.json").unlink()
    shutil.rmtree(out / "cache")  # the rerun rebuilds its random data set: same numbers
    third = run_experiment(tiny_config(tmp, out))
    assert third["ran"] == ["train-n13-rnd-dp-s1"] and third["trials_skipped"] == third["trials_total"] - 1
    assert trial_results(out) == before
    with pytest.raises(InputError, match="other settings"):
        run_experiment(ExperimentConfig(preset=None, grid_file=config.grid_file, out=str(out), trials=2, minutes=0.06))


@pytest.mark.slow  # a second whole experiment: make test-slow
def test_a_failing_trial_is_recorded_and_the_others_finish(tmp_path):
    text = TINY.replace("states = [13]", "states = [13, 100000]").replace('methods = ["modelac", "rnd-dp"]', 'methods = ["rnd-dp"]')
    text = text.replace('stages = ["base", "Adj", "AdjSp1"]', "stages = []")
    config = tiny_config(tmp_path, tmp_path / "out", text=text)
    config = ExperimentConfig(**{**config.__dict__, "trials": 1})
    summary = run_experiment(config)
    assert list(summary["failed"]) == ["train-n100000-rnd-dp-s0"]
    assert "no threshold gives exactly 100000 states" in summary["failed"]["train-n100000-rnd-dp-s0"]
    assert sorted(summary["ran"]) == ["random-s0", "train-n13-rnd-dp-s0"]
    error = json.loads((tmp_path / "out" / "trials" / "train-n100000-rnd-dp-s0" / "error.json").read_text())
    assert "InputError" in error["error"] and error["traceback"]
    assert "## Failed trials" in (tmp_path / "out" / "report.md").read_text()
    # the command line: the same folder again skips the finished trials, retries the failed one, exits 1, JSON on stdout
    result = run_modelac("experiment", "--grid", config.grid_file, "--trials", 1, "--minutes", 0.05, "--out", tmp_path / "out", "--json")
    assert result.returncode == 1, result.stderr
    data = json.loads(result.stdout)
    assert data["trials_skipped"] == 2 and data["trials_failed"] == 1 and data["ran"] == []


def test_grid_refusals(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('methods = ["sarsa"]\n')
    with pytest.raises(InputError, match="sarsa"):
        resolve_grid(ExperimentConfig(preset=None, grid_file=str(bad)))
    bad.write_text("statez = [13]\n")
    with pytest.raises(InputError, match="unknown key 'statez'"):
        resolve_grid(ExperimentConfig(preset=None, grid_file=str(bad)))
    bad.write_text('stages = ["AdjSpX"]\n')
    with pytest.raises(InputError, match="AdjSpX"):
        resolve_grid(ExperimentConfig(preset=None, grid_file=str(bad)))
    with pytest.raises(InputError, match="unknown experiment"):
        resolve_grid(ExperimentConfig(preset="fig9"))
    paper = expand(resolve_grid(ExperimentConfig(preset="paper")))
    assert sum(p["kind"] == "train" for p in paper) == 45 and sum(p["kind"] == "plan" for p in paper) == 5
    assert {p["minutes"] for p in paper if p["kind"] == "train"} == {15.0}
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "x").write_text("")
    with pytest.raises(InputError, match="not an experiment folder"):
        run_experiment(ExperimentConfig(preset="fig4", out=str(tmp_path / "other")))


@pytest.mark.slow  # a third whole experiment: make test-slow
def test_a_data_set_without_exactly_n_states_falls_back_to_the_next(tmp_path):
    """Trial seed 0's 300 random steps (seed 1000) hold no threshold giving exactly 26 states;
    the trial takes the seed's next data set (seed 11000) instead of failing."""
    from modelac_cli.pipeline.experiment.trial import run_trial

    grid = tmp_path / "grid.toml"
    grid.write_text(TINY.replace("states = [13]", "states = [26]").replace('methods = ["modelac", "rnd-dp"]', 'methods = ["rnd-dp"]'))
    payload = next(p for p in expand(resolve_grid(ExperimentConfig(preset=None, grid_file=str(grid), trials=1, minutes=0.02))) if p["kind"] == "train")
    out = run_trial(payload, str(tmp_path / "run"), str(tmp_path / "cache"))
    assert out["result"]["data_seed"] == 11_000 and out["result"]["train"]["n_states"] == 26
    assert sorted(p.name for p in (tmp_path / "cache").glob("*.h5")) == ["random-crawler-300-s1000.h5", "random-crawler-300-s11000.h5"]


@pytest.mark.parametrize("path", sorted((Path(__file__).resolve().parents[2] / "grids").glob("*.toml")), ids=lambda p: p.name)
def test_the_grid_files_shipped_in_grids_resolve(path):
    """The grids a user starts from must resolve; lambda-0.8 is figures 4-6 of modelac and ac at lambda 0.8."""
    grid = resolve_grid(ExperimentConfig(preset=None, grid_file=str(path)))
    payloads = expand(grid)
    train = [p for p in payloads if p["kind"] == "train"]
    assert len(train) == len(grid.methods) * len(grid.states) * grid.trials > 0
    if path.name == "lambda-0.8.toml":
        assert {p["method"] for p in train} == {"modelac", "ac"} and sorted({p["states"] for p in train}) == [13, 24, 46]
        assert all(p["train"] == {"preset": "paper", "lam": 0.8} for p in train) and grid.trials == 5
