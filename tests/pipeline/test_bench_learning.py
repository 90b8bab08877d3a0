"""bench/learning.py keeps a finished run rather than overwrite it with a run of other settings."""

import json

import numpy as np
import pytest

from tests.conftest import load_bench


def test_a_finished_run_of_other_settings_is_refused_not_overwritten(tmp_path):
    bench = load_bench("learning")
    job = {"method": "modelac", "seed": 3, "minutes": 15.0, "model": "model-13.h5", "folder": str(tmp_path),
           "eval_steps": 500, "overrides": {}, "preset": "default", "freeze": True, "robot": "crawler"}
    bench.check_folders([job])  # nothing stored yet
    out = bench.run_folder(job)
    out.mkdir()
    (out / "result.json").write_text(json.dumps({"job": {k: v for k, v in job.items() if k != "folder"}}))
    bench.check_folders([job])  # the same run: its result is reused
    other = {**job, "model": "model-24.h5"}
    with pytest.raises(SystemExit, match="own --out"):
        bench.check_folders([other])
    assert (out / "result.json").exists()


def test_an_adjusted_representation_is_fitted_with_adj_and_kept_apart(tmp_path):
    """--adjust K fits the representation with K rounds of Adj, in a file of its own, so a row with
    Adj never reuses the plain representation of the same folder (or the other way round)."""
    from modelac_cli.pipeline import snapshots

    bench = load_bench("learning")
    plain = bench.shared_model(tmp_path, 300, 10, data_seed=7)
    adjusted = bench.shared_model(tmp_path, 300, 10, data_seed=7, adjust=2)
    assert plain != adjusted and plain.exists() and adjusted.exists()
    a, b = snapshots.read(plain), snapshots.read(adjusted)
    assert json.loads(a.attrs["config"])["adjust"] == 0 and json.loads(b.attrs["config"])["adjust"] == 2
    pa, pb = a.groups["representation"]["points"], b.groups["representation"]["points"]
    assert pa.shape == pb.shape == (10, pa.shape[1])  # the same data, the same number of states
    assert not np.allclose(pa, pb)  # Adj moved the points


# ---------------------------------------------------------------- sample efficiency (issue 27)

import math


@pytest.mark.parametrize("speeds, threshold, expected", [
    ([0.0, 50.0, 150.0, 200.0], 100.0, 1.5),  # crosses between minutes 1 and 2: 1 + (100 - 50) / (150 - 50)
    ([-20.0, 10.0, 40.0, 90.0], 100.0, math.inf),  # never
    ([120.0, 10.0, 200.0, 0.0], 100.0, 0.0),  # starts above
    ([0.0, 100.0, 0.0, 0.0], 100.0, 1.0),  # reaches it exactly at a checkpoint
    ([0.0, 120.0, 50.0, 300.0], 100.0, 1 / 1.2),  # the first crossing counts, not a later one: 100 / 120 of the first minute
])
def test_minutes_to_a_threshold_by_hand(speeds, threshold, expected):
    bench = load_bench("learning")
    assert bench.minutes_to([0, 1, 2, 3], speeds, threshold) == pytest.approx(expected)


def test_minutes_between_checkpoints_of_other_spacing():
    bench = load_bench("learning")
    assert bench.minutes_to([0, 2.5, 5.0], [0.0, 30.0, 90.0], 60.0) == pytest.approx(2.5 + 2.5 * 30 / 60)


def test_runs_that_never_get_there_count_beyond_the_budget():
    bench = load_bench("learning")
    assert bench.median_minutes([1.0, 2.0, math.inf]) == 2.0
    assert bench.median_minutes([1.0, math.inf, math.inf]) == math.inf
    assert bench.median_minutes([1.0, 3.0, math.inf, math.inf]) == math.inf  # the middle two: 3 and beyond
    assert bench.median_minutes([1.0, 3.0, 4.0, math.inf]) == 3.5
    assert bench.shown_minutes(math.inf, 15) == ">15" and bench.shown_minutes(2.25, 15) == "2.2"


def test_checkpoints_every_minute_up_to_the_budget():
    bench = load_bench("learning")
    assert bench.checkpoint_bounds(15, 1) == list(range(16))
    assert bench.checkpoint_bounds(5, 2) == [0, 2, 4]
    assert bench.checkpoint_bounds(0.3, 0.1) == pytest.approx([0, 0.1, 0.2, 0.3])
    assert bench.checkpoint_bounds(15, 0) == []


