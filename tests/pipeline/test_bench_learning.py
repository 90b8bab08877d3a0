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
