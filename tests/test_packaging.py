"""The install layout: every package folder is listed in pyproject (a non-editable install, as
a user's `pip install buildingsketch` makes, ships only what is listed), every asset folder is in
the package data, and everything installs under the one `buildingsketch.` namespace."""
from __future__ import annotations

import fnmatch
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _setuptools():
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_every_package_folder_is_listed():
    st = _setuptools()
    listed = set(st["packages"])
    assert all(p == "buildingsketch" or p.startswith("buildingsketch.") for p in listed)
    found = set()
    for pkg, folder in st["package-dir"].items():
        base = ROOT / folder
        for init in base.rglob("__init__.py"):
            rel = init.parent.relative_to(base)
            if any(part.startswith((".", "_")) or part == "__pycache__" for part in rel.parts):
                continue
            found.add(".".join((pkg, *rel.parts)))
    assert found - listed == set(), "package folders missing from pyproject's packages"
    assert listed - found == set(), "pyproject lists packages that have no folder"


def test_every_asset_file_is_package_data():
    st = _setuptools()
    patterns = st["package-data"]["buildingsketch.assets"]
    assets = ROOT / st["package-dir"]["buildingsketch.assets"]
    missing = [str(f.relative_to(assets)) for f in assets.rglob("*")
               if f.is_file() and f.name != "__init__.py" and "__pycache__" not in f.parts
               and not any(fnmatch.fnmatch(str(f.relative_to(assets)), p) for p in patterns)]
    assert missing == []