def test_efficiency_reads_per_seed_curves_and_random_as_a_constant_row():
    bench = load_bench("learning")
    pts = lambda speeds: {"points": [{"minute": m, "speed_mm_s": v} for m, v in zip([0, 1, 2], speeds)]}
    results = [
        {"method": "ac", "seed": 0, "curve": pts([0, 100, 300])},  # 0.25 of 400 = 100 at 1.0; 0.5 = 200 at 1.5
        {"method": "ac", "seed": 1, "curve": pts([0, 0, 150])},  # 100 at 1 + 100/150; 200 never
        {"method": "ac", "seed": 2, "curve": pts([250, 0, 0])},  # both at 0
        {"method": "random", "seed": 0, "stochastic_mm_s": -5.0},
        {"method": "random", "seed": 1, "stochastic_mm_s": 5.0},
    ]
    eff = bench.efficiency(results, best=400.0, budget=2.0)
    ac = eff["ac"]
    assert [ac["per_seed"][s]["to_half"] for s in "012"] == pytest.approx([1.5, math.inf, 0.0])
    assert ac["to_quarter_median"] == pytest.approx(1.0) and ac["to_half_median"] == pytest.approx(1.5)
    assert ac["curve"]["median"] == [0.0, 0.0, 150.0] and ac["curve"]["q75"] == [125.0, 50.0, 225.0]
    assert eff["random"]["curve"]["median"] == [0.0, 0.0] and eff["random"]["to_half_median"] == math.inf
    text = bench.efficiency_table(eff, 400.0, 2.0, "sampled")
    assert "| ac | 3 | 1.0 | 3/3 | 1.5 | 2/3 |" in text and "| random | 2 | >2 | 0/2 | >2 | 0/2 |" in text


@pytest.fixture(scope="module")
def short_runs(tmp_path_factory):
    """Two benchmark trials of ac on the crawler, 0.3 robot-minutes, a tiny evaluation: one with
    the evaluation curve every 0.1 minutes, one without."""
    bench = load_bench("learning")
    d = tmp_path_factory.mktemp("bench-curve")
    model = bench.shared_model(d / "data", 300, 13, data_seed=7)
    job = {"method": "ac", "seed": 1, "minutes": 0.3, "model": str(model), "eval_steps": 20, "overrides": {}, "preset": "default",
           "freeze": True, "robot": "crawler"}
    (d / "plain").mkdir()
    (d / "curved").mkdir()
    plain = bench.trial({**job, "folder": str(d / "plain")})
    curved = bench.trial({**job, "folder": str(d / "curved"), "curve": {"every_min": 0.1, "policy": "sampled"}})
    return bench, plain, curved, d


def test_checkpoints_do_not_change_the_run_or_its_final_evaluation(short_runs):
    bench, plain, curved, d = short_runs
    keys = ("train_steps", "train_robot_min", "train_reward_per_s", "train_reward_per_s_last_window", "greedy_mm_s", "stochastic_mm_s")
    assert {k: curved[k] for k in keys} == {k: plain[k] for k in keys}
    assert (d / "curved" / "ac-s1" / "log.h5").read_bytes() != b""  # the run is there
    from tests.h5data import datasets

    a, b = datasets(d / "plain" / "ac-s1" / "snapshot.h5"), datasets(d / "curved" / "ac-s1" / "snapshot.h5")
    np.testing.assert_array_equal(a["policy/theta"], b["policy/theta"])


def test_a_checkpoint_is_the_learner_after_the_first_step_reaching_its_minute(short_runs):
    from modelac_cli.store.episode_log import read_log
    from tests.h5data import datasets

    bench, plain, curved, d = short_runs
    run = d / "curved" / "ac-s1"
    points = curved["curve"]["points"]
    assert [p["minute"] for p in points] == pytest.approx([0, 0.1, 0.2, 0.3])
    durations = read_log(run / "log.h5").steps["duration_s"]
    t, elapsed = 0.0, []
    for dur in durations:  # robot time after each step, summed in order as the run sums it
        t += float(dur)
        elapsed.append(t)
    for p in points[1:]:
        n = next(i + 1 for i, x in enumerate(elapsed) if x >= p["minute"] * 60.0)
        assert p["step"] == n and p["robot_time_s"] == pytest.approx(elapsed[n - 1])
    assert points[0]["step"] == 0
    assert points[-1]["step"] == curved["train_steps"]  # the budget's checkpoint is where the run stopped ...
    last = datasets(sorted((run / "minutes").glob("minute-*.h5"))[-1])
    final = datasets(run / "snapshot.h5")
    np.testing.assert_array_equal(last["policy/theta"], final["policy/theta"])  # ... the final learner
    assert points[-1]["speed_mm_s"] == curved["stochastic_mm_s"]  # evaluated as the final one is
    first = datasets(run / "minutes" / "minute-000.00.h5")
    assert not np.any(first["policy/theta"])  # minute 0: the untrained actor


