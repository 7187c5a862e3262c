"""The one column table (harness/data/columns.toml): the docs, base_row and the stored check."""

import math
import re
from dataclasses import fields
from pathlib import Path

import pytest

from beadcol.harness import engines, shipped
from beadcol.harness.engines import base, columns
from beadcol.harness.engines.columns import COLUMN_TYPES, COLUMNS, DEFAULTS, SOURCED, TABLE, Column
from beadcol.harness.engines.native import MEASURED
from beadcol.harness.scene import Scene
from beadcol.harness.studies.stability.rows import RUN_KEYS
from beadcol.reference_solver.solver import Result

RESULTS_MD = Path(__file__).resolve().parents[2] / "docs" / "results.md"
HEADER = "| column | unit | meaning |"
# The columns a stored row has had to have, of their type, since stores were checked: a column
# added to this set would refuse the stores written before it.
STORED = {
    "scene_id", "engine", "status", "message", "drive_kind", "engine_version",
    "length_convention", "model", "scheme", "window", "source", "versions", "contact_law",
    "n_beads", "steps", "amplitude", "omega", "Omega", "b", "Gamma", "dt", "reciprocal_response",
    "response_phase", "response_spread", "wall_time_s", "separation_time", "dt_bound",
    "separated", "clip_attractive",
}  # fmt: skip


def doc_rows(text: str) -> list[list[str]]:
    """The cells of the first ``| column | unit | meaning |`` table of a Markdown text."""
    lines = text.splitlines()
    start = lines.index(HEADER)
    rows = []
    for line in lines[start + 2 :]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]])
    return rows


def mismatches(table: tuple[Column, ...], rows: list[list[str]]) -> list[str]:
    """How the docs' rows differ from the table: one row per column, in order, unit, meaning."""
    out = []
    for k in range(max(len(table), len(rows))):
        col = table[k] if k < len(table) else None
        row = rows[k] if k < len(rows) else None
        if col is None or row is None:
            out.append(f"row {k + 1}: {col.name if col else row[0]} in only one of them")
            continue
        want = [f"`{col.name}`", col.unit, col.meaning.replace("|", "\\|")]
        if row != want:
            out.append(f"row {k + 1}: docs {row}, table {want}")
    return out


def paper_row(name: str = "paper") -> tuple[Scene, dict]:
    scene = engines.load_scene(shipped.shipped_path("scene", name), source=name)
    return scene, base.base_row(scene, "native", "discrete", "velocity-verlet-lammps")


def test_docs_list_every_column_with_the_tables_unit_and_meaning():
    assert mismatches(TABLE, doc_rows(RESULTS_MD.read_text(encoding="utf-8"))) == []


def test_a_column_without_docs_fails():
    rows = doc_rows(RESULTS_MD.read_text(encoding="utf-8"))
    added = TABLE + (Column("new_column", "float", math.nan, "s", False, "something"),)
    assert any("new_column" in m for m in mismatches(added, rows))
    changed = (TABLE[0]._replace(meaning="another meaning"),) + TABLE[1:]
    assert mismatches(changed, rows)
    assert mismatches(TABLE[::-1], rows)


@pytest.mark.parametrize("name", ["paper", "wall", "glass_restitution"])
def test_base_row_values_are_of_the_tables_types(name):
    _, row = paper_row(name)
    assert list(row) == COLUMNS
    for col in TABLE:
        value, kind = row[col.name], columns.TYPES[col.type]
        assert type(value) is kind or kind is float and isinstance(value, float), (col, value)


def test_base_row_takes_exactly_the_sourced_columns_from_the_scene_and_engine():
    scene, row = paper_row()
    sourced = base._sourced(scene, "native", "discrete", "velocity-verlet-lammps")
    assert set(sourced) == set(SOURCED)
    engine = {row[c] for c, where in SOURCED.items() if where == "engine"}
    assert engine == {"native", "discrete", "velocity-verlet-lammps"}
    for name, value in DEFAULTS.items():
        assert row[name] == value or math.isnan(row[name]) and math.isnan(value), name


def test_the_stored_check_is_not_widened():
    assert set(COLUMN_TYPES) == STORED
    assert {c.name for c in TABLE if c.stored} == STORED
    _, row = paper_row()
    assert base.check_row(row) == ""
    assert base.check_row({k: v for k, v in row.items() if k in STORED}) == ""
    assert base.check_row(dict(row, n_beads=1.0)) == "n_beads = 1.0 is not of type int"
    assert base.check_row(dict(row, dt=True)) == "dt = True is not of type number"


def test_the_engines_measured_columns_are_the_tables():
    assert set(MEASURED) == {f.name for f in fields(Result)} - {"trajectory"}
    assert set(RUN_KEYS) <= set(COLUMNS)
    assert "lammps_command" not in COLUMNS


@pytest.mark.parametrize(
    ("entry", "fault"),
    [
        ({"name": "x"}, "keys"),
        ({"name": "x", "type": "complex"}, "type"),
        ({"name": "x", "unit": "furlong"}, "unit"),
        ({"name": "x", "default": "now"}, "default"),
        ({"name": "x", "type": "int", "default": True}, "default"),
        ({"name": "x y"}, "identifier"),
    ],
)
def test_a_malformed_entry_is_refused(entry, fault):
    good = {"name": "x", "type": "float", "default": math.nan, "unit": "-", "stored": False,
            "meaning": "m"}  # fmt: skip
    full = entry if fault == "keys" else good | entry
    with pytest.raises(ValueError, match=fault):
        columns._checked(full, 0)
