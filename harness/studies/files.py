"""The studies' data files (package data under ``beadcol/data/studies``), read when called.

The folder is located through ``importlib.resources``, as ``beadcol.harness.shipped`` locates the
shipped scenes, so the studies run the same from a checkout, an installed wheel or any
working directory. Base scenes are shipped scenes, by name.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

from beadcol.harness.engines import Engine, get, option_sections, scene_from_dict
from beadcol.harness.reader import InputError, read_toml
from beadcol.harness.scene import apply_setting
from beadcol.harness.shipped import names, shipped_path
from beadcol.reference_solver.solver import time_step


def folder() -> Path:
    """Return the folder of the studies' data files."""
    return Path(str(resources.files("beadcol.harness") / "data" / "studies"))


def label(path: Path) -> str:
    """Return a data file's name in messages: its path below the package's data folder."""
    try:
        return f"studies/{Path(path).relative_to(folder()).as_posix()}"
    except ValueError:  # a file elsewhere (a test's, a user's)
        return str(path)


def read(name: str) -> dict:
    """``data/studies/<name>.toml`` as nested dicts."""
    path = folder() / f"{name}.toml"
    return read_toml(path, label(path))


def base_scene(name: str, source: str) -> dict:
    """Read a shipped scene as nested dicts (InputError naming ``source`` if there is none)."""
    path = shipped_path("scene", name) if isinstance(name, str) else None
    if path is None:
        shipped = ", ".join(names("scene"))
        raise InputError(f"{source}: base: {name!r} is not a shipped scene (shipped: {shipped})")
    return read_toml(path, name)


def settings(table, source: str) -> dict:
    """Check a table of dotted scene keys (``"column.n_beads" = 10``) and return it."""
    if not isinstance(table, Mapping):
        raise InputError(f"{source}: must be a table of dotted scene keys")
    for key, value in table.items():
        if isinstance(value, Mapping):
            raise InputError(f'{source}: {key}: give dotted keys in quotes ("{key}.key" = ...)')
    return dict(table)


def with_settings(data: dict, table: Mapping | None, source: str) -> dict:
    """Copy a scene dict and apply dotted-key settings (a form replaces its alternatives)."""
    out = copy.deepcopy(data)
    for key, value in (table or {}).items():
        apply_setting(out, key, value, source, replace_forms=True, sections=option_sections())
    return out


def engine_classes(given, source: str) -> dict[str, type[Engine]]:
    """Engine name -> class for a list of names (InputError for anything else)."""
    if not (isinstance(given, list) and given and all(isinstance(e, str) for e in given)):
        raise InputError(f"{source}: engines: must be a non-empty list of engine names")
    if len(set(given)) != len(given):
        raise InputError(f"{source}: engines: an engine is listed twice")
    try:
        return {name: get(name) for name in given}
    except InputError as err:
        raise InputError(f"{source}: {err}") from None


def reference_engine(classes: Mapping[str, type[Engine]], source: str) -> str:
    """Return the one engine of beadcol's own (``external`` False) among the engines.

    The studies compare it with the external codes; every engine listed must run in time
    (``time_domain``) and solve the discrete column, as it does.
    """
    own = [name for name, cls in classes.items() if not cls.external]
    if len(own) != 1:
        raise InputError(
            f"{source}: engines: list exactly one engine of beadcol's own (not external), "
            f"got {len(own)}"
        )
    for name, cls in classes.items():
        if not cls.time_domain or cls.model != classes[own[0]].model:
            raise InputError(
                f"{source}: engines: {name} does not integrate the {classes[own[0]].model} "
                "column in time"
            )
    return own[0]


def step_of(data: dict):
    """Return dt(factor) (s) for a scene dict: factor x dt_auto, rounded to period / M, M even.

    (LAMMPS' wall wiggle needs whole half periods.)
    """
    scene = scene_from_dict(copy.deepcopy(data))
    per_period = time_step(scene.column, scene.drive, scene.run)[2]
    period = scene.drive.period
    return lambda factor: period / (2 * max(1, round(per_period / factor / 2)))


def with_run(data: dict, dt: float | None = None, periods: float | None = None,
             window: str | None = None) -> dict:  # fmt: skip
    """Copy a scene dict with the time step dt (s), the measured periods, the window set."""
    out = copy.deepcopy(data)
    if dt is not None:
        out["run"]["dt"] = dt
    if periods is not None:
        out["run"]["periods"] = periods
    if window is not None:
        out.setdefault("measure", {})["window"] = window
    return out
