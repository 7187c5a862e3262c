"""The onset of separation by direct simulation (native and LAMMPS) against |R^-1|."""

import dataclasses

import numpy as np

from beadcol.harness.campaigns.onset import onset_row
from beadcol.harness.engines import load_scene, run_engine
from beadcol.harness.shipped import shipped_path
from beadcol.reference_solver.solver import simulate

STIFF = shipped_path("scene", "stiff_column")


def stiff(*settings):
    return load_scene(STIFF, list(settings))


def test_bisection_brackets_the_onset_to_its_tolerance(tmp_path):
    sc = stiff("column.n_beads=10", "drive.Omega=0.25", "run.transient_periods=10",
               "drive.ramp_periods=6", "run.periods=3")  # fmt: skip
    row = onset_row(sc, "native", 1e-3, tmp_path)
    lo, hi = row["Gamma_c_lo"], row["Gamma_c_hi"]
    assert lo < row["Gamma_c"] < hi
    assert hi - lo <= 1e-3 * hi
    for Gamma, expected in ((lo, False), (hi, True)):
        amplitude = Gamma * sc.column.gravity / sc.drive.omega**2
        trial = dataclasses.replace(sc, drive=dataclasses.replace(sc.drive, amplitude=amplitude))
        assert simulate(trial.column, trial.drive, trial.run).separated is expected
    assert row["separated_below_one"]


def test_the_linear_criterion_is_approached_at_low_frequency(tmp_path):
    """10 beads: direct Gamma_c / |R^-1| - 1 = -2.6 % at Omega = 0.25, -1.4 % at 0.1."""
    deviation = []
    for Omega in (0.25, 0.1):
        sc = stiff("column.n_beads=10", f"drive.Omega={Omega}", "run.transient_periods=10",
                   "drive.ramp_periods=6", "run.periods=3")  # fmt: skip
        row = onset_row(sc, "native", 1e-3, tmp_path)
        deviation.append(row["Gamma_c"] / row["Gamma_c_linear"] - 1)
    assert -0.04 < deviation[0] < deviation[1] < 0


def test_linear_engines_give_the_linear_criterion(tmp_path):
    sc = stiff("column.n_beads=10")
    linear, bessel = (
        onset_row(sc, "linear", 1e-3, tmp_path),
        onset_row(sc, "bessel", 1e-3, tmp_path),
    )
    assert linear["Gamma_c"] == linear["Gamma_c_linear"]
    assert bessel["Gamma_c"] == bessel["Gamma_c_theory"]
    assert linear["evaluations"] == bessel["evaluations"] == 0


def test_lammps_finds_the_same_onset_as_native(tmp_path):
    sc = stiff("column.n_beads=3", "drive.Omega=2.0", "run.transient_periods=6",
               "drive.ramp_periods=3", "run.periods=2")  # fmt: skip
    native = onset_row(sc, "native", 1e-2, tmp_path)
    lammps = onset_row(sc, "lammps", 1e-2, tmp_path)
    assert lammps["status"] == "ok"
    assert lammps["engine_version"]
    assert (lammps["Gamma_c_lo"], lammps["Gamma_c_hi"]) == (
        native["Gamma_c_lo"],
        native["Gamma_c_hi"],
    )


def test_above_resonance_the_hertz_harmonics_delay_the_onset(tmp_path):
    """Omega = 5, b = 0.03, 50 beads: linear Gamma_c = 0.195, direct 0.26.

    At Gamma = 0.23 the top bead's acceleration has a fundamental above g (1.13 g), so the
    linear criterion says it separates; the second harmonic of the unloading Hertz contacts
    (0.24 g) keeps the top contact's force m (g + a) positive, and it does not.
    """
    sc = stiff("drive.Omega=5.0", "drive.Gamma=0.23", "measure.trajectory=true")
    row, z = run_engine("native", sc, tmp_path)
    assert not row["separated"]
    n0 = int(round(sc.run.transient_periods * sc.drive.period / row["dt"]))
    a = np.diff(z[n0:], 2) / row["dt"] ** 2
    t = np.arange(a.size) * row["dt"]
    g = sc.column.gravity

    def harmonic(k):
        return abs(2 * np.mean(a * np.exp(-1j * k * sc.drive.omega * t))) / g

    assert harmonic(1) > 1.05
    assert harmonic(2) > 0.15
    assert (g + a).min() > 0
