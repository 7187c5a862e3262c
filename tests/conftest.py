"""Scene factories shared by the tests."""

import pytest

from beadcol.model.params import Column, Drive, alpha_from_beta, mu_from_kappa, time_scale

PAPER_KAPPA, PAPER_LENGTH, PAPER_DENSITY = 2000.0, 50.0, 2500.0  # m^2/s^2, m, kg/m^3


def paper_column(n_beads=100, b=0.0, **kw) -> Column:
    """The paper's column (kappa 2000 m^2/s^2, L 50 m) with N beads and damping b."""
    convention = kw.get("length_convention", "paper")
    from beadcol.model.params import radius_from_length

    T = time_scale(PAPER_LENGTH, PAPER_KAPPA, 9.81)
    return Column(
        n_beads,
        radius_from_length(n_beads, PAPER_LENGTH, convention),
        PAPER_DENSITY,
        mu_from_kappa(PAPER_KAPPA, PAPER_DENSITY),
        alpha_from_beta(b * PAPER_KAPPA * T, PAPER_DENSITY),
        **kw,
    )


def paper_drive(Omega, kind="bead", amplitude=1e-4, **kw) -> Drive:
    """Drive at dimensionless frequency Omega of the paper's column."""
    return Drive(kind, amplitude, Omega / time_scale(PAPER_LENGTH, PAPER_KAPPA, 9.81), **kw)


@pytest.fixture
def column_factory():
    return paper_column


@pytest.fixture
def drive_factory():
    return paper_drive
