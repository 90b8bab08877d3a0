"""Where commands write: the one rule for every output file (docs/guide/outputs.md).

Every command checks all its output files at once, before it reads an input or moves a robot, with
`check_outputs`. An output is refused (InputError, one line naming the option and the file) when

- its folder does not exist or is not writable, or it is a folder;
- it is one of the command's inputs (the same path, spelled differently or through a hard link);
- two outputs of the command name the same file (`collect --out o.gif --video o.gif`);
- it already exists, unless the command was given `--force`: then it is replaced (files written
  whole are replaced atomically when the new one is complete; a streamed log from the start).

Run folders (`train --out`, `experiment --out`) are not files: they are continued (`--resume`, or
running the experiment again), never replaced; their own checks live with their commands.
"""

from __future__ import annotations

import os
from pathlib import Path

from modelac_cli.errors import InputError

FORCE_HINT = "give --force to replace it, or choose another name"


def same_file(a: str | Path, b: str | Path) -> bool:
    """True when a and b name one file: equal resolved paths, or one inode (a hard link)."""
    a, b = Path(a), Path(b)
    if a.resolve() == b.resolve():
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_writable_folder(folder: Path, what: Path | None = None) -> None:
    """Create and remove a file in `folder`: permissions alone do not tell (root, /proc, read-only mounts)."""
    probe = folder / f".modelac-write-test.{os.getpid()}.tmp"
    try:
        probe.touch()
        probe.unlink()
    except OSError as exc:
        raise InputError(f"{what or folder}: folder {folder} is not writable ({exc.strerror or exc})") from None


def check_output(out: str | Path, *, force: bool = False, hint: str = FORCE_HINT, inputs=(), option: str = "") -> Path:
    """One output file by the rule of this module; returns it as a Path. option: the option
    that names it, for the message."""
    out = Path(out)
    where = f"{option} {out}" if option else str(out)
    parent = out.parent if str(out.parent) else Path(".")
    for given in inputs:
        if given is not None and same_file(out, given):
            raise InputError(f"{where}: is also an input ({given}); write the output to another file")
    if not parent.is_dir():
        raise InputError(f"{where}: folder {parent} does not exist")
    if out.is_dir():
        raise InputError(f"{where}: is a folder, give a file name")
    if out.exists() and not force:
        raise InputError(f"{where}: already exists ({hint})")
    check_writable_folder(parent, Path(where))
    return out


def check_outputs(outputs: dict[str, str | Path | None], *, force: bool = False, inputs=(), hints: dict[str, str] | None = None,
                  appended=()) -> dict[str, Path]:
    """Every output of a command (option -> file; None: not asked for) by the rule of this module,
    and no two of them one file; returns option -> Path of those asked for. hints: option -> what
    to say when its file exists (default FORCE_HINT); appended: options whose file is added to
    (collect --append), so that it may exist."""
    given = {option: Path(path) for option, path in outputs.items() if path is not None}
    options = list(given)
    for i, a in enumerate(options):
        for b in options[i + 1 :]:
            if same_file(given[a], given[b]):
                raise InputError(f"{a} {given[a]} and {b} {given[b]} are the same file; give each output its own")
    hints = hints or {}
    return {option: check_output(path, force=force or option in appended, hint=hints.get(option, FORCE_HINT), inputs=inputs, option=option)
            for option, path in given.items()}


def remove_replaced(path: str | Path, force: bool) -> None:
    """With --force, remove an old file that a streamed writer (an experience log) replaces:
    called when the work begins, after every check passed."""
    if force:
        Path(path).unlink(missing_ok=True)