def test_a_stored_curve_is_reused_and_a_changed_one_recomputed(short_runs):
    bench, plain, curved, d = short_runs
    job = {"method": "ac", "seed": 1, "minutes": 0.3, "model": str(next((d / "data").glob("model-13.h5"))), "eval_steps": 20, "overrides": {},
           "preset": "default", "freeze": True, "robot": "crawler", "folder": str(d / "curved")}
    again = bench.trial({**job, "curve": {"every_min": 0.1, "policy": "sampled"}})
    assert again["curve"] == curved["curve"]
    coarser = bench.trial({**job, "curve": {"every_min": 0.15, "policy": "sampled"}})
    assert [p["minute"] for p in coarser["curve"]["points"]] == pytest.approx([0, 0.15, 0.3])
    assert coarser["curve"]["points"][-1]["speed_mm_s"] == curved["curve"]["points"][-1]["speed_mm_s"]


def test_a_run_without_a_curve_gains_one_without_training_again(short_runs):
    """A row run with --checkpoint-minutes 0 keeps its run when asked again with checkpoints: the
    curve is rebuilt from its log, the log and snapshot stay the files they were."""
    bench, plain, curved, d = short_runs
    run = d / "plain" / "ac-s1"
    before = {name: (run / name).stat().st_mtime_ns for name in ("log.h5", "snapshot.h5", "result.json")}
    job = {"method": "ac", "seed": 1, "minutes": 0.3, "model": str(d / "data" / "model-13.h5"), "eval_steps": 20, "overrides": {},
           "preset": "default", "freeze": True, "robot": "crawler", "folder": str(d / "plain")}
    bench.check_folders([{**job, "curve": {"every_min": 0.1, "policy": "sampled"}}])  # not "other settings"
    gained = bench.trial({**job, "curve": {"every_min": 0.1, "policy": "sampled"}})
    assert {name: (run / name).stat().st_mtime_ns for name in before} == before
    assert gained["curve"]["points"] == curved["curve"]["points"]  # the same run, the same curve
    with pytest.raises(SystemExit, match="other settings"):
        bench.check_folders([{**job, "minutes": 0.4}])  # a changed run is still refused


def test_a_task_row_collects_fits_and_names_its_files_and_figures_for_its_task(tmp_path):
    """bench/learning.py --task backward: its random data is paid for backward, its model is
    backward's, its files and run folders carry the task, and its result keys name the task's
    speed (forward's keep their names)."""
    from modelac_cli.pipeline import snapshots
    from modelac_cli.store.episode_log import read_log

    bench = load_bench("learning")
    model = bench.shared_model(tmp_path, 200, 8, data_seed=5, task="backward")
    assert model.name == "model-8-backward.h5" and snapshots.read(model).attrs["task"] == "backward"
    assert read_log(tmp_path / "random-backward.h5").attrs["task"] == "backward"
    job = {"method": "ac", "seed": 1, "folder": str(tmp_path)}
    assert bench.run_folder(job).name == "ac-s1" and bench.run_folder({**job, "task": "turn-left"}).name == "ac-s1-turn-left"
    assert bench.names()["greedy"] == "greedy_mm_s" and bench.names("turn-left")["greedy"] == "greedy_left_turn_rate_deg_s"
    assert bench.names("backward")["unit"] == "mm/s" and bench.names("turn-right")["unit"] == "deg/s"


def test_best_gait_ranks_cycles_by_the_tasks_speed():
    """bench/best_gait.py --task: the same cycle from the same reset turns left at minus its
    right-turn rate, and walks backward at minus its forward speed."""
    bench = load_bench("best_gait")
    measured = {}
    for task in ("forward", "backward", "turn-left", "turn-right"):
        bench._open("crawler", task)
        measured[task] = bench.speed(((4, 3), 40))[1]
        bench._robot.close()
    assert measured["turn-left"] == pytest.approx(-measured["turn-right"], rel=1e-12)
    assert measured["backward"] == pytest.approx(-measured["forward"], rel=1e-12)
    assert abs(measured["turn-left"]) > 5.0  # deg/s: cycle 4,3 turns, so the signs say something


