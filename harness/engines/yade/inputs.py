"""Yade scripts: materials whose contacts carry the native law, rest heights, the script.

Only numbers the harness computed (as ``repr`` of floats) and enumerated choices reach a
script; no text of a scene file is ever pasted into it.

The laws, as Yade 2023.02a computes them (R*, m*: R/2, m/2 for a pair of beads; R, m for
a bead on the wall or the driven bead, whose mass Yade does not count as it is not dynamic):

- Hertz (``Ip2_FrictMat_FrictMat_MindlinPhys``, ``Law2_ScGeom_MindlinPhys_Mindlin``):
  F = kno xi^1.5 + 2 betan sqrt(m* k_n) dxi/dt, kno = 4/3 E* sqrt(R*), k_n = 3/2 kno sqrt(xi),
  E* = E1 E2 / ((1 - nu1^2) E2 + (1 - nu2^2) E1), R* = R1 R2 / (R1 + R2); the wall's
  radius is 1e8 R (``Ig2_Wall_Sphere_ScGeom(hertzian=True)``). With Poisson's ratios 0
  the beads' E = 2 E*_pair gives kno = k_pair, the driver's material gives k_wall, and
  betan = c / (2 sqrt(3/2 m* k)) per contact type the damping c xi^(1/4) dxi/dt of q = 1/4.
- Hooke (``Ip2_ViscElMat_ViscElMat_ViscElPhys``, ``Law2_ScGeom_ViscElPhys_Basic``):
  F = kn xi + cn dxi/dt with kn = 1 / (1/kn1 + 1/kn2), cn likewise (a material value 0 drops
  out of the sum): a constant dashpot (q = 0) or none.

Both laws clip the total normal force at zero (no attraction), whatever the scene says.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

from beadcol.harness.engines.template import fill, number
from beadcol.harness.scene import Scene
from beadcol.reference_solver.params import Column
from beadcol.reference_solver.solver import schedule

TEMPLATE = Path(str(resources.files(__package__) / "column.py.tmpl"))
WALL_RADIUS_FACTOR = 1e8  # Ig2_Wall_Sphere_ScGeom(hertzian=True): the wall's radius is 1e8 R
LAWS = ("Hertz with none, restitution or tsuji damping (q = 1/4); Hooke with none, velocity, "
        "mass_velocity, restitution or tsuji damping (q = 0); always clipped")  # fmt: skip


def _yade_law(col: Column) -> str:
    """Return "hertz" or "hooke", the Yade law of the column's contact law (ValueError: none)."""
    law = col.contact_law
    q = law.damping_exponent
    if law.elastic == "hertz" and q not in (None, 0.25):
        raise ValueError(f"Yade expresses {LAWS}; not {law.name} (damping exponent q = {q})")
    if law.elastic == "hooke" and q not in (None, 0.0):
        raise ValueError(f"Yade expresses {LAWS}; not {law.name} (damping exponent q = {q})")
    if law.damped and not col.clip_attractive:
        raise ValueError(
            "Yade always clips attractive normal forces (Law2_ScGeom_MindlinPhys_Mindlin, "
            f"Law2_ScGeom_ViscElPhys_Basic): {law.name} needs column.clip_attractive = true"
        )
    return law.elastic


def _partner(value: float, pair_value: float, what: str) -> float:
    """Return the driver's material value x2 with 1 / (1/x1 + 1/x2) = value, x1 = 2 pair_value.

    0 when value is the beads' x1 itself (Yade drops a zero from the sum); negative when the
    driver's contact is stiffer than x1.
    """
    if value == 0.0 and pair_value == 0.0:
        return 0.0
    if value <= 0.0 or pair_value <= 0.0:
        raise ValueError(f"Yade's ViscElMat cannot give a {what} of {value!r} with {pair_value!r}")
    rest = 1.0 / value - 1.0 / (2.0 * pair_value)
    return 0.0 if rest == 0.0 else 1.0 / rest


