"""A drive with a nonzero phase: native and LAMMPS start from the same driver state.

The driver follows A0 cos(omega t + phase) from t = 0 on, so at t = 0 it already moves at
-A0 omega sin(phase); with damping that velocity enters the bottom contact's force in the
very first force evaluation. Both engines must then agree to round-off, as at phase 0.
"""

import math

import numpy as np
import pytest

from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.reference_solver.solver import schedule

# (drive settings, what they test): the reported small drive, whose contacts never open, and
# a drive above the separation threshold, whose contacts open so the clipping acts
DRIVES = {
    "closed": {"amplitude": 1e-4, "Omega": 1.0},
    "separating": {"Gamma": 1.5, "Omega": 3.0},
}


def phase_scene(kind, pair_style, clip, phase, drive):
    """Damped N = 10 column (L = 5 m), 2 + 4 periods, top-bead trajectory recorded."""
    return scene_from_dict({
        "column": {"n_beads": 10, "length": 5.0, "kappa": 2000.0, "b": 0.03,
                   "density": 2500.0, "clip_attractive": clip},
        "drive": {"kind": kind, "phase": phase} | DRIVES[drive],
        "run": {"transient_periods": 2, "periods": 4, "steady": False},
        "measure": {"trajectory": True}, "lammps": {"pair_style": pair_style},
    })  # fmt: skip


def valid_scene(kind, pair_style, clip, phase, drive):
    """The scene at phase, or for the wall at the nearest phase LAMMPS' wiggle can start at:
    (phase + pi) / (omega dt) a whole number of steps at the automatic dt."""
    sc = phase_scene(kind, pair_style, clip, phase, drive)
    if kind == "wall":
        dt = schedule(sc.column, sc.drive, sc.run)[0]
        steps = round((phase + math.pi) / (sc.drive.omega * dt))
        sc = phase_scene(kind, pair_style, clip, steps * sc.drive.omega * dt - math.pi, drive)
        assert abs(sc.drive.phase - phase) < sc.drive.omega * dt
    return sc


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("pair_style", ["granular", "gran/hertz/history"])
@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("phase", [1.0, 2.5])
@pytest.mark.parametrize("drive", list(DRIVES))
def test_native_and_lammps_agree_at_nonzero_phase(tmp_path, kind, pair_style, clip, phase,
                                                  drive):  # fmt: skip
    sc = valid_scene(kind, pair_style, clip, phase, drive)
    native, z_native = run_engine("native", sc, tmp_path)
    lammps, z_lammps = run_engine("lammps", sc, tmp_path)
    assert native["status"] == "ok", native["message"]
    assert lammps["status"] == "ok", lammps["message"]
    assert native["steps"] == lammps["steps"]
    assert native["dt"] == lammps["dt"]
    r_native, r_lammps = native["reciprocal_response"], lammps["reciprocal_response"]
    assert abs(r_native - r_lammps) <= 1e-9 * abs(r_lammps), (r_native, r_lammps)
    assert z_native.shape == z_lammps.shape
    worst = np.max(np.abs(z_native - z_lammps)) / sc.drive.amplitude
    assert worst <= 1e-6, f"top-bead trajectories differ by {worst:.3g} A0"