@pytest.fixture(scope="module")
def forward_row(tmp_path_factory):
    """A forward --own-data row of one seed (3): its random data and model in data-s3, an ac run of
    0.2 robot-minutes in ac-s3 (growing states), evaluated over 20 steps."""
    bench = load_bench("learning")
    source = tmp_path_factory.mktemp("forward-row")
    model = bench.shared_model(source / "data-s3", 300, 8, data_seed=2003)
    bench.trial({"method": "ac", "seed": 3, "minutes": 0.2, "model": str(model), "eval_steps": 20, "overrides": {}, "preset": "default",
                 "freeze": False, "robot": "crawler", "folder": str(source)})
    return bench, source


def test_a_reuse_row_starts_from_the_forward_runs_logs_and_its_curve_from_the_planned_start(forward_row, tmp_path):
    """--reuse-from: seed k reuses the forward run ac-sk's log and its random log (reuse-random
    the random log alone), the run folder records them, minute 0 of the curve is the planned
    start (the learner train builds from the plan, before any step), the last checkpoint is the
    final learner, and the plan alone is evaluated beside it."""
    from modelac_cli.pipeline.train.reuse import PLAN_FILE
    from tests.h5data import datasets

    bench, source = forward_row
    logs = bench.reuse_logs(source, "reuse", 3)
    assert logs == [str(source / "ac-s3" / "log.h5"), str(source / "data-s3" / "random.h5")]
    assert bench.reuse_logs(source, "reuse-random", 3) == [str(source / "data-s3" / "random.h5")]
    with pytest.raises(SystemExit, match="no .*ac-s4"):
        bench.reuse_logs(source, "reuse", 4)
    job = {"method": "reuse", "seed": 3, "minutes": 0.1, "model": None, "eval_steps": 20, "overrides": {}, "preset": "default", "freeze": False,
           "robot": "crawler", "task": "backward", "logs": logs, "folder": str(tmp_path / "back"), "curve": {"every_min": 0.05, "policy": "sampled"}}
    result = bench.trial(job)
    run = tmp_path / "back" / "reuse-s3-backward"
    recorded = json.loads((run / "reuse.json").read_text())["logs"]
    assert [r["path"] for r in recorded] == logs
    points = result["curve"]["points"]
    assert [p["minute"] for p in points] == pytest.approx([0, 0.05, 0.1]) and points[0]["step"] == 0
    assert points[-1]["step"] == result["train_steps"] and points[-1]["backward_speed_mm_s"] == result["stochastic_backward_speed_mm_s"]
    start = datasets(run / "minutes" / "minute-000.00.h5")
    assert np.any(start["policy/theta"])  # the planned start, not the untrained actor
    final = datasets(run / "snapshot.h5")
    np.testing.assert_array_equal(datasets(sorted((run / "minutes").glob("minute-*.h5"))[-1])["policy/theta"], final["policy/theta"])
    plan_alone = bench.evaluate(bench.EvaluateConfig(snapshot=str(run / PLAN_FILE), steps=20, trials=3, seed=10_003, task="backward"))
    assert result["plan_backward_speed_mm_s"] == plan_alone["backward_speed_mm_s"]


def test_offline_plans_of_a_row_use_the_runs_model_its_log_and_its_random_log(forward_row):
    """bench/offline_plan.py: per seed the own plan is planned on the run's snapshot (its grown
    points, the pose before), the fit plan on a fit of the run's log alone, the random plans on
    the random log (rnd-dp without the pose before); every plan is evaluated with the run's own
    protocol (its result.json's evaluation steps and seeds), and a stored result is reused."""
    import subprocess
    import sys

    from modelac_cli.pipeline import snapshots
    from tests.conftest import REPO

    _, source = forward_row
    run = subprocess.run([sys.executable, str(REPO / "bench" / "offline_plan.py"), "--runs", str(source), "--states", "8", "--jobs", "1"],
                         capture_output=True, text=True, cwd=REPO, timeout=600)
    assert run.returncode == 0, run.stderr
    result = json.loads((source / "offline" / "s3.json").read_text())
    trained = json.loads((source / "ac-s3" / "result.json").read_text())
    assert result["trained_mm_s"] == trained["stochastic_mm_s"] and result["settings"]["eval_steps"] == 20
    rep = {k: snapshots.read(source / "offline" / f"plan-{k}-s3.h5").groups["representation"] for k in ("own", "fit", "random", "rnd-dp")}
    run_points = snapshots.read(source / "ac-s3" / "snapshot.h5").groups["representation"]["points"]
    np.testing.assert_array_equal(rep["own"]["points"], run_points)
    random_points = snapshots.read(source / "data-s3" / "model-8.h5").groups["representation"]["points"]
    np.testing.assert_array_equal(rep["random"]["points"], random_points)  # the README pipeline's points of that log
    assert int(rep["rnd-dp"]["prev_pose"]) == 0
    assert all(int(rep[k]["prev_pose"]) == 1 for k in ("own", "fit", "random"))
    own = result["plans_mm_s"]["own"]
    assert f"| 3 | {trained['stochastic_mm_s']:.1f} | {own:.1f} | {own / trained['stochastic_mm_s']:.2f} |" in run.stdout
    again = subprocess.run([sys.executable, str(REPO / "bench" / "offline_plan.py"), "--runs", str(source), "--states", "8", "--jobs", "1"],
                           capture_output=True, text=True, cwd=REPO, timeout=600)
    assert again.stdout == run.stdout


