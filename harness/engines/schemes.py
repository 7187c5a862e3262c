"""The time schemes of beadcol's engines, in one place: id -> the native twin that runs it.

An engine declares its scheme by one of these ids (``Engine.scheme``); an external code's
error estimate and its ``native (twin)`` comparison come from the twin of its scheme: the
``reference_solver.solver.SCHEMES`` motion and the native engine that runs it.
"""

from __future__ import annotations

from typing import NamedTuple


class Scheme(NamedTuple):
    """A time scheme: its native motion (``solver.SCHEMES``) and the twin engine's name."""

    motion: str
    twin: str


VERLET = "velocity-verlet-lammps"  # LAMMPS' fix nve with the driver at t_n
SECANT = "velocity-verlet-lammps+secant-drive"  # LIGGGHTS' moving mesh wall
EULER = "velocity-verlet-lammps+euler-drive"  # Yade's driven body
AHEAD = "symplectic-euler+wall-ahead"  # KRATOS' rigid face
PREDICTOR = "velocity-verlet+predictor"  # damping velocities predicted to t_n
RICHARDSON = "velocity-verlet+predictor+richardson"  # the predictor extrapolated to dt -> 0

SCHEMES = {
    VERLET: Scheme("exact", "native"),
    SECANT: Scheme("secant", "native-secant"),
    EULER: Scheme("euler", "native-euler"),
    AHEAD: Scheme("ahead", "native-ahead"),
    PREDICTOR: Scheme("predictor", "native-predictor"),
}
TWINS = {scheme: s.motion for scheme, s in SCHEMES.items()}  # scheme -> native motion
TWIN_ENGINES = {scheme: s.twin for scheme, s in SCHEMES.items()}  # scheme -> twin engine
