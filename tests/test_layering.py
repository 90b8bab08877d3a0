"""Dependencies point one way: cli -> pipeline -> (core, store, backends); core is pure (DESIGN 5)."""

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "modelac_cli"

# layer -> modules it must never import (prefix match)
FORBIDDEN = {
    "core": ["modelac_cli.", "h5py", "pybullet", "typer", "rich", "serial", "matplotlib"],
    "store": ["modelac_cli.backends", "modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.core", "pybullet", "typer", "rich"],
    "backends": ["modelac_cli.store", "modelac_cli.pipeline", "modelac_cli.cli", "modelac_cli.core", "h5py", "typer", "rich"],
    "pipeline": ["modelac_cli.cli", "typer", "rich"],
}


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
        for name in imports_of(path):
            own_layer = name.startswith(f"modelac_cli.{layer}")
            if not own_layer and any(name == f.rstrip(".") or name.startswith(f if f.endswith(".") else f + ".") or name == f for f in FORBIDDEN[layer]):
                bad.append(f"{path.relative_to(PACKAGE)} imports {name}")
    assert not bad, bad
