"""Dependencies point one way: cli -> pipeline -> (core, store, backends, emulator); core is pure (DESIGN 5).

Inside backends: the interface (base.py) and the robot descriptions (spec.py, settings.py) import
no robot; robots are opened through the registry only; the emulator (a development tool) is no
backend: backends never import it, and it reaches pybullet through the same world object."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "modelac_cli"

# layer -> modules it must never import (prefix match)
FORBIDDEN = {
    "cli": ["modelac_cli.core", "modelac_cli.store", "modelac_cli.backends", "modelac_cli.emulator", "pybullet", "h5py", "matplotlib", "serial"],
    "core": ["modelac_cli.", "h5py", "pybullet", "typer", "rich", "serial", "matplotlib"],
    "store": ["modelac_cli.backends", "modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.core", "pybullet", "typer", "rich"],
    "backends": ["modelac_cli.store", "modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.core", "modelac_cli.emulator", "h5py", "typer", "rich"],
    "emulator": ["modelac_cli.store", "modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.core", "h5py", "typer", "rich", "pybullet"],
    "pipeline": ["modelac_cli.cli", "typer", "rich"],
    "lab": ["modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.store", "modelac_cli.backends", "modelac_cli.emulator",
            "modelac_cli.core", "numpy", "scipy", "h5py", "pybullet", "typer", "rich"],
}
SUBLAYERS = {"lab/learners": ["modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.store", "modelac_cli.backends",
                              "modelac_cli.emulator", "h5py", "pybullet", "typer", "rich"]}
"""Folders of a layer with rules of their own: the lab's heavy half (its learners and extensions on
numpy and core, imported only when a learner is made) may use what the lab's light modules may not."""


EXCEPT = {"cli": {"modelac_cli.backends.robot_folder"}}
"""Imports a layer keeps despite FORBIDDEN: cli lists the robot names for --robot from the robot
descriptions, so that `--help` loads no pipeline."""


def imports_of(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(), filename=str(path))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


@pytest.mark.parametrize("layer", sorted(FORBIDDEN))
def test_layer_imports_point_one_way(layer):
    files = sorted((PACKAGE / layer).rglob("*.py"))
    assert files, f"no modules in {layer}"
    bad = []
    for path in files:
        rel = path.relative_to(PACKAGE).as_posix()
        forbidden = next((rules for folder, rules in SUBLAYERS.items() if rel.startswith(folder + "/")), FORBIDDEN[layer])
        for name in imports_of(path):
            own_layer = name.startswith(f"modelac_cli.{layer}")
            if not own_layer and name not in EXCEPT.get(layer, ()) and any(name == f.rstrip(".") or name.startswith(f if f.endswith(".") else f + ".") or name == f for f in forbidden):
                bad.append(f"{path.relative_to(PACKAGE)} imports {name}")
    assert not bad, bad


BACKENDS = "modelac_cli.backends."
ROBOT_MODULES = ("pybullet_robot", "pybullet_world", "real4leg", "serial_link", "serial_safety", "protocol")
"""The concrete robots and what only they use."""
INTERFACE = {"base": set(), "settings": set(), "spec": {"protocol"}, "step_end": set(), "registry": set()}
"""Backends modules that must import no concrete robot; spec.py may use the protocol's pure calibration check."""


def _backends_imported_by(path: Path) -> set[str]:
    return {name[len(BACKENDS):].split(".")[0] for name in imports_of(path) if name.startswith(BACKENDS)}


@pytest.mark.parametrize("module", sorted(INTERFACE))
def test_the_robot_interface_and_the_registry_import_no_robot(module):
    robots = _backends_imported_by(PACKAGE / "backends" / f"{module}.py") & set(ROBOT_MODULES)
    assert robots <= INTERFACE[module], f"backends/{module}.py imports {sorted(robots - INTERFACE[module])}"


def test_outside_backends_robots_are_opened_through_the_registry_only():
    """pipeline, cli and the rest never import a concrete robot module; the emulator uses the world
    object and the protocol, never a robot behind the Robot interface."""
    allowed = {"emulator": {"pybullet_world", "protocol"}}
    bad = []
    for path in sorted(PACKAGE.rglob("*.py")):
        layer = path.relative_to(PACKAGE).parts[0]
        if layer == "backends":
            continue
        robots = _backends_imported_by(path) & set(ROBOT_MODULES)
        extra = robots - allowed.get(layer, set())
        if extra:
            bad.append(f"{path.relative_to(PACKAGE)} imports {sorted(extra)}")
    assert not bad, bad


def test_pybullet_is_imported_by_the_world_object_only():
    """One pybullet world (backends/pybullet_world.py) builds, steps and reads the physics for every
    user (the pybullet robot, the emulator's firmware): no other module imports pybullet, so joint
    lookup and touch reading cannot grow a second copy (camera.py is handed the module)."""
    importers = sorted(
        str(path.relative_to(PACKAGE)) for path in PACKAGE.rglob("*.py")
        if any(name == "pybullet" or name.startswith("pybullet.") for name in imports_of(path))
    )
    assert importers == ["backends/pybullet_world.py"], importers


PIPELINE = PACKAGE / "pipeline"
PARTS = ("train", "experiment", "interop", "pictures", "robot_check")
"""pipeline/'s subpackages by role; its flat modules are the stages every part shares (collect,
fit-model, plan, evaluate, the decision loop, snapshots)."""
IMPORTED_BY = {"train": {"experiment"}, "experiment": set()}
"""Which other parts may import a part: train sits below experiment only; experiment is the top
(a grid of train runs), imported by no other part but for the exception below."""
PART_EXCEPT = {("pictures/plot_runs.py", "modelac_cli.pipeline.experiment.report")}
"""plot draws run folders with the aggregation experiment's report uses."""


def _part_of(module: str) -> str:
    head = module[len("modelac_cli.pipeline."):].split(".")[0]
    return head if head in PARTS else "stages"


@pytest.mark.parametrize("part", sorted(IMPORTED_BY))
def test_pipeline_parts_import_downward(part):
    bad = []
    for path in sorted(PIPELINE.rglob("*.py")):
        rel = path.relative_to(PIPELINE)
        own = rel.parts[0] if len(rel.parts) > 1 else "stages"
        for name in imports_of(path):
            if name.startswith("modelac_cli.pipeline.") and _part_of(name) == part and own != part \
                    and own not in IMPORTED_BY[part] and (rel.as_posix(), name) not in PART_EXCEPT:
                bad.append(f"pipeline/{rel.as_posix()} imports {name}")
    assert not bad, bad


def test_pipeline_is_in_parts():
    """No more than the shared stages lie flat in pipeline/: a new module goes into its part."""
    flat = sorted(p.stem for p in PIPELINE.glob("*.py") if p.stem != "__init__")
    assert {p.name for p in PIPELINE.iterdir() if p.is_dir() and p.name != "__pycache__"} == set(PARTS)
    assert len(flat) <= 12, flat
