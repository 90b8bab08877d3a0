"""Learning curves read back from run folders, for `modelac plot`.

Two sources, each a list of `RunCurve`:
- a `train` folder (config.json + curve.csv): one curve, the reward per second of robot time of
  every window of `curve_every` steps while training (kind `window`; the reward is forward travel
  in mm, minus the crawler's turning penalty); its states are the fixed count of a --freeze-states run,
  else "online" (the representation grew during the run, so seeds end with different counts);
- an `experiment` folder (experiment.json + trials/*/result.json): one curve per training
  trial, either the evaluated checkpoints (kind `eval`: fresh robots, the numbers of the
  experiment's figures) or the training windows stored with it (kind `window`).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.pipeline.pictures.curve import read_curve

CURVE_KINDS = ("eval", "window")


@dataclass(frozen=True)
class RunCurve:
    """One run's curve. minutes: (K,) robot time in minutes; speed: (K,) mm/s of robot time."""

    method: str
    states: int | None
    """Fixed number of states; None: grown online during the run."""
    seed: int
    robot: str
    kind: str
    minutes: np.ndarray
    speed: np.ndarray
    source: str
    preset: str = "default"
    """The train preset the run's settings started from (train --preset)."""

    def group(self, with_preset: bool = False) -> str:
        """`method, N states` (and the preset when runs of several presets are plotted together)."""
        label = f"{self.method}, {self.states} states" if self.states is not None else f"{self.method}, states grown online"
        return f"{label}, {self.preset} preset" if with_preset else label


def _json(path: Path) -> dict:
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"{path}: cannot read ({exc})") from None


def from_train_folder(folder: Path) -> list[RunCurve]:
    config = _json(folder / "config.json").get("config", {})
    curve_path = folder / "curve.csv"
    if not curve_path.is_file():
        raise InputError(f"{folder}: train folder without curve.csv (the run wrote no curve row yet)")
    try:
        rows = read_curve(curve_path)
    except (ValueError, KeyError) as exc:
        raise InputError(f"{curve_path}: damaged curve ({exc})") from None
    if not rows:
        return []
    states = int(rows[-1]["n_states"]) if config.get("freeze_states") else None
    return [RunCurve(method=str(config.get("method", "?")), states=states, seed=int(config.get("seed", 0)),
                     robot=str(config.get("robot", "crawler")), kind="window",
                     minutes=np.array([r["robot_time_s"] for r in rows]) / 60.0, speed=np.array([r["speed_window_mm_s"] for r in rows]),
                     source=str(folder), preset=str(config.get("preset", "paper")))]


def from_experiment_folder(folder: Path, kind: str) -> list[RunCurve]:
    robot = str(_json(folder / "experiment.json").get("grid", {}).get("robot", "crawler"))
    curves = []
    for path in sorted((folder / "trials").glob("*/result.json")):
        trial = _json(path)
        payload, result = trial.get("payload", {}), trial.get("result", {})
        if payload.get("kind") != "train":
            continue
        points = result.get("curve", []) if kind == "eval" else result.get("train_curve", [])
        key = "speed_mm_s" if kind == "eval" else "speed_window_mm_s"
        if not points:
            continue
        curves.append(RunCurve(method=str(payload["method"]), states=int(payload["states"]), seed=int(payload["seed"]), robot=robot,
                               kind=kind, minutes=np.array([p["robot_time_s"] for p in points]) / 60.0,
                               speed=np.array([p[key] for p in points]), source=str(path.parent),
                               preset=str(payload.get("train", {}).get("preset", "default"))))
    return curves


def is_experiment(folder: Path) -> bool:
    return (folder / "experiment.json").is_file()


def load(paths: list[str], kind: str | None) -> tuple[list[RunCurve], str]:
    """Every curve of the given folders and the kind used: `eval` when every folder is an
    experiment (unless kind says otherwise), else `window`."""
    folders = [Path(p) for p in paths]
    for folder in folders:
        if not folder.is_dir():
            raise InputError(f"{folder}: not a folder (give train run folders or experiment folders)")
        if not is_experiment(folder) and not (folder / "config.json").is_file():
            raise InputError(f"{folder}: neither a train run folder (config.json) nor an experiment folder (experiment.json)")
    all_experiments = all(is_experiment(f) for f in folders)
    kind = kind or ("eval" if all_experiments else "window")
    if kind not in CURVE_KINDS:
        raise InputError(f"--curve must be one of {', '.join(CURVE_KINDS)}, got {kind!r}")
    if kind == "eval" and not all_experiments:
        raise InputError("--curve eval needs experiment folders only: a train folder holds training windows, not evaluations")
    curves = []
    for folder in folders:
        curves += from_experiment_folder(folder, kind) if is_experiment(folder) else from_train_folder(folder)
    if not curves:
        raise InputError("no learning curve in the given folders (no finished training trial or curve row)")
    return curves, kind
