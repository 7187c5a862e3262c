"""The wheel's contents: every package folder listed in pyproject, every data file matched.

pyproject lists its packages by hand (``package-dir`` maps the repository's top level to
``beadcol``, which ``find`` cannot follow): a package folder left out of the list would be
missing from the wheel alone, never from the editable install the tests run on.
"""

import fnmatch
import tomllib
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
TOP = ("reference_solver", "harness", "lammps_inputs")


def _setuptools() -> dict:
    return tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]


def _package(folder: Path) -> str:
    return ".".join(("beadcol", *folder.relative_to(REPO).parts))


def test_every_package_folder_is_listed():
    folders = {_package(f.parent) for top in TOP for f in (REPO / top).rglob("__init__.py")}
    assert folders <= set(_setuptools()["packages"]), sorted(
        folders - set(_setuptools()["packages"])
    )


def test_every_data_file_is_matched_by_package_data():
    data = _setuptools()["package-data"]
    for top in TOP:
        for path in (REPO / top).rglob("*"):
            if not path.is_file() or path.suffix in (".py", ".pyc") or "__pycache__" in path.parts:
                continue
            owners = [
                f for f in path.relative_to(REPO).parents if (REPO / f / "__init__.py").exists()
            ]
            package = _package(REPO / owners[0])
            relative = path.relative_to(REPO / owners[0]).as_posix()
            globs = data.get(package, [])
            assert any(fnmatch.fnmatch(relative, g) for g in globs), (package, relative)
