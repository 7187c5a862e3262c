"""Recorded top-bead heights of an external code, checked and measured as native measures.

Every external engine (LAMMPS, LIGGGHTS, Yade, KRATOS) records the top bead's height (and the
one's below) every step; ``trouble`` says what makes such a record untrustworthy and
``measure_heights`` fills the row: ``response_from_samples`` on the top bead's displacement
from rest over the measured steps, and the first step at which the top contact is open.
"""

from __future__ import annotations

import math

import numpy as np

from beadcol.engines.base import Outcome, Row
from beadcol.model.response import response_from_samples
from beadcol.scene import Scene


def trouble(z: np.ndarray, below: np.ndarray | None, scene: Scene, dt: float) -> str:
    """Return what makes recorded absolute heights untrustworthy ('' when nothing does).

    A drive step below ten times the spacing of doubles at the top's height is lost to
    round-off; an overlap beyond the bead radius is outside the contact law's range.
    """
    if not np.all(np.isfinite(z)) or (below is not None and not np.all(np.isfinite(below))):
        return "non-finite positions"
    drive_step = scene.drive.amplitude * scene.drive.omega * dt
    spacing = float(np.spacing(np.max(np.abs(z))))
    if drive_step < 10 * spacing:
        return (
            f"the drive moves the beads by {drive_step:.3g} m per step, below ten times the "
            f"spacing {spacing:.3g} m of doubles at the top's height: lost to round-off"
        )
    radius = scene.column.radius
    if below is not None and np.max(2 * radius - (z - below)) > radius:
        return "the top contact's overlap exceeded the bead radius"
    return ""


def measure_heights(row: Row, scene: Scene, dt: float, first_measured: int, z: np.ndarray,
                    below: np.ndarray | None) -> Outcome:  # fmt: skip
    """Fill the row's response and separation from the top bead's z(t_n) (m), n = 0..steps.

    below: the height (m) of the bead below the top one (None for one bead on the wall).
    Returns the outcome, with the trajectory when the scene asks for it.
    """
    col, drv, run = scene.column, scene.drive, scene.run
    n0, steps = first_measured, z.size - 1
    if run.response:
        u = z[n0:] - col.rest_heights(drv.kind)[-1]
        rr, phase, spread = response_from_samples(
            u, n0, dt, drv.omega, drv.phase, drv.amplitude, run.window
        )
        row.update(reciprocal_response=rr, response_phase=phase, response_spread=spread)
    if run.separation:
        t = np.arange(n0, steps + 1) * dt
        if below is None:  # one bead on the wall
            xi = col.radius - (z[n0:] - drv.amplitude * np.cos(drv.omega * t + drv.phase))
        else:
            xi = 2 * col.radius - (z[n0:] - below[n0:])
        opened = np.flatnonzero(xi <= 0.0)
        row["separated"] = bool(opened.size)
        row["separation_time"] = t[opened[0]] if opened.size else math.nan
    return Outcome(row, z if run.trajectory else None)
