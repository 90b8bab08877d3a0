"""What the wheel holds (the rest of the metadata is in pyproject.toml).

- modelac_cli and every package below it, found by setuptools' discovery: a new subpackage ships
  without a list to keep up to date (a list missed modelac_cli.emulator, issue 29);
- robots/ as modelac_cli.robots_data, every folder in it a package with all its files: a robot
  folder is data (robot.toml, poses.toml, URDF, meshes), found from a checkout or from the installed
  wheel alike by backends/robot_folder.py `robots_root`.
"""

from pathlib import Path

from setuptools import find_packages, setup

ROBOTS = Path(__file__).resolve().parent / "robots"
DATA = "modelac_cli.robots_data"


def robot_packages() -> dict[str, list[str]]:
    """modelac_cli.robots_data[.folder...] -> the file names in that folder."""
    out = {}
    for folder in sorted([ROBOTS, *(p for p in ROBOTS.rglob("*") if p.is_dir())]):
        if folder.name == "__pycache__" or folder.name.startswith("."):
            continue
        name = ".".join([DATA, *folder.relative_to(ROBOTS).parts])
        out[name] = sorted(f.name for f in folder.iterdir() if f.is_file() and not f.name.startswith("."))
    return out


robots = robot_packages()
setup(
    packages=[*find_packages(include=["modelac_cli", "modelac_cli.*"]), *robots],
    package_dir={DATA: "robots"},
    package_data={name: files for name, files in robots.items() if files},
)
