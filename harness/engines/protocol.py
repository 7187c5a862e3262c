"""The language-neutral column protocol: ``input.json`` written, ``output.txt`` read.

Engines that run a program on the scene as a file (``command``, ``esys``) share it.
``input.json`` (format ``beadcol-column``, version 1; the JSON Schema
``harness/data/schemas/engine_input.schema.json``) holds, in SI units: the beads (n, radius m,
mass kg), gravity (m/s^2), the contact law per contact kind (pairs, the driver's contact:
``F = k xi^p + c xi^q dxi/dt``, q null without damping), whether attractive forces are
clipped, the rest state (heights of the driver and beads 1..N above the driver at rest, m;
the rest overlaps of contacts 0..N-1, m), the drive (kind, A0 m, omega rad/s, phase rad,
ramp time s), the step dt (s), the last step, the first step to record, and whether the bead
below the top one is recorded. Floats are written by ``json`` as ``repr``: every digit.

``output.txt``: optional ``#`` header lines (``# code NAME VERSION``), then ``STEP Z_TOP
[Z_BELOW]`` per recorded step (m above the driver's rest level), read by ``read_output``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from beadcol.harness.engines.external import read_numbers
from beadcol.harness.engines.process import one_line
from beadcol.harness.scene import Scene
from beadcol.reference_solver.solver import schedule

FORMAT, FORMAT_VERSION = "beadcol-column", 1
INPUT, OUTPUT = "input.json", "output.txt"  # in the row's folder; the command gets both names


@dataclass
class Inputs:
    """A written input file and what the harness needs to read the program's record."""

    path: Path
    steps: int
    first_measured: int
    dt: float
    first_recorded: int  # the record's first step (earlier samples are copies of it)
    below: bool  # the record holds the height of the bead below the top one too


def _contact(k: float, p: float, c: float, q: float | None) -> dict:
    """One contact kind's coefficients: k (N/m^p), p, c (N s/m^(1+q)), q (None: undamped)."""
    return {"k": float(k), "p": float(p), "c": float(c) if q is not None else 0.0,
            "q": None if q is None else float(q)}  # fmt: skip


def scene_input(scene: Scene, scheme: str) -> dict:
    """Return the input file's content for a scene (the scheme the engine declares)."""
    col, drv, run = scene.column, scene.drive, scene.run
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    law = col.contact_law
    k, c = col.contact_coefficients(drv.kind)
    p, q = law.exponent, law.damping_exponent
    first = 0 if run.trajectory else n_trans if (run.response or run.separation) else n_end
    # the body below the top bead: a bead, or the driven bead (a wall is no body to record)
    below = run.separation and (col.n_beads > 1 or drv.kind == "bead")
    return {
        "format": FORMAT,
        "version": FORMAT_VERSION,
        "scene_id": scene.scene_id,
        "scheme": scheme,
        "beads": {"n": int(col.n_beads), "radius": float(col.radius), "mass": float(col.mass)},
        "gravity": float(col.gravity),
        "contact": {
            "law": law.elastic,
            "damping": law.name.partition("/")[2],
            "clip_attractive": bool(col.clip_attractive),
            "pair": _contact(k[-1], p, c[-1], q),
            "driver": _contact(k[0], p, c[0], q),
        },
        "rest": {
            "heights": [float(z) for z in col.rest_heights(drv.kind)],
            "overlaps": [float(x) for x in col.rest_overlaps(drv.kind)],
        },
        "drive": {
            "kind": drv.kind,
            "amplitude": float(drv.amplitude),
            "omega": float(drv.omega),
            "phase": float(drv.phase),
            "ramp_time": float(drv.ramp_periods * drv.period),
        },
        "time": {"dt": float(dt), "steps": int(n_end), "first_record": int(first)},
        "record": {"top": True, "below": bool(below)},
    }


def write_inputs(scene: Scene, folder: Path, scheme: str) -> Inputs:
    """Write ``input.json`` into folder (ValueError: a number that is not finite)."""
    data = scene_input(scene, scheme)
    try:
        text = json.dumps(data, indent=1, allow_nan=False)
    except ValueError:
        raise ValueError("a non-finite number for the input file") from None
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / INPUT
    path.write_text(text + "\n")
    _, _, _, n_trans, _ = schedule(scene.column, scene.drive, scene.run)
    times = data["time"]
    return Inputs(path, times["steps"], n_trans, times["dt"], times["first_record"],
                  data["record"]["below"])  # fmt: skip


HEADER_LINES = 1000  # at most this many '#' lines are read for the ``# code`` line


def code_line(record: Path) -> str:
    """Return NAME VERSION of a record's ``# code NAME VERSION`` header line ('' if none)."""
    if not record.is_file():
        return ""
    with open(record, "rb") as f:
        for _, raw in zip(range(HEADER_LINES), f, strict=False):
            line = raw.decode("utf-8", "replace").strip()
            if not line.startswith("#"):
                break
            words = line[1:].split()
            if len(words) >= 2 and words[0] == "code":
                return one_line(" ".join(words[1:]), 120)
    return ""


def read_output(record: Path, inputs: Inputs) -> tuple[np.ndarray, np.ndarray | None]:
    """Return the heights (m) at steps 0..steps of a record ``STEP Z_TOP [Z_BELOW]``.

    The record holds steps first_recorded..steps; the earlier samples are copies of the
    first. RuntimeError: missing, not a table of numbers, other rows, columns or steps,
    non-finite numbers.
    """
    name, first, steps = record.name, inputs.first_recorded, inputs.steps
    expected = np.arange(first, steps + 1)
    values = read_numbers(record, expected.size)
    if values.shape[0] != expected.size:
        raise RuntimeError(f"record {name} has {values.shape[0]} rows, expected "
                           f"{expected.size} (steps {first} to {steps})")  # fmt: skip
    columns = 2 + inputs.below
    if values.shape[1] != columns:
        layout = "STEP Z_TOP Z_BELOW" if inputs.below else "STEP Z_TOP"
        raise RuntimeError(f"record {name} has {values.shape[1]} columns, expected "
                           f"{columns} ({layout})")  # fmt: skip
    bad = np.flatnonzero(~np.all(np.isfinite(values), axis=1))
    if bad.size:
        row = bad[0]
        raise RuntimeError(f"record {name}: a non-finite number in data row {row + 1} "
                           f"({' '.join(f'{x:.17g}' for x in values[row])})")  # fmt: skip
    wrong = np.flatnonzero(values[:, 0] != expected)
    if wrong.size:
        row = wrong[0]
        raise RuntimeError(f"record {name}: data row {row + 1} is step "
                           f"{values[row, 0]:.17g}, expected step "
                           f"{expected[row]} (steps {first} to {steps})")  # fmt: skip
    z = np.empty((steps + 1, columns - 1))
    z[first:] = values[:, 1:]
    z[:first] = values[0, 1:]
    return z[:, 0], (z[:, 1] if inputs.below else None)
