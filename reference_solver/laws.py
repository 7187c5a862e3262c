"""Contact laws from the parameters DEM codes take: Young's modulus, Poisson's ratio, e.

Every law is ``F = k xi^p + c xi^q dxi/dt`` (:class:`ContactLaw`); here its coefficients
follow from the material and the damping model, with R*, m* = R/2, m/2 for a pair of beads
and R, m for a bead on the wall. The damping models and their exponents q:

- ``viscoelastic``: c = gamma_n m* sqrt(R* xi), q = 1/2 (gamma_n in 1/(m s));
- ``velocity``: a constant dashpot c = eta_n (N s/m), q = 0;
- ``mass_velocity``: c = gamma_n m* (gamma_n in 1/s), q = 0;
- ``tsuji``: c = alpha(e) sqrt(m* F/xi), Tsuji's polynomial alpha(e) (as LAMMPS 22Jul2025
  writes it, without the later factor sqrt(2)); q = 1/4 for Hertz, 0 for Hooke;
- ``restitution``: c = beta(e) sqrt(m* F/xi) with the restitution mapping of LAMMPS'
  ``coeff_restitution`` (= LIGGGHTS' ``model hertz``): Hertz beta = -sqrt(5) ln e /
  sqrt(ln^2 e + pi^2), Hooke beta = -2 ln e / sqrt(ln^2 e + pi^2); q = 1/4 for Hertz, 0 for
  Hooke.
"""

from __future__ import annotations

import math

from .params import ContactLaw

DAMPING_MODELS = ("none", "viscoelastic", "velocity", "mass_velocity", "tsuji", "restitution")
# (damping model, elastic law) -> exponent q of the damping force c xi^q dxi/dt
EXPONENTS = {
    "viscoelastic": {"hertz": 0.5, "hooke": 0.5},
    "velocity": {"hertz": 0.0, "hooke": 0.0},
    "mass_velocity": {"hertz": 0.0, "hooke": 0.0},
    "tsuji": {"hertz": 0.25, "hooke": 0.0},
    "restitution": {"hertz": 0.25, "hooke": 0.0},
}
# the parameter each damping model takes
PARAMETER = {"viscoelastic": "gamma_n", "velocity": "eta_n", "mass_velocity": "gamma_n",
             "tsuji": "restitution", "restitution": "restitution"}  # fmt: skip


def effective_modulus(young: float, poisson: float, young_2: float, poisson_2: float) -> float:
    """E* = 1 / ((1 - nu1^2) / E1 + (1 - nu2^2) / E2) (Pa) of two bodies in contact."""
    return 1.0 / ((1.0 - poisson * poisson) / young + (1.0 - poisson_2 * poisson_2) / young_2)


def tsuji_alpha(e: float) -> float:
    """Return Tsuji's damping coefficient alpha(e) (dimensionless), summed as LAMMPS does."""
    d = 1.2728 - 4.2783 * e + 11.087 * (e * e)
    d += -22.348 * (e * e * e) + 27.467 * e**4
    d += -18.022 * e**5 + 4.8218 * e**6
    return d


def restitution_beta(e: float, elastic: str) -> float:
    """Return beta(e) of ``restitution`` damping (dimensionless), per elastic law."""
    log = math.log(e)
    root = math.sqrt(math.pi * math.pi + log * log)
    if elastic == "hooke":
        return -2.0 * log / root
    return -math.sqrt(5.0) * log / root


def damping_coefficient(model: str, value: float, elastic: str, k: float, m_eff: float,
                        r_eff: float) -> float:  # fmt: skip
    """Return the coefficient c (N s/m^(1+q)) of one contact under a damping model.

    k: the elastic coefficient of the contact (N/m^p); m_eff (kg), r_eff (m).
    """
    if model == "viscoelastic":
        return value * m_eff * math.sqrt(r_eff)
    if model == "velocity":
        return value
    if model == "mass_velocity":
        return value * m_eff
    factor = tsuji_alpha(value) if model == "tsuji" else restitution_beta(value, elastic)
    return factor * math.sqrt(m_eff * k)


def contact_law(elastic: str, k_pair: float, k_wall: float, damping: str, value: float,
                mass: float, radius: float) -> ContactLaw:  # fmt: skip
    """Return the ContactLaw of an elastic law and a damping model with its parameter.

    k_pair, k_wall: the elastic coefficients; mass (kg) and radius (m) of one bead.
    """
    if damping == "none":
        return ContactLaw(elastic, k_pair, k_wall, damping="none")
    c_pair = damping_coefficient(damping, value, elastic, k_pair, 0.5 * mass, 0.5 * radius)
    c_wall = damping_coefficient(damping, value, elastic, k_wall, mass, radius)
    q = EXPONENTS[damping][elastic]
    e = value if PARAMETER[damping] == "restitution" else None
    return ContactLaw(elastic, k_pair, k_wall, q, c_pair, c_wall, damping, e)


def hertz_coefficients(radius: float, young: float, poisson: float, wall_young: float,
                       wall_poisson: float) -> tuple[float, float]:  # fmt: skip
    """Return Hertz k = 4/3 E* sqrt(R*) (N/m^1.5) of a pair of beads and of bead and wall."""
    pair = 4.0 / 3.0 * effective_modulus(young, poisson, young, poisson) * math.sqrt(0.5 * radius)
    wall = 4.0 / 3.0 * effective_modulus(young, poisson, wall_young, wall_poisson)
    return pair, wall * math.sqrt(radius)
