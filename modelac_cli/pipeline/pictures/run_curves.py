"""Learning curves read back from run folders, for `modelac plot`.

Two sources, each a list of `RunCurve`:
- a `train` folder (config.json + curve.csv): one curve, the reward per second of robot time of
  every window of `curve_every` steps while training (kind `window`; the reward is forward travel
  in mm, minus the crawler's turning penalty: not a forward speed); its states are the fixed count
  of a --freeze-states run, else "online" (the representation grew during the run, so seeds end
  with different counts);
- an `experiment` folder (experiment.json + trials/*/result.json): one curve per training
  trial, either the evaluated checkpoints (kind `eval`: forward speed on fresh robots, the numbers
  of the experiment's figures) or the training windows stored with it (kind `window`).

Every curve carries the settings of its run but the seed (`settings`): runs are seeds of one
group only when those are equal.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from modelac_cli.errors import InputError
from modelac_cli.pipeline.pictures.curve import read_curve, renamed

CURVE_KINDS = ("eval", "window")
QUANTITY = {"eval": "forward_speed_mm_s", "window": "reward_per_s"}
"""What a curve of each kind measures: forward speed evaluated on fresh robots, or the reward per
second of robot time of the training windows."""
NOT_SETTINGS = ("seed", "out", "gui", "port", "id", "kind")
"""Fields of a run's config (or a trial's payload) that do not make it another run than its seeds."""


@dataclass(frozen=True)
class RunCurve:
    """One run's curve. minutes: (K,) robot time in minutes; speed: (K,) per second of robot time,
    forward speed in mm/s (kind eval) or reward per second (kind window, QUANTITY)."""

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
    settings: tuple = ()
    """(name, value) of every setting of the run but its seed (NOT_SETTINGS), sorted: runs whose
    settings are equal are seeds of one group."""

    def base_label(self) -> str:
        """`method, N states` (or states grown online)."""
        return f"{self.method}, {self.states} states" if self.states is not None else f"{self.method}, states grown online"


def settings_of(config: dict) -> tuple:
    """A run's settings as a sorted tuple of (name, value) for grouping: its config but
    NOT_SETTINGS; values made hashable (JSON text for lists and tables)."""
    items = {k: v for k, v in config.items() if k not in NOT_SETTINGS}
    return tuple(sorted((k, v if isinstance(v, (str, int, float, bool, type(None))) else json.dumps(v, sort_keys=True)) for k, v in items.items()))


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
    preset = str(config.get("preset", "paper"))
    return [RunCurve(method=str(config.get("method", "?")), states=states, seed=int(config.get("seed", 0)),
                     robot=str(config.get("robot", "crawler")), kind="window",
                     minutes=np.array([r["robot_time_s"] for r in rows]) / 60.0, speed=np.array([r["reward_per_s_window"] for r in rows]),
                     source=str(folder), preset=preset, settings=settings_of({**config, "preset": preset, "states": states}))]


def from_experiment_folder(folder: Path, kind: str) -> list[RunCurve]:
    robot = str(_json(folder / "experiment.json").get("grid", {}).get("robot", "crawler"))
    curves = []
    for path in sorted((folder / "trials").glob("*/result.json")):
        trial = _json(path)
        payload, result = trial.get("payload", {}), trial.get("result", {})
        if payload.get("kind") != "train":
            continue
        points = result.get("curve", []) if kind == "eval" else [renamed(p) for p in result.get("train_curve", [])]
        key = "speed_mm_s" if kind == "eval" else "reward_per_s_window"
        if not points:
            continue
        train = payload.get("train", {})
        preset = str(train.get("preset", "default"))
        settings = {k: v for k, v in payload.items() if k != "train"}
        curves.append(RunCurve(method=str(payload["method"]), states=int(payload["states"]), seed=int(payload["seed"]), robot=robot,
                               kind=kind, minutes=np.array([p["robot_time_s"] for p in points]) / 60.0,
                               speed=np.array([p[key] for p in points]), source=str(path.parent),
                               preset=preset, settings=settings_of({**settings, **train, "preset": preset})))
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
