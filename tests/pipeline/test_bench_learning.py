"""bench/learning.py keeps a finished run rather than overwrite it with a run of other settings."""

import importlib.util
import json
from pathlib import Path

import pytest


def load_bench():
    path = Path(__file__).resolve().parents[2] / "bench" / "learning.py"
    spec = importlib.util.spec_from_file_location("bench_learning", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_a_finished_run_of_other_settings_is_refused_not_overwritten(tmp_path):
    bench = load_bench()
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
