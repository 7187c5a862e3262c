"""The input file of a command engine: the resolved scene as JSON, every number exact.

``input.json`` (format ``beadcol-column``, version 1; the JSON Schema
``harness/data/schemas/engine_input.schema.json``) holds, in SI units: the beads (n, radius m,
mass kg), gravity (m/s^2), the contact law per contact kind (pairs, the driver's contact:
``F = k xi^p + c xi^q dxi/dt``, q null without damping), whether attractive forces are
clipped, the rest state (heights of the driver and beads 1..N above the driver at rest, m;
the rest overlaps of contacts 0..N-1, m), the drive (kind, A0 m, omega rad/s, phase rad,
ramp time s), the step dt (s), the last step, the first step to record, and whether the bead
below the top one is recorded. Floats are written by ``json`` as ``repr``: every digit.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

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
