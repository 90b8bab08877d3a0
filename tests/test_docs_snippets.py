"""The python snippets of docs/guide/robots.md run as written (issue 30): each ```python block is
extracted and run in a fresh interpreter from a scratch folder, and must exit 0 and print."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GUIDE = REPO / "docs" / "guide" / "robots.md"


def snippets(path: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", path.read_text(), flags=re.S | re.M)


def test_the_guide_has_python_snippets():
    assert len(snippets(GUIDE)) >= 3


@pytest.mark.parametrize("index", range(len(snippets(GUIDE))))
def test_a_snippet_of_the_guide_runs(index, tmp_path):
    code = snippets(GUIDE)[index]
    env = {**os.environ, "PYTHONPATH": str(REPO), "MODELAC_DEBUG": "0"}
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env, timeout=600)
    assert result.returncode == 0, f"snippet {index} of {GUIDE.name}:\n{code}\n{result.stderr}"
    assert result.stdout.strip(), f"snippet {index} printed nothing"
