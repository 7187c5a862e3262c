"""The result columns every engine fills: one table, the package data ``data/columns.toml``.

Each ``[[column]]`` of the file, in row order, has a ``name``; a ``type`` (``str``, ``int``,
``float``, ``bool``); a ``default``, the row's value before the engine measures, or one of
``SOURCES``: where ``base_row`` takes it from (``scene``: the scene; ``engine``: the engine
class's name, model or scheme; ``host``: Python's and the packages' versions); a ``unit``
(``-``, ``m``, ``s``, ``rad``, ``rad/s``, ``drive periods``); ``stored``, whether a stored row
must have it, of its type (``base.check_row``); and its ``meaning`` (docs/results.md's text,
Markdown). The file is read once, on import; a malformed table raises ``ValueError``.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from typing import Any, NamedTuple

FILE = "columns.toml"  # in beadcol.harness's data folder
TYPES: dict[str, type] = {"str": str, "int": int, "float": float, "bool": bool}
SOURCES = ("scene", "engine", "host")  # defaults base_row fills in (see the docstring)
UNITS = ("-", "m", "s", "rad", "rad/s", "drive periods")
FIELDS = ("name", "type", "default", "unit", "stored", "meaning")


class Column(NamedTuple):
    """One result column: the fields of its ``[[column]]`` entry."""

    name: str
    type: str
    default: Any
    unit: str
    stored: bool
    meaning: str


def _checked(entry: object, index: int) -> Column:
    """Return one ``[[column]]`` entry as a Column; ValueError naming it if malformed."""
    where = f"{FILE}: column {index + 1}"
    if not isinstance(entry, dict) or sorted(entry) != sorted(FIELDS):
        keys = sorted(entry) if isinstance(entry, dict) else entry
        raise ValueError(f"{where}: keys {keys}, not {list(FIELDS)}")
    col = Column(**entry)
    where = f"{FILE}: column {col.name!r}"
    if not isinstance(col.name, str) or not col.name.isidentifier():
        raise ValueError(f"{where}: the name is not an identifier")
    if col.type not in TYPES:
        raise ValueError(f"{where}: type {col.type!r} is not one of {', '.join(TYPES)}")
    if col.unit not in UNITS or not isinstance(col.stored, bool):
        raise ValueError(f"{where}: unit {col.unit!r} or stored {col.stored!r} is not valid")
    if not isinstance(col.meaning, str) or not col.meaning:
        raise ValueError(f"{where}: no meaning")
    if col.default not in SOURCES and not _of_type(col.default, col.type):
        raise ValueError(f"{where}: default {col.default!r} is not a {col.type} nor a source")
    return col


def _of_type(value: object, kind: str) -> bool:
    """Whether value is of a column type (a float column takes an int; bool is no int)."""
    if isinstance(value, bool) or kind == "bool":
        return isinstance(value, bool) and kind == "bool"
    return isinstance(value, (int, float) if kind == "float" else TYPES[kind])


def _load() -> tuple[Column, ...]:
    """Read and check the table; names unique."""
    text = (resources.files("beadcol.harness") / "data" / FILE).read_text(encoding="utf-8")
    table = tuple(_checked(e, i) for i, e in enumerate(tomllib.loads(text).get("column", [])))
    names = [c.name for c in table]
    if not table or len(set(names)) < len(names):
        raise ValueError(f"{FILE}: no columns, or a name twice")
    return table


TABLE = _load()
# The names, in row order; an engine's own columns follow them.
COLUMNS: list[str] = [c.name for c in TABLE]
# What base_row takes from the scene, the engine class or the host (``SOURCES``), by name.
SOURCED: dict[str, str] = {c.name: c.default for c in TABLE if c.default in SOURCES}
# The other columns' values before the engine measures (floats as floats: 0 is 0.0).
DEFAULTS: dict[str, Any] = {
    c.name: float(c.default) if c.type == "float" else c.default
    for c in TABLE
    if c.name not in SOURCED
}
# The type of each column of a stored row (a float may be NaN, or an int: JSON writes whole
# floats as ints), grouped by type (str, int, float, bool) as check_row has always read them,
# so that it names the same first fault.
COLUMN_TYPES: dict[str, type | tuple[type, ...]] = {
    c.name: (int, float) if c.type == "float" else TYPES[c.type]
    for kind in TYPES
    for c in TABLE
    if c.stored and c.type == kind
}
