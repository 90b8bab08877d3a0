"""A lab variant's settings are spelled in the lab only (docs/lab/README.md, "Running a lab variant").

No field of a lab variant's settings (`lab_fields()`) is an identifier, or a string that is a key
(a dict key or attribute name), anywhere in modelac_cli outside modelac_cli/lab/, except the words
ALLOWED below, which have another meaning in the product; and not even those are read off a
train config outside the lab (`config.prev_pose`). Prose (comments, docstrings, messages) may
name a setting: it is read, not run."""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

from modelac_cli.lab import lab_fields

PACKAGE = Path(__file__).resolve().parents[1] / "modelac_cli"

ALLOWED = {
    "prev_pose": "the representation's flag (fit-model --prev-pose, the snapshot attribute prev_pose) that the product's "
                 "--prev-pose-bias sets too; the lab's own setting is read in lab/prev_pose.py only",
    "policies": "the policy names of a Minari export (pipeline/interop/minari_io.py), no population",
}
"""Lab field names the product uses in another meaning: name -> why."""

OWN_SETTING = {("prev_pose", "pipeline/fit_model.py"): "fit-model's own --prev-pose (FitModelConfig), a product option"}
"""(allowed word, file) where a config of another command has a setting of that name."""
CONFIG_NAMES = re.compile(r"(.*config|cfg|tcfg)$")
"""Names of variables that hold a TrainConfig (a lab field read off one is the lab's setting)."""
KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")


def _string_key(token: str) -> str | None:
    """The content of a string literal that reads as one identifier (a state-dict key, a keyword
    name), else None."""
    try:
        value = ast.literal_eval(token)
    except (ValueError, SyntaxError):
        return None
    return value if isinstance(value, str) and KEY.fullmatch(value) else None


def leaks(package: Path, names: set[str], allowed: dict[str, str]) -> list[str]:
    """Where the names appear outside package/lab/: 'file:line: name' for an identifier or a key
    string not allowed, and for any of them read off a config variable."""
    found = []
    for path in sorted(package.rglob("*.py")):
        rel = path.relative_to(package)
        if rel.parts[0] == "lab":
            continue
        tokens = list(tokenize.generate_tokens(io.StringIO(path.read_text(encoding="utf-8")).readline))
        for i, tok in enumerate(tokens):
            if tok.type == tokenize.NAME:
                word = tok.string
            elif tok.type == tokenize.STRING:
                word = _string_key(tok.string)
            else:
                continue
            if word not in names:
                continue
            off_config = (tok.type == tokenize.NAME and i >= 2 and tokens[i - 1].string == "."
                          and tokens[i - 2].type == tokenize.NAME and CONFIG_NAMES.fullmatch(tokens[i - 2].string)
                          and (word, rel.as_posix()) not in OWN_SETTING)
            if word not in allowed or off_config:
                found.append(f"{rel}:{tok.start[0]}: {word}" + (" (read off a config)" if off_config else ""))
    return found


def test_no_lab_setting_is_spelled_outside_the_lab():
    names = set(lab_fields())
    assert names, "no lab fields"
    assert not leaks(PACKAGE, names, ALLOWED)


def test_every_allowed_word_is_a_lab_field_with_a_reason_and_still_needed():
    """The allowlist stays short and true: each entry names a lab field, gives its reason, and
    is used outside the lab (else it goes)."""
    names = set(lab_fields())
    for word, reason in ALLOWED.items():
        assert word in names and len(reason.split()) >= 5, word
        assert leaks(PACKAGE, {word}, {}), f"{word} is no longer used outside the lab: drop it from ALLOWED"
    assert all(word in ALLOWED and (PACKAGE / path).exists() for word, path in OWN_SETTING)


def test_the_check_finds_a_setting_spelled_in_the_core(tmp_path):
    """What the check catches: an identifier, a key string, a setting read off a config; and what
    it leaves: prose, and an allowed word used in its product meaning."""
    core = tmp_path / "core"
    core.mkdir()
    (core / "learner.py").write_text(
        '"""Discount per second: gamma_per_s in a docstring is prose."""\n'
        "def step(gamma_per_s=0.0):  # the keyword: caught\n"
        "    d = {'td_scale': 'none'}  # the key string: caught\n"
        "    note = 'a td_scale of none'  # a message: prose\n"
        "    return rep.prev_pose, config.prev_pose  # the product's flag; the lab's setting off a config: caught\n")
    (tmp_path / "lab").mkdir()
    (tmp_path / "lab" / "own.py").write_text("gamma_per_s = 0.3\n")
    found = leaks(tmp_path, {"gamma_per_s", "td_scale", "prev_pose"}, {"prev_pose": "the product's flag"})
    assert found == ["core/learner.py:2: gamma_per_s", "core/learner.py:3: td_scale",
                     "core/learner.py:5: prev_pose (read off a config)"]
