"""Shipped scenes, campaigns and baselines: package data, reachable by name."""

from __future__ import annotations

import re
import shutil
from importlib import resources
from pathlib import Path

from beadcol.harness.reader import InputError

DATA = Path(str(resources.files("beadcol.harness") / "data"))
KINDS = {"scene": ("scenes", ".toml"), "campaign": ("campaigns", ".toml"),
         "baseline": ("baselines", ".csv")}  # fmt: skip
NAME = re.compile(r"^[A-Za-z0-9_-]+$")


def names(kind: str) -> list[str]:
    """Return the shipped files of a kind, by name."""
    folder, suffix = KINDS[kind]
    return sorted(p.stem for p in (DATA / folder).glob(f"*{suffix}"))


def shipped_path(kind: str, name: str) -> Path | None:
    """Return the path of a shipped file of that name, or None."""
    folder, suffix = KINDS[kind]
    path = DATA / folder / f"{name}{suffix}"
    return path if NAME.match(name) and path.is_file() else None


def locate(kind: str, text: str, folder: Path | None = None) -> tuple[Path, str]:
    """(path, label) of a file given on the command line or in a campaign.

    An existing file (relative to ``folder`` when given) is taken as it is and labelled
    with the path as written; otherwise ``text`` must name a shipped file, labelled by
    its name (so that results hold no path of the installation).
    """
    if "\x00" in text:
        raise InputError(f"{text!r}: not a file name (a NUL byte)")
    path = Path(text) if folder is None else Path(folder) / text
    if path.exists():  # a file (read_toml refuses what is not a regular file)
        return path, text if folder is None else str(path)
    found = shipped_path(kind, text)
    if found is None:
        raise InputError(
            f"{text}: no such file, nor a shipped {kind} (shipped: {', '.join(names(kind))})"
        )
    return found, text


def copy(name: str, folder: Path) -> Path:
    """Copy a shipped scene, campaign or baseline into folder; the path written."""
    for kind in KINDS:
        found = shipped_path(kind, name)
        if found is not None:
            target = Path(folder) / found.name
            if target.exists():
                raise InputError(f"{target}: exists; not overwritten")
            Path(folder).mkdir(parents=True, exist_ok=True)
            shutil.copyfile(found, target)
            return target
    every = ", ".join(n for kind in KINDS for n in names(kind))
    raise InputError(f"{name}: not a shipped scene, campaign or baseline (shipped: {every})")
