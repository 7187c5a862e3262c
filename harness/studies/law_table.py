"""The contact-law table: each law on every engine, against the references, per drive.

``run(settings, out, quick)`` (``beadcol bench --only laws``) writes ``laws.csv``, one row
per law and drive: the external
engines against the native solver (R^-1 relative and the top bead's trajectory over A0),
the native solver against the discrete linear response at small amplitude (at the
automatic step, and extrapolated from dt and dt/2: the scheme's first-order error with
damping), and the discrete response against the continuum theory at growing N with the
observed order (where the law has a closed form). Settings: ``data/studies/laws.toml``.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import option_sections, run_engine, scene_from_dict
from beadcol.harness.output import write_table
from beadcol.harness.scene import apply_setting
from beadcol.harness.studies.study import Key, Outcome, positive
from beadcol.reference_solver import linear, theory
from beadcol.reference_solver.solver import time_step

NAME = "laws"
VARIANT = (Key("name", "string"), Key("set", "table", None), Key("by_law", "table", {}),
           Key("omega_factor", default=None, check=positive),
           Key("Gamma", default=None, check=positive))  # fmt: skip
KEYS = (
    Key("engines", "list", item="string"), Key("linear", "string"), Key("continuum", "string"),
    Key("drives", "list", item="string"), Key("n_beads", "integer"),
    Key("sizes", "list", item="integer"), Key("small", check=positive),
    Key("transient_periods", check=positive), Key("periods", check=positive),
    Key("column", (Key("radius", check=positive), Key("density", check=positive))),
    Key("variant", VARIANT, [], each="item"), Key("law", "table", each="name"),
)  # fmt: skip


def scene_data(settings: dict, contact: dict, kind: str, n_beads: int) -> dict:
    """Return the scene of a law: a column at rest, driven at small amplitude.

    Its transient is the table's (``run.steady = false``): the undamped laws never settle.
    """
    data = {
        "column": {"n_beads": n_beads, **settings["column"]},
        "contact": dict(contact),
        "drive": {"kind": kind, "omega": 1.0, "amplitude": 1e-12},
        "run": {"transient_periods": settings["transient_periods"],
                "periods": settings["periods"], "steady": False},
    }  # fmt: skip
    col = scene_from_dict(copy.deepcopy(data), "laws").column
    data["drive"]["omega"] = 0.4 * linear.eigenfrequencies(col, kind, 1)[0]
    data["drive"]["amplitude"] = settings["small"] * col.rest_overlaps(kind)[-1]
    return data


def _relative(a: float, b: float) -> float:
    return a / b - 1.0 if b else math.nan


def law_row(settings: dict, name: str, contact: dict, kind: str, workdir: Path) -> dict:
    """Return one row of the table: a law on one drive."""
    data = scene_data(settings, contact, kind, settings["n_beads"])
    scene = scene_from_dict(copy.deepcopy(data), f"laws: law.{name}")
    row = {"law": name, "contact_law": scene.column.contact_law.name, "drive_kind": kind}
    reference = settings["engines"][0]
    row.update(twin_columns(settings, data, "", {}, {}, workdir))
    for variant in settings.get("variant", []):
        settings_of_law = variant.get("by_law", {}).get(row["contact_law"], variant.get("set"))
        if settings_of_law is not None:
            row.update(twin_columns(settings, data, f"{variant['name']}_", settings_of_law,
                                    variant, workdir))  # fmt: skip
    exact_row, _ = run_engine(settings["linear"], scene, workdir)
    exact = exact_row["reciprocal_response"]
    dt = time_step(scene.column, scene.drive, scene.run)[0]
    values = []
    for factor in (1, 2):
        fine = copy.deepcopy(data)
        fine["run"]["dt"] = dt / factor
        result, _ = run_engine(reference, scene_from_dict(fine, "laws"), workdir)
        values.append(result["reciprocal_response"])
    row["linear_error_at_dt"] = _relative(values[0], exact)
    row["linear_error_at_dt_half"] = _relative(values[1], exact)
    row["linear_error_extrapolated"] = _relative(2 * values[1] - values[0], exact)
    row.update(continuum_columns(settings, contact, kind, workdir))
    return row


def twin_columns(settings: dict, data: dict, prefix: str, changes: dict, variant: dict,
                 workdir: Path) -> dict:  # fmt: skip
    """Return the external engines against the reference on a short run of the scene.

    changes: dotted scene keys; variant: ``omega_factor`` (the drive at that many first
    eigenfrequencies) and ``Gamma`` (its peak acceleration over g).
    """
    short = copy.deepcopy(data)
    short["run"] = {"transient_periods": 2, "periods": 4, "steady": False}  # twins: not steady
    short["measure"] = {"trajectory": True}
    if variant.get("omega_factor") is not None:
        col = scene_from_dict(copy.deepcopy(data), "laws").column
        omega = variant["omega_factor"] * linear.eigenfrequencies(col, data["drive"]["kind"], 1)[0]
        short["drive"]["omega"] = omega
        short["drive"]["amplitude"] = variant["Gamma"] * col.gravity / omega**2
    for key, value in changes.items():
        apply_setting(short, key, value, "laws", replace_forms=True, sections=option_sections())
    twin = scene_from_dict(short, "laws")
    reference, *external = settings["engines"]
    ref_row, ref_z = run_engine(reference, twin, workdir)
    out = {f"{prefix}separated": bool(ref_row["separated"])}
    for engine in external:
        other, z = run_engine(engine, twin, workdir)
        ok = other["status"] == "ok" and ref_row["status"] == "ok"
        why = other["message"] or ref_row["message"]
        out[f"{engine}_{prefix}status"] = "ok" if ok else f"failed: {why}"
        out[f"{engine}_{prefix}relative_difference"] = (
            _relative(other["reciprocal_response"], ref_row["reciprocal_response"]) if ok
            else math.nan)  # fmt: skip
        out[f"{engine}_{prefix}trajectory_over_A0"] = (
            float(np.max(np.abs(z - ref_z))) / twin.drive.amplitude if ok else math.nan
        )
    return out


def continuum_columns(settings: dict, contact: dict, kind: str, workdir: Path) -> dict:
    """Return the discrete linear response's error against the continuum at each N."""
    out = {}
    errors = []
    for n in settings["sizes"]:
        stiffer = dict(contact)  # Hooke: k grows with N, so that the bottom overlap does not
        for key in ("k_n", "wall_k_n"):  # (the linear response does not depend on the load)
            if key in stiffer:
                stiffer[key] = stiffer[key] * n / settings["n_beads"]
        scene = scene_from_dict(scene_data(settings, stiffer, kind, n), "laws")
        continuum, _ = run_engine(settings["continuum"], scene, workdir)
        if continuum["status"] != "ok":
            return {"continuum": f"failed: {continuum['message']}"}
        discrete, _ = run_engine(settings["linear"], scene, workdir)
        error = abs(_relative(discrete["reciprocal_response"], continuum["reciprocal_response"]))
        errors.append(error)
        out[f"continuum_error_N{n}"] = error
    sizes = settings["sizes"]
    pairs = zip(errors, errors[1:], sizes, sizes[1:], strict=False)
    orders = [math.log(a / b) / math.log(m / n) for a, b, n, m in pairs]
    out["continuum"] = "closed form" if theory.closed_form(scene.column) else "numerical"
    out["continuum_order"] = orders[-1] if orders else math.nan
    return out


def run(settings: dict, out: Path, quick: bool = False) -> Outcome:
    """Run the table; write laws.csv (quick: the first drive only)."""
    drives = settings["drives"][:1] if quick else settings["drives"]
    rows = [law_row(settings, name, contact, kind, out / "runs")
            for name, contact in settings["law"].items() for kind in drives]  # fmt: skip
    frame = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    write_table(out / f"{NAME}.csv", frame)
    status = [c for c in frame.columns if c.endswith("status")]
    failed = sum(int(frame[c].astype(str).str.startswith("failed").sum()) for c in status)
    summary = f"{NAME}: {len(frame)} laws and drives, {failed} external runs failed"
    return Outcome({NAME: frame}, [], summary, not failed)