def test_compare_rows_pairs_seeds_by_hand(tmp_path):
    """bench/compare_rows.py on two hand-made rows of 5 seeds: medians of minutes to half (a seed
    that never got there counted beyond the budget), their ratio, and the signed-rank test of the
    speeds at the asked minute, the second row 10 faster on every seed."""
    import subprocess
    import sys

    from tests.conftest import REPO

    def row(name: str, halves: list[float], speeds: list[float], budget: float):
        folder = tmp_path / name
        folder.mkdir()
        per_seed = {str(s): {"to_quarter": 0.5, "to_half": h} for s, h in enumerate(halves)}
        for s, v in enumerate(speeds):
            (folder / f"ac-s{s}-backward").mkdir()
            points = [{"minute": 0.0, "step": 0, "robot_time_s": 0.0, "backward_speed_mm_s": 0.0},
                      {"minute": 5.0, "step": 9, "robot_time_s": 300.0, "backward_speed_mm_s": v}]
            (folder / f"ac-s{s}-backward" / "eval-curve.json").write_text(json.dumps({"points": points}))
        data = {"task": "backward", "best_gait_backward_speed_mm_s": 500.0, "budget_min": budget,
                "methods": {"ac": {"per_seed": per_seed, "curve": {"median": [0.0, float(np.median(speeds))]}}}}
        path = folder / "sample-efficiency-backward.json"
        path.write_text(json.dumps(data))
        return path

    inf = float("inf")
    a = row("scratch", [6.0, 9.0, inf, 12.0, inf], [100.0, 120.0, 80.0, 150.0, 60.0], 15.0)
    b = row("reuse", [1.0, 2.0, 3.0, 4.0, inf], [110.0, 130.0, 90.0, 160.0, 70.0], 5.0)
    run = subprocess.run([sys.executable, str(REPO / "bench" / "compare_rows.py"), str(a), str(b), "--label", "scratch", "--label", "reuse"],
                         capture_output=True, text=True, cwd=REPO, timeout=120)
    assert run.returncode == 0, run.stderr
    assert "| scratch | 5 | 0.5 | 5/5 | 12.0 | 3/5 | 100.0 | 100.0 | 6.0 9.0 >15 12.0 >15 |" in run.stdout
    assert "| reuse | 5 | 0.5 | 5/5 | 3.0 | 4/5 | 110.0 | 110.0 | 1.0 2.0 3.0 4.0 >5 |" in run.stdout
    assert "median minutes to half 12.0 against 3.0 (ratio 4.00)" in run.stdout
    assert "median of the differences +10.0 (reuse minus scratch), Wilcoxon signed-rank p = 0.062 over 5 pairs" in run.stdout


def test_the_offline_row_plans_from_the_random_log_the_seed_started_from(tmp_path):
    """bench/learning.py moves on to random-(2000 + k + 10000 j).h5 where random.h5 cannot be
    fitted to exactly --states points; offline_plan.py reads that choice from model-STATES.h5's
    config (its one log), and falls back on random.h5 where there is no model or its log is gone."""
    import h5py

    started_from = load_bench("offline_plan").started_from
    data = tmp_path / "data-s313"
    data.mkdir()
    other = data / "random-12313.h5"
    other.write_bytes(b"")
    with h5py.File(data / "model-13.h5", "w") as f:
        f.attrs["config"] = json.dumps({"logs": [str(other)], "states": 13})
    assert started_from(data, 13) == other
    assert started_from(data, 24) == data / "random.h5"  # no model-24.h5
    other.unlink()
    assert started_from(data, 13) == data / "random.h5"
