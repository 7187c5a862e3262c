"""LIGGGHTS decks: the law in LIGGGHTS' normal models, the data and the deck from its template.

See ``engine`` for the models and the scheme.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from beadcol.harness.engines.granular import coefficients
from beadcol.harness.engines.template import SAFE_PATH, fill, number
from beadcol.harness.scene import Scene
from beadcol.reference_solver.params import Column, ContactLaw
from beadcol.reference_solver.solver import schedule

TEMPLATE = Path(str(resources.files(__package__) / "templates" / "column.lig"))
LAWS = ("Hertz with none, viscoelastic, restitution or tsuji damping; Hooke with none or "
        "a constant dashpot (velocity, mass_velocity, tsuji, restitution)")  # fmt: skip


def _restitution_for(c: float, k: float, m_eff: float) -> float:
    """Return e whose LIGGGHTS ``hertz`` damping sqrt(5) |beta(e)| sqrt(k m*) is c (ValueError)."""
    beta = c / math.sqrt(5.0 * k * m_eff)
    if beta == 0.0:  # no damping (e = 1): LIGGGHTS' restitution 1
        return 1.0
    if not 0.0 < beta < 1.0:
        raise ValueError(f"LIGGGHTS' model hertz cannot damp this much (beta = {beta:.6g} >= 1)"
                         if beta >= 1.0 else f"negative damping (beta = {beta:.6g})")  # fmt: skip
    return math.exp(-beta * math.pi / math.sqrt(1.0 - beta * beta))


def law_values(col: Column, drive_kind: str) -> dict:
    """Return the deck's words and numbers for the law (ValueError: LIGGGHTS lacks it).

    Type 1 is the beads', type 2 the wall's; per-type-pair matrices are row-major 2 x 2.
    """
    law: ContactLaw = col.contact_law
    q = law.damping_exponent
    m, r = col.mass, col.radius
    k, c = col.contact_coefficients(drive_kind)
    k_pair, k_wall, c_pair, c_wall = k[-1], law.k_wall, c[-1], law.c_wall
    out = {"absolute": "", "limit": " limitForce on" if col.clip_attractive else ""}
    flags = {"hertz": False, "stiffness": False, "damped": law.damped, "hard": False}

    def matrix(pair: float, wall: float) -> str:
        return " ".join(number(x) for x in (pair, wall, wall, pair))

    if law.elastic == "hertz" and q in (None, 0.5):
        coef = coefficients(col, "wall")
        out.update(model="hertz/stiffness", gamma_name="gamman", gamma_name_t="gammat",
                   k_n=matrix(coef["k_pair"], coef["k_wall"]),
                   gamma_n=matrix(coef["gamma_pair"], coef["gamma_wall"]))  # fmt: skip
        flags["stiffness"] = True
    elif law.elastic == "hertz" and q == 0.25:
        y_pair = 0.75 * k_pair / math.sqrt(0.5 * r)  # Y* of two beads (Pa)
        y_wall = 0.75 * k_wall / math.sqrt(r)
        young = 2.0 * y_pair  # nu = 0: Y* = Y / 2 between beads, Y Y_w / (Y + Y_w) on the wall
        if not y_wall < young:
            raise ValueError("LIGGGHTS' model hertz cannot make the wall this stiff "
                             f"(wall Y* {y_wall:.6g} Pa >= bead Y {young:.6g} Pa)")  # fmt: skip
        young_wall = young * y_wall / (young - y_wall)
        e_pair = _restitution_for(c_pair, k_pair, 0.5 * m)
        e_wall = _restitution_for(c_wall, k_wall, m) if c_wall > 0 else e_pair
        out.update(model="hertz", young=f"{number(young)} {number(young_wall)}",
                   poisson="0.0 0.0", restitution=matrix(e_pair, e_wall))  # fmt: skip
        flags["hertz"] = True
        flags["hard"] = max(young, young_wall) > 1e9
    elif law.elastic == "hooke" and q in (None, 0.0):
        absolute = law.damping == "velocity"
        g_pair, g_wall = (c_pair, c_wall) if absolute else (c_pair / (0.5 * m), c_wall / m)
        out.update(model="hooke/stiffness", k_n=matrix(k_pair, k_wall),
                   gamma_n=matrix(g_pair, g_wall),
                   gamma_name="gamman_abs" if absolute else "gamman",
                   gamma_name_t="gammat_abs" if absolute else "gammat",
                   absolute=" absolute_damping on" if absolute else "")  # fmt: skip
        flags["stiffness"] = True
    else:
        raise ValueError(f"LIGGGHTS expresses {LAWS}, not {law.name}")
    return out | {"_flags": flags}


@dataclass
class Deck:
    """A rendered LIGGGHTS deck and what reading its output needs (heights in m)."""

    path: Path
    steps: int
    first_measured: int
    dt: float
    below_id: int  # atom below the top bead, 0 when not recorded
    z_rest_top: float
    z_rest_below: float
    u_start: float  # every bead's displacement from rest in the data file


def render(scene: Scene, workdir: Path) -> Deck:
    """Write the scene's data file, wall mesh and deck into workdir (ValueError: cannot)."""
    col, drv, run = scene.column, scene.drive, scene.run
    workdir = Path(workdir).resolve()
    if not SAFE_PATH.match(str(workdir)):
        raise ValueError(f"LIGGGHTS work folder {workdir} has characters outside [A-Za-z0-9_./+-]")
    workdir.mkdir(parents=True, exist_ok=True)
    values = law_values(col, drv.kind)
    flags = values.pop("_flags")
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    wall = drv.kind == "wall"
    z_start = drv.amplitude * math.cos(drv.phase)
    rest = col.rest_heights(drv.kind)
    heights = rest + z_start
    atoms, rest_atoms = (heights[1:], rest[1:]) if wall else (heights, rest)
    side = 3 * col.radius
    lines = [
        "beadcol column", "", f"{atoms.size} atoms", "2 atom types",
        f"{number(-side)} {number(side)} xlo xhi", f"{number(-side)} {number(side)} ylo yhi",
        f"{number(heights[0] - 2 * col.radius - 2 * drv.amplitude)} "
        f"{number(heights[-1] + 4 * col.radius)} zlo zhi", "", "Atoms", "",
    ]  # fmt: skip
    d, rho = number(2 * col.radius), number(col.density)
    lines += [f"{i + 1} 1 {d} {rho} 0.0 0.0 {number(z)}" for i, z in enumerate(atoms)]
    data_path = workdir / "column.data"
    data_path.write_text("\n".join(lines) + "\n")
    mesh_path = workdir / "floor.stl"
    s, z0 = number(2 * col.radius), number(z_start)
    mesh_path.write_text(
        "solid floor\n  facet normal 0 0 1\n    outer loop\n"
        f"      vertex -{s} -{s} {z0}\n      vertex {s} -{s} {z0}\n      vertex 0 {s} {z0}\n"
        "    endloop\n  endfacet\nendsolid floor\n"
    )
    below = run.separation and atoms.size > 1
    record = workdir / "top.txt"
    values |= {
        "n_beads": str(col.n_beads), "scene_id": scene.scene_id,
        "driver": "vibrating wall" if wall else "driven bottom bead (atom 1)",
        "data_file": str(data_path), "mesh_file": str(mesh_path),
        "amplitude": number(drv.amplitude), "omega": number(drv.omega),
        "phase": number(drv.phase), "dt": number(dt), "z_start": number(z_start),
        "v_start": number(-drv.amplitude * drv.omega * math.sin(drv.phase)),
        "gravity": number(col.gravity), "skin": number(0.2 * col.radius),
        "top_id": str(atoms.size), "below_id": str(atoms.size - 1),
        "z_rest_top": number(rest_atoms[-1]),
        "z_rest_below": number(rest_atoms[-2] if atoms.size > 1 else 0.0),
        "record_file": str(record), "steps": str(n_end),
    }  # fmt: skip
    flags |= {"wall": wall, "bead": not wall, "below": below}
    path = workdir / "in.liggghts"
    path.write_text(fill(TEMPLATE, flags, values))
    return Deck(path, n_end, n_trans, dt, atoms.size - 1 if below else 0, float(rest_atoms[-1]),
                float(rest_atoms[-2]) if below else 0.0, z_start)  # fmt: skip
