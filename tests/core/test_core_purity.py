import ast
import subprocess
import sys
from pathlib import Path

import modelac_cli.core

CORE = Path(modelac_cli.core.__file__).parent
ALLOWED_TOP = {"numpy", "scipy", "__future__"}


def test_importing_core_loads_no_heavy_or_package_modules():
    code = (
        "import sys, modelac_cli.core\n"
        "bad = [m for m in sys.modules if m.split('.')[0] in ('h5py', 'pybullet', 'typer', 'rich', 'serial')"
        " or (m.startswith('modelac_cli.') and not m.startswith('modelac_cli.core'))]\n"
        "print(','.join(bad))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=CORE.parents[1])
    assert out.stdout.strip() == ""


def test_core_sources_import_only_numpy_scipy_and_the_standard_library():
    for path in sorted(CORE.glob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                if node.level:  # relative: must stay inside core
                    assert node.level == 1, f"{path.name} reaches outside core"
                    continue
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                assert top in ALLOWED_TOP or top in sys.stdlib_module_names, f"{path.name} imports {name}"


def test_core_does_no_printing_or_file_access():
    for path in sorted(CORE.glob("*.py")):
        tree = ast.parse(path.read_text())
        calls = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
        assert not calls & {"print", "open", "input"}, path.name