def yade_coefficients(col: Column, drive_kind: str) -> dict:
    """Yade's material and contact parameters that give the column's law (ValueError: none).

    Hertz: ``young_beads``, ``young_driver`` (Pa, Poisson's ratios 0) and, when damped,
    ``betan_beads``, ``betan_driver`` (dimensionless); Hooke: ``kn_beads``, ``kn_driver``
    (N/m), ``cn_beads``, ``cn_driver`` (N s/m), the ViscElMat values. ``law`` names the
    Yade law ("hertz" or "hooke").
    """
    kind = _yade_law(col)
    law = col.contact_law
    k, c = col.contact_coefficients(drive_kind)
    k_pair, c_pair, k_drv, c_drv = float(k[-1]), float(c[-1]), float(k[0]), float(c[0])
    r, m = col.radius, col.mass
    if kind == "hooke":
        return {"law": kind, "kn_beads": 2.0 * k_pair, "cn_beads": 2.0 * c_pair,
                "kn_driver": _partner(k_drv, k_pair, "spring constant"),
                "cn_driver": _partner(c_drv, c_pair, "dashpot")}  # fmt: skip
    # Yade: R = R1 R2 / (R1 + R2), E = E1 E2 / (E2 + E1) (Poisson's ratios 0), kno = 4/3 E sqrt(R)
    r_pair = r * r / (r + r)
    young = 2.0 * k_pair / (4.0 / 3.0 * math.sqrt(r_pair))
    if drive_kind == "wall":
        r_wall = WALL_RADIUS_FACTOR * r
        e_wall = k_drv / (4.0 / 3.0 * math.sqrt(r_wall * r / (r_wall + r)))
        if not e_wall < young:
            raise ValueError(
                f"the wall contact's k = {k_drv:.6g} N/m^1.5 is at least that of a rigid wall on "
                f"Yade's beads ({young * 4 / 3 * math.sqrt(r):.6g}): Yade cannot express it"
            )
        young_driver = e_wall * young / (young - e_wall)
    else:
        young_driver = young
    out = {"law": kind, "young_beads": young, "young_driver": young_driver}
    if law.damped:
        # Yade's damping: 2 betan sqrt(m* 3/2 kno sqrt(xi)) dxi/dt; m* = m for the driver,
        # which is not dynamic
        out["betan_beads"] = c_pair / (2.0 * math.sqrt(1.5 * (m * m / (m + m)) * k_pair))
        out["betan_driver"] = c_drv / (2.0 * math.sqrt(1.5 * m * k_drv))
    return out


@dataclass
class Script:
    """A rendered Yade script and what the harness needs to read its record."""

    path: Path
    steps: int
    first_measured: int
    dt: float
    below: bool  # the record holds the height of the bead below the top one too
    law: str  # "hertz" or "hooke"


def render(scene: Scene, workdir: Path) -> Script:
    """Write the scene's ``heights.txt`` and ``column.py`` into workdir (ValueError: no law)."""
    col, drv, run = scene.column, scene.drive, scene.run
    law = yade_coefficients(col, drv.kind)
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    t_ramp = drv.ramp_periods * drv.period
    z_start = 0.0 if t_ramp > 0 else drv.amplitude * math.cos(drv.phase)  # the drive at t = 0
    heights = col.rest_heights(drv.kind) + z_start
    (workdir / "heights.txt").write_text("".join(f"{number(z)}\n" for z in heights))
    values = {
        "n_beads": str(col.n_beads), "scene_id": scene.scene_id,
        "driver": "vibrating wall" if drv.kind == "wall" else "driven bead",
        "radius": number(col.radius), "mass": number(col.mass), "density": number(col.density),
        "gravity": number(col.gravity), "dt": number(dt), "steps": str(n_end),
        "amplitude": number(drv.amplitude), "frequency": number(drv.omega / (2.0 * math.pi)),
        "phase": number(drv.phase), "omega": number(drv.omega), "t_ramp": number(t_ramp),
    }  # fmt: skip
    values.update({key: number(v) for key, v in law.items() if key != "law"})
    # the body below the top bead: a bead, or the driven bead (a wall is no body to record)
    below = run.separation and (col.n_beads > 1 or drv.kind == "bead")
    flags = {"hertz": law["law"] == "hertz", "hooke": law["law"] == "hooke",
             "damped": col.contact_law.damped, "wall": drv.kind == "wall",
             "bead": drv.kind == "bead", "below": below, "ramp": t_ramp > 0}  # fmt: skip
    path = workdir / "column.py"
    path.write_text(fill(TEMPLATE, flags, values))
    return Script(path, n_end, n_trans, dt, below, law["law"])
