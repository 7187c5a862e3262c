"""KRATOS DEM inputs: material constants equal to the native law, .mdpa, materials, parameters.

KRATOS' ``DEM_D_Hertz_viscous_Coulomb`` (KratosDEMApplication 10.4) gives a contact of overlap
xi the normal force ``2/3 Kn xi - 2 gamma sqrt(m* Kn) v_n``, ``Kn = 2 E* sqrt(R* xi)``, clipped
at 0 (the damping is cut so that the total never pulls). That is beadcol's Hertz law
``k xi^1.5 + c xi^(1/4) dxi/dt`` with ``k = 4/3 E* sqrt(R*)`` and ``c = 2 gamma sqrt(1.5 m* k)``.
KRATOS takes gamma from the restitution coefficient e of the material relation through a
Thornton-type fit (``GammaForHertzThornton`` of its ``sphere_strategy.py``); the e written here
is that fit inverted, so that KRATOS' gamma equals the scene's to round-off. The pairs and the
wall contact each have their own material relation (so their own e); the beads have Poisson's
ratio 0, the wall too, and the wall the Young's modulus that gives its contact ``k_wall``.

Only numbers the harness computed reach the files; no text of a scene is pasted into them.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from beadcol.harness.engines.template import number
from beadcol.harness.scene import Scene
from beadcol.reference_solver.solver import schedule

LAW = "DEM_D_Hertz_viscous_Coulomb"
PROBLEM = "column"  # KRATOS reads PROBLEM + "DEM.mdpa" and PROBLEM + "DEM_FEM_boundary.mdpa"
E_MIN, E_MAX = 0.001, 0.999  # KRATOS clamps e below E_MIN and gives gamma = 0 above E_MAX
# the wall: one triangle in the plane z = 0 around the column's axis, WALL_SIZE radii across
WALL_SIZE = 100.0


def thornton_gamma(e: float) -> float:
    """KRATOS' damping ratio gamma of a Hertz contact of restitution coefficient e.

    The arithmetic of ``GammaForHertzThornton`` (KratosDEMApplication 10.4), operation by
    operation, so that the gamma computed here is KRATOS' to the last bit.
    """
    if e < E_MIN:
        e = E_MIN
    if e > E_MAX:
        return 0.0
    h1, h2, h3, h4, h5 = -6.918798, -16.41105, 146.8049, -796.4559, 2928.711
    h6, h7, h8, h9, h10 = -7206.864, 11494.29, -11342.18, 6276.757, -1489.915
    alpha = e * (h1 + e * (h2 + e * (h3 + e * (h4 + e * (h5 + e * (h6 + e * (h7 + e * (
        h8 + e * (h9 + e * h10)))))))))  # fmt: skip
    return math.sqrt(1.0 / (1.0 - (1.0 + e) * (1.0 + e) * math.exp(alpha)) - 1.0)


def restitution_for_gamma(gamma: float) -> float:
    """Return the restitution coefficient e whose ``thornton_gamma(e)`` is gamma.

    To round-off: the e nearest (gamma to about 1e-13, the granularity of the fit's
    cancellation). gamma = 0 gives e = 1. Raises ValueError for a gamma the fit cannot give (above
    gamma(0.001) or between 0 and gamma(0.999)).
    """
    if gamma == 0.0:
        return 1.0
    lo, hi = E_MIN, E_MAX  # gamma decreases with e
    if not thornton_gamma(hi) <= gamma <= thornton_gamma(lo):
        raise ValueError(
            f"KRATOS' restitution fit gives damping ratios {thornton_gamma(hi):.6g} to "
            f"{thornton_gamma(lo):.6g} (e = {E_MAX} to {E_MIN}) or 0, not {gamma:.6g}"
        )
    while True:
        mid = 0.5 * (lo + hi)
        if mid in (lo, hi):
            break
        lo, hi = (mid, hi) if thornton_gamma(mid) > gamma else (lo, mid)
    return min((lo, hi), key=lambda e: abs(thornton_gamma(e) - gamma))


@dataclass(frozen=True)
class Material:
    """KRATOS' constants of the column: Young's moduli (Pa), restitution coefficients."""

    young: float  # the beads' (Poisson's ratio 0)
    wall_young: float  # the wall's (Poisson's ratio 0)
    gamma_pair: float  # damping ratios the law needs (0: undamped)
    gamma_wall: float
    e_pair: float  # the restitution coefficients written, KRATOS' fit inverted
    e_wall: float


def kratos_material(scene: Scene) -> Material:
    """KRATOS' material constants equal to the scene's contact law (ValueError: none exist).

    Pairs: ``E* = E / 2``, ``k_pair = 4/3 E* sqrt(R/2)``; the wall contact: ``1/E*_w = 1/E +
    1/E_w``, ``k_wall = 4/3 E*_w sqrt(R)``; ``gamma = c / (2 sqrt(1.5 m* k))`` for each.
    """
    col = scene.column
    law = col.contact_law
    if law.elastic != "hertz" or law.damping_exponent not in (None, 0.25):
        raise ValueError(
            f"KRATOS ({LAW}) expresses only the Hertz law with none or a damping force "
            f"c xi^(1/4) dxi/dt (damping none, restitution or tsuji), not {law.name}"
        )
    if law.damped and not col.clip_attractive:
        raise ValueError(
            f"KRATOS ({LAW}) always clips attractive contact forces: a damped law needs "
            "column.clip_attractive = true"
        )
    r, m = col.radius, col.mass
    pair_modulus = 0.75 * law.k_pair / math.sqrt(0.5 * r)  # E* of a pair
    wall_modulus = 0.75 * law.k_wall / math.sqrt(r)
    young = 2.0 * pair_modulus
    if not wall_modulus < young:
        raise ValueError(
            f"KRATOS' wall contact (1/E* = 1/E + 1/E_w) cannot reach k_wall = {law.k_wall:.6g} "
            f"N/m^1.5: it needs k_wall below {4.0 / 3.0 * young * math.sqrt(r):.6g} N/m^1.5"
        )
    wall_young = 1.0 / (1.0 / wall_modulus - 1.0 / young)
    gamma_pair = gamma_wall = 0.0
    if law.damped:
        gamma_pair = law.c_pair / (2.0 * math.sqrt(1.5 * 0.5 * m * law.k_pair))
        gamma_wall = law.c_wall / (2.0 * math.sqrt(1.5 * m * law.k_wall))
    e_pair, e_wall = restitution_for_gamma(gamma_pair), restitution_for_gamma(gamma_wall)
    return Material(young, wall_young, gamma_pair, gamma_wall, e_pair, e_wall)


@dataclass(frozen=True)
class Inputs:
    """The files of one run and what the runner records."""

    path: Path  # the project parameters, in the run's folder
    steps: int
    first_measured: int
    dt: float
    record_below: bool  # also the bead below the top one (the top contact's overlap)
    material: Material


def _spheres_mdpa(heights, radius: float) -> str:
    ids = range(1, len(heights) + 1)
    lines = ["Begin ModelPartData", "End ModelPartData", "", "Begin Properties 0",
             "End Properties", "", "Begin Nodes"]  # fmt: skip
    lines += [f"{i} 0.0 0.0 {number(z)}" for i, z in zip(ids, heights, strict=True)]
    lines += ["End Nodes", "", "Begin Elements SphericParticle3D"]
    lines += [f"{i} 0 {i}" for i in ids]
    lines += ["End Elements", "", "Begin NodalData RADIUS"]
    lines += [f"{i} 0 {number(radius)}" for i in ids]
    lines += ["End NodalData", "", "Begin SubModelPart column", "Begin SubModelPartNodes"]
    lines += [str(i) for i in ids]
    lines += ["End SubModelPartNodes", "Begin SubModelPartElements"]
    lines += [str(i) for i in ids]
    lines += ["End SubModelPartElements", "End SubModelPart"]
    return "\n".join(lines) + "\n"


def _wall_mdpa(scene: Scene) -> str:
    """One rigid triangle at z = 0 moving as A cos(omega t + phase) (an exact sinusoid).

    KRATOS moves it to ``(V / w) sin(w (t - t_s))`` with velocity ``V cos(w (t - t_s))``;
    ``V = A w`` and ``t_s = -(phase + pi/2) / w`` give ``A cos(w t + phase)``; t_s is taken
    modulo the period in (-T, 0], as KRATOS holds the face still before t_s.
    """
    drv = scene.drive
    side = WALL_SIZE * scene.column.radius
    corners = ((-side, -side), (side, -side), (0.0, side))
    start = -(((drv.phase + 0.5 * math.pi) / drv.omega) % drv.period)
    lines = ["Begin ModelPartData", "End ModelPartData", "", "Begin Properties 0",
             "End Properties", "", "Begin Nodes"]  # fmt: skip
    lines += [f"{i} {number(x)} {number(y)} 0.0" for i, (x, y) in enumerate(corners, 1)]
    lines += ["End Nodes", "", "Begin Conditions RigidFace3D3N", "1 0 1 2 3",
              "End Conditions", "", "Begin SubModelPart floor", "Begin SubModelPartData",
              "RIGID_BODY_MOTION 1", "FIXED_MESH_OPTION 0",
              f"LINEAR_VELOCITY [3] (0.0, 0.0, {number(drv.amplitude * drv.omega)})",
              f"VELOCITY_PERIOD {number(drv.period)}",
              f"VELOCITY_START_TIME {number(start)}", "VELOCITY_STOP_TIME 1e30",
              "ANGULAR_VELOCITY [3] (0.0, 0.0, 0.0)", "ROTATION_CENTER [3] (0.0, 0.0, 0.0)",
              "ANGULAR_VELOCITY_PERIOD 0.0", "ANGULAR_VELOCITY_START_TIME 0.0",
              "ANGULAR_VELOCITY_STOP_TIME 1e30", "IDENTIFIER floor", "TOP 0", "BOTTOM 0",
              "FORCE_INTEGRATION_GROUP 0", "End SubModelPartData",
              "Begin SubModelPartNodes", "1", "2", "3", "End SubModelPartNodes",
              "Begin SubModelPartConditions", "1", "End SubModelPartConditions",
              "End SubModelPart"]  # fmt: skip
    return "\n".join(lines) + "\n"


def _relation(ids: list[int], e: float) -> dict:
    """Return a material relation: the law, its e (1: undamped, KRATOS' gamma = 0), no friction."""
    return {"material_ids_list": ids, "Variables": {
        "COEFFICIENT_OF_RESTITUTION": e, "STATIC_FRICTION": 0.0, "DYNAMIC_FRICTION": 0.0,
        "DEM_DISCONTINUUM_CONSTITUTIVE_LAW_NAME": LAW}}  # fmt: skip


def materials(scene: Scene, material: Material) -> dict:
    """MaterialsDEM.json: bead material 1, wall material 2, a relation for pairs and wall."""
    beads = {"PARTICLE_DENSITY": scene.column.density, "YOUNG_MODULUS": material.young,
             "POISSON_RATIO": 0.0}  # fmt: skip
    wall = {"YOUNG_MODULUS": material.wall_young, "POISSON_RATIO": 0.0}
    return {
        "materials": [{"material_name": "beads", "material_id": 1, "Variables": beads},
                      {"material_name": "wall", "material_id": 2, "Variables": wall}],
        "material_relations": [_relation([1, 1], material.e_pair),
                               _relation([1, 2], material.e_wall)],
        "material_assignation_table": [["SpheresPart", "beads"], ["RigidFacePart", "wall"]],
    }  # fmt: skip


def parameters(scene: Scene, dt: float, steps: int) -> dict:
    """ProjectParametersDEM.json: symplectic Euler, no rotation, no global damping, no output."""
    col = scene.column
    return {
        "problem_name": PROBLEM, "Dimension": 3, "BoundingBoxOption": False,
        "dem_inlet_option": False, "GravityX": 0.0, "GravityY": 0.0, "GravityZ": -col.gravity,
        "RotationOption": False, "CleanIndentationsOption": False, "GlobalDamping": 0.0,
        "solver_settings": {
            "strategy": "sphere_strategy", "RemoveBallsInitiallyTouchingWalls": False,
            "material_import_settings": {"materials_filename": "MaterialsDEM.json"}},
        "DeltaOption": "Absolute", "SearchTolerance": 0.5 * col.radius,
        "search_tolerance_against_walls": 0.5 * col.radius, "CoordinationNumber": 10,
        "VirtualMassCoefficient": 1.0, "RollingFrictionOption": False,
        "TranslationalIntegrationScheme": "Symplectic_Euler",
        "RotationalIntegrationScheme": "Direct_Integration", "AutomaticTimestep": False,
        "MaxTimeStep": dt, "FinalTime": (steps + 0.5) * dt, "NeighbourSearchFrequency": 1,
        "ElementType": "SphericPartDEMElement3D", "do_print_results_option": False,
        "OutputTimeStep": 1e30, "GraphExportFreq": 1e30, "VelTrapGraphExportFreq": 1e30,
        "ControlTime": 1e30, "EnergyCalculationOption": False, "VelocityTrapOption": False,
    }  # fmt: skip


def check_drive(scene: Scene) -> None:
    """Raise ValueError when KRATOS cannot move the scene's driver exactly."""
    if scene.drive.kind != "wall":
        raise ValueError(
            "KRATOS cannot prescribe a sphere's motion exactly (its kinematic constraints fix "
            'a velocity and integrate the position from it): only drive.kind = "wall" runs'
        )
    if scene.drive.ramp_periods > 0:
        raise ValueError("KRATOS' rigid-face motion cannot ramp: set drive.ramp_periods = 0")


def check(scene: Scene) -> Material:
    """Return the scene's KRATOS material; ValueError: a drive or a law KRATOS lacks."""
    check_drive(scene)
    return kratos_material(scene)


def write_inputs(scene: Scene, folder: Path) -> Inputs:
    """Write the scene's KRATOS files into folder (ValueError: a scene KRATOS cannot run)."""
    col, drv, run = scene.column, scene.drive, scene.run
    material = check(scene)
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    heights = col.rest_heights(drv.kind)[1:] + drv.amplitude * math.cos(drv.phase)
    (folder / f"{PROBLEM}DEM.mdpa").write_text(_spheres_mdpa(heights, col.radius))
    (folder / f"{PROBLEM}DEM_FEM_boundary.mdpa").write_text(_wall_mdpa(scene))
    (folder / "MaterialsDEM.json").write_text(json.dumps(materials(scene, material), indent=1))
    (folder / "ProjectParametersDEM.json").write_text(
        json.dumps(parameters(scene, dt, n_end), indent=1)
    )
    below = run.separation and col.n_beads > 1
    record = {"steps": n_end, "below": below, "record_file": "top.txt",
              "gamma_file": "gamma.json"}  # fmt: skip
    (folder / "record.json").write_text(json.dumps(record, indent=1))
    return Inputs(folder / "ProjectParametersDEM.json", n_end, n_trans, dt, below, material)
