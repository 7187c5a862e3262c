"""A scene's ``[contact]`` section: its contact law, each law and damping model with its keys."""

from __future__ import annotations

import math

from beadcol.harness.reader import Reader
from beadcol.reference_solver import laws, params
from beadcol.reference_solver.params import Column

CONTACT_KEYS = {"law", "damping", "young", "poisson", "wall_young", "wall_poisson", "k_n",
                "wall_k_n", "gamma_n", "eta_n", "restitution"}  # fmt: skip


# [contact]: the keys each elastic law takes, and those of the damping models
LAW_KEYS = {"hertz": ("young", "poisson", "wall_young", "wall_poisson"),
            "hooke": ("k_n", "wall_k_n")}  # fmt: skip
DAMPING_KEYS = ("gamma_n", "eta_n", "restitution")


def contact_key(contact: Reader) -> str:
    """Return the key of [contact] to name when the law's numbers overflow."""
    return next((k for k in ("young", "k_n") if contact.has(k)), "law")


def contact_column(col: Reader, contact: Reader, n: int, density: float, gravity: float,
                    clip: bool, convention: str) -> Column:  # fmt: skip
    """Build a column whose contact law comes from [contact] (the column: its geometry)."""
    for key in ("mu", "alpha", "kappa", "b", "beta"):
        if col.has(key):
            col.fail(key, "not with a [contact] section, which gives the contact law: give "
                     "the column's radius or length and density")  # fmt: skip
    size = col.one_of(("radius", "length"))
    value = col.number(size, positive=True)
    radius = value if size == "radius" else params.radius_from_length(n, value, convention)
    law = _law(contact, radius, density)
    elastic, damping = law.elastic, law.damping
    mu = law.k_pair / math.sqrt(radius)  # the continuum scales (Omega) of the equivalent Hertz law
    alpha = law.c_pair / math.sqrt(radius) if damping == "viscoelastic" else 0.0
    return Column(n, radius, density, mu, alpha if elastic == "hertz" else 0.0, gravity, clip,
                  convention, law)  # fmt: skip


def contact_law(table: dict, radius: float, density: float, source: str) -> params.ContactLaw:
    """Return the contact law of a [contact] table for beads of radius (m) and density."""
    return _law(Reader(source, "contact", table, CONTACT_KEYS), radius, density)


def _law(contact: Reader, radius: float, density: float) -> params.ContactLaw:
    """Read a [contact] section into its law (each law and damping model: its own keys)."""
    mass = 4.0 / 3.0 * math.pi * radius**3 * density
    elastic = contact.choice("law", tuple(LAW_KEYS), "hertz")
    damping = contact.choice("damping", laws.DAMPING_MODELS, "none")
    for other, keys in LAW_KEYS.items():
        for key in keys:
            if other != elastic and contact.has(key):
                contact.fail(key, f"not a parameter of the {elastic} law "
                             f"(it takes {', '.join(LAW_KEYS[elastic])})")  # fmt: skip
    wanted = laws.PARAMETER.get(damping)
    for key in DAMPING_KEYS:
        if key != wanted and contact.has(key):
            contact.fail(key, f"not a parameter of damping = {damping!r}"
                         + (f" (it takes {wanted})" if wanted else ""))  # fmt: skip
    if elastic == "hertz":
        young = contact.number("young", positive=True)
        poisson = _poisson(contact, "poisson", None)
        wall_young = contact.number("wall_young", young, positive=True)
        wall_poisson = _poisson(contact, "wall_poisson", poisson)
        k_pair, k_wall = laws.hertz_coefficients(radius, young, poisson, wall_young, wall_poisson)
    else:
        k_pair = contact.number("k_n", positive=True)
        k_wall = contact.number("wall_k_n", k_pair, positive=True)
    value = 0.0
    if wanted == "restitution":
        value = contact.number("restitution", positive=True)
        if value > 1.0:
            contact.fail("restitution", f"must lie in (0, 1], got {value!r}")
    elif wanted is not None:
        value = contact.number(wanted, nonnegative=True)
    return laws.contact_law(elastic, k_pair, k_wall, damping, value, mass, radius)


def _poisson(contact: Reader, key: str, default: float | None) -> float:
    value = contact.number(key, default)
    if not -1.0 < value < 0.5:
        contact.fail(key, f"must lie in (-1, 0.5), got {value!r}")
    return value
