"""Column parameters: material and continuum forms, length conventions, rest state (SI units)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

SQRT2 = math.sqrt(2.0)
DRIVE_KINDS = ("bead", "wall")
LENGTH_CONVENTIONS = ("paper", "surface")
ELASTIC_LAWS = {"hertz": 1.5, "hooke": 1.0}  # law -> exponent p of F = k xi^p
DAMPING_EXPONENTS = (0.0, 0.25, 0.5)  # q of the damping force c xi^q dxi/dt


@dataclass(frozen=True)
class ContactLaw:
    """Normal contact force ``F = k xi^p + c xi^q dxi/dt`` of the pairs and the wall contact.

    elastic: "hertz" (p = 3/2, k in N/m^1.5) or "hooke" (p = 1, k in N/m); damping_exponent
    q: None (no damping), 0 (a dashpot), 1/4 (restitution-based Hertz, Tsuji) or 1/2
    (viscoelastic Hertz), c in N s/m^(1+q). Pair coefficients join two beads (the driven
    bead too), wall coefficients the wall and bead 1.
    """

    elastic: str
    k_pair: float
    k_wall: float
    damping_exponent: float | None = None
    c_pair: float = 0.0
    c_wall: float = 0.0
    damping: str = ""  # the damping model's name, for rows (``beadcol.reference_solver.laws``)
    restitution: float | None = None  # e of the restitution-based models (tsuji, restitution)

    @property
    def name(self) -> str:
        """The law as rows name it: elastic law / damping model, e.g. "hertz/tsuji"."""
        return f"{self.elastic}/{self.damping or ('none' if not self.damped else 'custom')}"

    def __post_init__(self):
        if self.elastic not in ELASTIC_LAWS:
            raise ValueError(f"elastic law must be one of {', '.join(ELASTIC_LAWS)}")
        if self.damping_exponent is not None and self.damping_exponent not in DAMPING_EXPONENTS:
            raise ValueError(f"damping exponent must be one of {DAMPING_EXPONENTS}")

    @property
    def exponent(self) -> float:
        """Exponent p of the elastic force k xi^p."""
        return ELASTIC_LAWS[self.elastic]

    @property
    def damped(self) -> bool:
        """Whether the law has a damping force."""
        return self.damping_exponent is not None


def kappa_from_mu(mu: float, density: float) -> float:
    """Continuum elastic constant kappa (m^2/s^2) from the Hertz constant mu (Pa)."""
    return 3.0 * SQRT2 * mu / (math.pi * density)


def mu_from_kappa(kappa: float, density: float) -> float:
    """Hertz constant mu (Pa) from the continuum elastic constant kappa (m^2/s^2)."""
    return kappa * math.pi * density / (3.0 * SQRT2)


# beta (m^2/s) and alpha (Pa s) are related exactly as kappa and mu.
beta_from_alpha = kappa_from_mu
alpha_from_beta = mu_from_kappa


def column_length(n_beads: int, radius: float, convention: str = "paper") -> float:
    """Column length L (m): 2 N R ("paper") or (N + 1/2) 2R ("surface")."""
    if convention == "paper":
        return 2.0 * n_beads * radius
    if convention == "surface":
        return (2.0 * n_beads + 1.0) * radius
    raise ValueError(f"unknown length convention {convention!r}")


def radius_from_length(n_beads: int, length: float, convention: str = "paper") -> float:
    """Bead radius R (m) of a column of length L (m) under a length convention."""
    return length / column_length(n_beads, 1.0, convention)


def time_scale(length: float, kappa: float, gravity: float) -> float:
    """T = (L^5 / (g kappa^2))^(1/6) (s); Omega = omega T."""
    return (length**5 / (gravity * kappa**2)) ** (1.0 / 6.0)


def gamma_squared(length: float, kappa: float, gravity: float) -> float:
    """gamma^2 = (g^2 L^5 / kappa^2)^(1/3) (m)."""
    return (gravity**2 * length**5 / kappa**2) ** (1.0 / 3.0)


@dataclass(frozen=True)
class Column:
    """A column of N free identical beads on a driver (bead 0 or a flat wall).

    radius (m), density (kg/m^3), mu (Pa), alpha (Pa s), gravity (m/s^2).
    Without ``law``, the pair contact law is the paper's ``F = sqrt(R) (mu xi^1.5 + alpha
    dxi/dt sqrt(xi))`` and the wall contact carries an extra factor sqrt(2) (effective radius
    R instead of R/2); mu and alpha then also give the continuum scales. With ``law`` (any
    other contact law), mu and alpha give only those scales (Omega, b).
    """

    n_beads: int
    radius: float
    density: float
    mu: float
    alpha: float = 0.0
    gravity: float = 9.81
    clip_attractive: bool = False
    length_convention: str = "paper"
    law: ContactLaw | None = None

    @property
    def contact_law(self) -> ContactLaw:
        """The contact law: ``law``, or the paper's from mu and alpha."""
        if self.law is not None:
            return self.law
        pair, wall = math.sqrt(self.radius), math.sqrt(2.0 * self.radius)
        damped = self.alpha > 0.0
        return ContactLaw("hertz", pair * self.mu, wall * self.mu, 0.5 if damped else None,
                          pair * self.alpha, wall * self.alpha,
                          "viscoelastic" if damped else "none")  # fmt: skip

    def contact_coefficients(self, drive_kind: str) -> tuple[np.ndarray, np.ndarray]:
        """Elastic k_k and damping c_k coefficients of contacts k = 0..N-1 (the law's units).

        Contact k joins beads k and k+1; with a wall drive, contact 0 is the wall's.
        """
        law = self.contact_law
        k = np.full(self.n_beads, law.k_pair)
        d = np.full(self.n_beads, law.c_pair)
        if drive_kind == "wall":
            k[0], d[0] = law.k_wall, law.c_wall
        elif drive_kind != "bead":
            raise ValueError(f"unknown drive kind {drive_kind!r}")
        return k, d

    @property
    def mass(self) -> float:
        """Bead mass m (kg)."""
        return 4.0 / 3.0 * math.pi * self.radius**3 * self.density

    @property
    def length(self) -> float:
        """Column length L (m) under the column's length convention."""
        return column_length(self.n_beads, self.radius, self.length_convention)

    @property
    def kappa(self) -> float:
        """Continuum elastic constant (m^2/s^2)."""
        return kappa_from_mu(self.mu, self.density)

    @property
    def beta(self) -> float:
        """Continuum damping constant (m^2/s)."""
        return beta_from_alpha(self.alpha, self.density)

    @property
    def time_scale(self) -> float:
        """T (s), the continuum time scale; for a Hooke column L / c, c = 2R sqrt(k/m)."""
        if self.law is not None and self.law.elastic == "hooke":
            return self.length / (2.0 * self.radius * math.sqrt(self.law.k_pair / self.mass))
        return time_scale(self.length, self.kappa, self.gravity)

    @property
    def gamma_squared(self) -> float:
        """gamma^2 (m), the continuum length scale of the static compression."""
        return gamma_squared(self.length, self.kappa, self.gravity)

    @property
    def b(self) -> float:
        """Dimensionless damping b = beta / (kappa T)."""
        return self.beta / (self.kappa * self.time_scale)

    def contact_prefactors(self, drive_kind: str) -> np.ndarray:
        """Prefactor c_k (m^0.5) of contacts k = 0..N-1; contact k joins beads k and k+1.

        Pairs: sqrt(R). With a wall drive, contact 0 (wall to bead 1) is sqrt(2 R).
        """
        c = np.full(self.n_beads, math.sqrt(self.radius))
        if drive_kind == "wall":
            c[0] = math.sqrt(2.0 * self.radius)
        elif drive_kind != "bead":
            raise ValueError(f"unknown drive kind {drive_kind!r}")
        return c

    def rest_overlaps(self, drive_kind: str) -> np.ndarray:
        """Return the static overlaps xi_k (m): contact k carries the weight of beads k+1..N."""
        load = (self.n_beads - np.arange(self.n_beads)) * self.mass * self.gravity
        k, _ = self.contact_coefficients(drive_kind)
        if self.contact_law.elastic == "hooke":
            return load / k
        return (load / k) ** (2.0 / 3.0)

    def rest_heights(self, drive_kind: str) -> np.ndarray:
        """Rest heights z_k (m), k = 0..N, of the bead centres; z_0 = 0 is the driver.

        For a bead drive z_0 is the driven bead's centre, for a wall drive the wall plane.
        """
        xi = self.rest_overlaps(drive_kind)
        gaps = 2.0 * self.radius - xi
        if drive_kind == "wall":
            gaps[0] = self.radius - xi[0]
        return np.concatenate(([0.0], np.cumsum(gaps)))

    def rest_stiffness(self, drive_kind: str) -> tuple[np.ndarray, np.ndarray]:
        """Linearised contact stiffness s_k (N/m) and damping d_k (N s/m) at rest."""
        law = self.contact_law
        k, c = self.contact_coefficients(drive_kind)
        xi = self.rest_overlaps(drive_kind)
        root = np.sqrt(xi)
        s = 1.5 * k * root if law.elastic == "hertz" else k.copy()
        q = law.damping_exponent
        if q is None:
            return s, np.zeros_like(s)
        return s, c * (root if q == 0.5 else np.sqrt(root) if q == 0.25 else 1.0)


@dataclass(frozen=True)
class Drive:
    """Driver motion ``A0 r(t) cos(omega t + phase)``.

    kind "bead" or "wall"; amplitude A0 (m); omega (rad/s); phase (rad);
    ramp_periods: the amplitude factor r(t) rises smoothly from 0 to 1 over this many periods
    (0: no ramp, the paper's drive).
    """

    kind: str
    amplitude: float
    omega: float
    phase: float = 0.0
    ramp_periods: float = 0.0

    @property
    def period(self) -> float:
        """Drive period (s)."""
        return 2.0 * math.pi / self.omega

    def Gamma(self, gravity: float) -> float:
        """Peak drive acceleration over g, A0 omega^2 / g (inf without gravity)."""
        accel = self.amplitude * self.omega**2
        return accel / gravity if gravity > 0 else (math.inf if accel > 0 else 0.0)
