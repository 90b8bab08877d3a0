"""Robot folders: where `--robot NAME|PATH` points, what a stored file records to find it again,
the digest of the folder's files, and the joint and link names of its URDF.

A robot is a folder holding `robot.toml` (and usually `poses.toml`): one of the package's
`robots/<name>/`, given by its name, or any folder on disk, given by its path. The two are told
apart by the text: anything with a path separator, or starting with `.` or `~`, is a path; a bare
word is a name under `robots/` (or, when no such robot exists, a folder of that name in the current
directory).

Stored files record three attributes: `robot` (the folder's name), `robot_folder` (the folder's
absolute path when it lies outside the package's `robots/`, else empty, so that package robots
stay found after the checkout moves) and `robot_digest` (of robot.toml and the URDF, so that a
snapshot refuses a changed robot). `reference_of(attrs)` turns them back into what `load_robot`
takes.

This module reads files only with the standard library (the URDF as XML); it never starts pybullet.
"""

from __future__ import annotations

import hashlib
import os
import xml.etree.ElementTree as ET
from pathlib import Path

from modelac_cli.errors import InputError


def robots_root() -> Path:
    """The folder holding one sub-folder per robot: the checkout's `robots/` or the wheel's copy."""
    here = Path(__file__).resolve()
    for candidate in (here.parents[2] / "robots", here.parents[1] / "robots_data"):
        if candidate.is_dir() and any(candidate.glob("*/robot.toml")):
            return candidate
    raise InputError("cannot find the robots/ folder next to the modelac package")


def available_robots() -> list[str]:
    """The shipped robots' names (folders of robots_root holding a robot.toml)."""
    return sorted(p.parent.name for p in robots_root().glob("*/robot.toml"))


ROBOT_FILE = "robot.toml"
POSES_FILE = "poses.toml"


def looks_like_path(ref: str) -> bool:
    """True when `ref` names a folder by path rather than a package robot by name."""
    return os.sep in ref or "/" in ref or ref.startswith((".", "~"))


def find_folder(ref: str, root: Path) -> Path:
    """The robot folder `ref` names (a robot's name under `root`, the package's robots/, or a
    path), resolved and checked to hold a robot.toml; one line (InputError) naming the folder or
    the file otherwise."""
    ref = str(ref)
    if not ref:
        raise InputError("--robot: give a robot name or a robot folder")
    if not looks_like_path(ref):
        if (root / ref / ROBOT_FILE).is_file():
            return (root / ref).resolve()
        if not Path(ref).is_dir():
            known = ", ".join(sorted(p.parent.name for p in root.glob(f"*/{ROBOT_FILE}")))
            raise InputError(f"unknown robot {ref!r} (known: {known}; or give the path of a robot folder)")
    folder = Path(ref).expanduser()
    if not folder.is_dir():
        raise InputError(f"{folder}: no such robot folder")
    if not (folder / ROBOT_FILE).is_file():
        raise InputError(f"{folder}: the robot folder has no {ROBOT_FILE}")
    return folder.resolve()


def stored_folder(folder: Path, root: Path) -> str:
    """What a stored file records as `robot_folder`: empty for a robot of `root` (the package's
    robots/), else the folder's absolute path."""
    return "" if folder.parent == root.resolve() else str(folder)


def reference_of(attrs) -> str:
    """What `load_robot` takes to find the robot of a stored file's attributes."""
    folder = str(attrs.get("robot_folder", "") or "")
    return folder or str(attrs.get("robot", ""))


PYBULLET_DATA_PREFIX = "pybullet_data:"
"""A [physics] urdf starting with this names a model of the installed pybullet_data package."""


def urdf_path(urdf: str, folder: Path) -> Path:
    """Where a [physics] urdf setting points: a file of the robot folder, or pybullet_data:PATH."""
    if urdf.startswith(PYBULLET_DATA_PREFIX):
        import pybullet_data  # the data package only (no physics engine)

        return Path(pybullet_data.getDataPath()) / urdf[len(PYBULLET_DATA_PREFIX) :]
    return folder / urdf


def digest_of(paths: list[Path]) -> str:
    """sha256 (16 hex digits) over the bytes of these files, in order: a robot's identity on disk."""
    h = hashlib.sha256()
    for path in paths:
        data = path.read_bytes()
        h.update(len(data).to_bytes(8, "little"))
        h.update(data)
    return h.hexdigest()[:16]


def urdf_names(path: Path) -> tuple[set[str], set[str]]:
    """(joint names, link names) of a URDF file; one line (InputError) if it is not a URDF."""
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise InputError(f"{path}: no such URDF file") from None
    except (ET.ParseError, OSError) as exc:
        raise InputError(f"{path}: not a URDF (XML) file ({exc})") from None
    if root.tag != "robot":
        raise InputError(f"{path}: not a URDF file (its root element is <{root.tag}>, not <robot>)")
    joints = {j.get("name", "") for j in root.iter("joint")}
    links = {link.get("name", "") for link in root.iter("link")}
    return joints, links


def check_urdf(toml_path: Path, urdf_setting: str, urdf: Path, joint_names, foot_links) -> None:
    """The URDF that [physics] urdf (`urdf_setting`, found at `urdf`) names exists, and every joint
    of [joints] names and every link of [physics] foot_links is in it; otherwise one line naming the
    robot file, the key and what is missing."""
    if not urdf.is_file():
        raise InputError(f"{toml_path}: [physics] urdf {urdf_setting!r}: no such file {urdf}")
    joints, links = urdf_names(urdf)
    missing = [n for n in joint_names if n not in joints]
    if missing:
        raise InputError(f"{toml_path}: [joints] names {', '.join(map(repr, missing))} are not joints of {urdf}")
    missing = [n for n in foot_links if n not in links]
    if missing:
        raise InputError(f"{toml_path}: [physics] foot_links {', '.join(map(repr, missing))} are not links of {urdf}")
