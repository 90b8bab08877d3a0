"""The grid files shipped in grids/ are valid experiments, and the ones that keep earlier defaults
one command away resolve to those defaults."""

from pathlib import Path

import pytest

from modelac_cli.pipeline.experiment.grid import ExperimentConfig, resolve_grid
from modelac_cli.pipeline.train.config import config_from_table, train_config

GRID_DIR = Path(__file__).resolve().parents[2] / "grids"
GRIDS = sorted(GRID_DIR.glob("*.toml"))


@pytest.mark.parametrize("path", GRIDS, ids=lambda p: p.name)
def test_every_shipped_grid_resolves(path):
    grid = resolve_grid(ExperimentConfig(preset=None, grid_file=str(path)))
    assert grid.name == path.stem and grid.methods and grid.states


def trial_config(name: str, method: str):
    grid = resolve_grid(ExperimentConfig(preset=None, grid_file=str(GRID_DIR / name)))
    return config_from_table(grid.train, method=method)


def test_the_grids_of_earlier_defaults_give_those_defaults_not_todays():
    today = train_config()
    section24 = trial_config("section-24-defaults.toml", "ac")
    # alpha doubled to 0.004 later: docs/lab/notebook.md#25-fresh-representations-the-run-matters-as-much-and-a-larger-step
    assert section24.alpha == 0.002 != today.alpha
    assert (section24.speed_reward, section24.episode_steps, section24.temperature_end) == (today.speed_reward, today.episode_steps, today.temperature_end)
    before = trial_config("previous-defaults.toml", "modelac")
    assert (before.alpha, before.episode_steps, before.speed_reward, before.temperature_end) == (0.002, 0, 0.0, 0.0)
