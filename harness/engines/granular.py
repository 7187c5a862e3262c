"""Granular coefficients of LAMMPS and LIGGGHTS equal to the native contact law.

LAMMPS (pair_style granular, 22Jul2025) and LIGGGHTS (``hertz/stiffness``,
``hooke/stiffness``): F = k delta (hooke) or k a delta (hertz, a = sqrt(R_eff delta)) plus
eta times the approach speed, with eta = eta0 (velocity), eta0 m_eff (mass_velocity),
eta0 m_eff a (viscoelastic), or alpha(e) or beta(e) times sqrt(m_eff F / delta) (tsuji,
coeff_restitution: eta0 is e). Native: k xi^p + c xi^q dxi/dt. Pairs: R_eff = R/2,
m_eff = m/2; wall: R_eff = R, m_eff = m. LAMMPS' classic styles take the same k and eta0
(gran/hertz/history as viscoelastic hertz, gran/hooke and gran/hooke/history as
mass_velocity hooke).
"""

from __future__ import annotations

import math

from beadcol.reference_solver.params import Column


def coefficients(col: Column, drive_kind: str) -> dict[str, float]:
    """Return k_pair, gamma_pair, k_wall, gamma_wall (SI) of a column's contact law."""
    law = col.contact_law
    k, c = col.contact_coefficients(drive_kind)
    m, r = col.mass, col.radius
    out = {}
    for name, k_contact, c_contact, r_eff, m_eff in (("pair", k[-1], c[-1], r / 2, m / 2),
                                                       ("wall", k[0], c[0], r, m)):  # fmt: skip
        out[f"k_{name}"] = k_contact / math.sqrt(r_eff) if law.elastic == "hertz" else k_contact
        if law.damping in ("tsuji", "restitution"):
            eta = law.restitution
        elif law.damping == "viscoelastic" or not law.damped:
            eta = c_contact / (math.sqrt(r_eff) * m_eff)
        elif law.damping == "mass_velocity":
            eta = c_contact / m_eff
        else:  # velocity
            eta = c_contact
        out[f"gamma_{name}"] = eta
    return out
