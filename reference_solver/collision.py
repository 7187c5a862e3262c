"""Single collisions (Chung & Ooi 2011, tests 1 and 2) on the native kernels, and analytics.

A bead hits the still wall, or two free beads meet head on, without gravity.
``collide`` measures the restitution coefficient (speed out over speed in), the contact
time, the largest overlap and the largest force of one impact at speed v (m/s), with the
column's contact law; ``law_restitution``, the e the law gives, apart from the scheme
(impacts at shrinking steps, extrapolated to dt = 0). The references: elastic Hertz in
closed form, the linear spring-dashpot exactly (clipped or not), Hertz with the damping
xi^(1/4) (restitution, Tsuji) by its linear equivalent, viscoelastic Hertz by the
Mueller-Poeschel Pade form of the clipped restitution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from . import kernels
from .params import Column, Drive
from .solver import ColumnState, impact_time

SETUPS = ("wall", "pair")  # bead on the wall (R* = R, m* = m), two beads (R* = R/2, m* = m/2)


@dataclass(frozen=True)
class Impact:
    """What one impact gave: restitution e, contact time (s), largest overlap (m), force (N)."""

    restitution: float
    contact_time: float
    max_overlap: float
    max_force: float
    steps: int


def effective(column: Column, setup: str) -> tuple[float, float, float, float]:
    """Return (k, c, m*, R*) of the contact of a setup under the column's law."""
    law = column.contact_law
    m, r = column.mass, column.radius
    if setup == "wall":
        return law.k_wall, law.c_wall, m, r
    return law.k_pair, law.c_pair, 0.5 * m, 0.5 * r


def elastic_contact_time(column: Column, setup: str, speed: float) -> float:
    """Return the undamped contact time (s) of the setup's contact at speed (m/s)."""
    k, _, m_eff, _ = effective(column, setup)
    return impact_time(column.contact_law.elastic, k, m_eff, speed)


def collide(column: Column, setup: str, speed: float, steps_per_contact: float = 400) -> Impact:
    """Run one impact at speed (m/s) on the native kernels; column: 1 bead (wall) or 2.

    The step is the undamped contact time over steps_per_contact (a float: the collision
    study's refinement places the contact's end within a step, ``law_restitution``).
    """
    return _impact(column, setup, speed, steps_per_contact)[0]


def _impact(column: Column, setup: str, speed: float, steps_per_contact: float):
    """Run one impact; return it and the time (s) of its last change of force law.

    That event is where the contact opens (xi = 0), or, clipped and damped, where the force
    first reaches zero (the free flight after it has no force). The kernels run in chunks of
    a quarter contact time recording the top bead each step (two beads: bead 1 from the
    conserved u_1 + u_2); the impact is measured at the steps as LAMMPS' is: overlap xi_n at
    t_n, the force at xi_n with the half-step rate (xi_n - xi_{n-1}) / dt, e from the speed
    after the contact opened (no force acts after it).
    """
    if column.gravity != 0.0:
        raise ValueError("collisions are measured without gravity")
    law = column.contact_law
    k, c, m_eff, _ = effective(column, setup)
    t_elastic = elastic_contact_time(column, setup, speed)
    dt = t_elastic / steps_per_contact
    kind = "wall" if setup == "wall" else "bead"
    state = ColumnState(column, Drive(kind, 0.0, 1.0), dt)
    if setup == "wall":
        state.u[1], state.v[1] = 0.0, -speed  # touching the wall, moving into it
        contact = 0
    else:  # bead 1 and 2 touch and close at the speed, the driven bead below out of reach
        # (bead 1 moves less than speed t_elastic / 2 before the run ends): the smaller the
        # offset, the smaller the rounding of the overlap u_1 - u_2
        state.u[1:] = min(2.0 * column.radius, 4.0 * speed * t_elastic)
        state.v[1], state.v[2] = 0.5 * speed, -0.5 * speed
        contact = 1
    state.v_limit = 10.0 * speed
    limit = math.ceil(20 * steps_per_contact)
    chunk = max(1, math.ceil(steps_per_contact / 4))
    z = np.empty(limit + 1)  # the top bead at t_n
    opened, n = None, 0
    while opened is None and n < limit:
        status, _ = state.advance(min(chunk, limit - n), trajectory=z)
        if status != kernels.OK:
            raise RuntimeError(f"the impact failed (kernel status {status})")
        n = state.step
        z[n] = state.u[-1]
        if setup == "wall":
            xi = state.xi_rest[0] + state.u[0] - z[: n + 1]
        else:  # u_1 = (u_1 + u_2) - u_2
            xi = state.xi_rest[1] + state.u[1] + state.u[2] - 2.0 * z[: n + 1]
        shut = np.flatnonzero(xi[1:] <= 0.0)
        opened = int(shut[0]) + 1 if shut.size else None
    if opened is None:
        raise RuntimeError("the beads did not separate within 20 contact times")
    xi = xi[: opened + 1]
    rate = np.diff(xi) / dt  # the half-step rate the force at xi[1:] takes
    xp = np.maximum(xi[1:], 0.0)
    q = law.damping_exponent
    force = k * xp**law.exponent + (c * xp**q * rate if q is not None else 0.0)
    x0, x1 = xi[-2], xi[-1]
    t_open = (opened - 1 + x0 / (x0 - x1)) * dt  # the contact opened between two steps
    t_event = t_open
    if column.clip_attractive and q is not None and (force <= 0.0).any():
        j = int(np.flatnonzero(force <= 0.0)[0])  # force[j] is at step j + 1
        f0, f1 = (force[j - 1], force[j]) if j > 0 else (0.0, force[0])
        t_event = (j + f0 / (f0 - f1)) * dt
    if column.clip_attractive:
        force = np.maximum(force, 0.0)
    closing = state.v[contact] - state.v[contact + 1]
    largest = float(np.where(xi[1:] > 0.0, force, 0.0).max())
    impact = Impact(restitution=-closing / speed, contact_time=t_open,
                    max_overlap=float(xi.max()), max_force=largest, steps=opened)  # fmt: skip
    return impact, t_event


@dataclass(frozen=True)
class Converged:
    """The restitution e a contact law gives, converged in the step (``law_restitution``).

    value and error (its estimate); order: the order observed on the last three levels (a
    diagnostic: it is not the error's leading power, see ``error_exponents``); steps: the
    steps per undamped contact time of the levels (floats: each level's step is set so that
    the contact's end falls mid-step); values: e at each; exponents: the powers of dt the
    extrapolation removes.
    """

    value: float
    error: float
    order: float
    steps: tuple[float, ...]
    values: tuple[float, ...]
    exponents: tuple[float, ...]


def error_exponents(law, terms: int) -> tuple[float, ...]:
    """Return the first ``terms`` powers of dt in the error of an impact's e under a law.

    The integers: the damping takes the half-step velocity (first order) in a second-order
    scheme. j + q and j + p (j = 1, 2, ...): the force's fractional powers xi^q (damping)
    and xi^p (Hertz) where the contact begins and ends, xi linear in t there (the step
    rule's error at a t^a endpoint has the powers j + a). Restitution Hertz (q = 1/4) has
    dt and dt^1.25 with opposite signs, so the order observed between 400 and 6400 steps
    (about 1.4) is neither, and Richardson with it stops at about 1e-7.
    """
    q = law.damping_exponent
    powers = {float(j) for j in range(1, terms + 2)}
    powers |= {j + law.exponent for j in range(1, terms + 1)}
    if q is not None:
        powers |= {j + q for j in range(1, terms + 1)}
    return tuple(sorted(x for x in powers if x > 0.0))[:terms]


def observed_order(h, values) -> float:
    """Return the order p observed on the last three (step, value) pairs (nan if none).

    p solves (e1 - e2) / (e2 - e3) = (h1^p - h2^p) / (h2^p - h3^p), h1 > h2 > h3 not
    necessarily halving; nan without a monotone approach or for p outside 0.1..12.
    """
    (h1, h2, h3), (e1, e2, e3) = h[-3:], values[-3:]
    if e2 == e3 or (e1 - e2) / (e2 - e3) <= 0.0:
        return math.nan
    ratio = (e1 - e2) / (e2 - e3)

    def gap(p):
        return (h1**p - h2**p) / (h2**p - h3**p) - ratio

    if gap(0.1) * gap(12.0) > 0.0:
        return math.nan
    return float(brentq(gap, 0.1, 12.0, xtol=1e-12))


def extrapolate(h, values, exponents) -> float:
    """Return e(0) from the last len(exponents) + 1 levels: e(h) = e(0) + sum_k a_k h^g_k.

    Richardson extrapolation with given powers g_k, solved exactly on those levels.
    """
    n = len(exponents) + 1
    x = np.asarray(h[-n:], dtype=float) / h[-1]
    matrix = np.column_stack([np.ones(n)] + [x**g for g in exponents])
    return float(np.linalg.solve(matrix, np.asarray(values[-n:], dtype=float))[0])


def law_restitution(column: Column, setup: str, speed: float,
                    levels=(400, 800, 1600, 3200, 6400, 12800, 25600), terms: int = 4,
                    phase: float = 0.5) -> Converged:  # fmt: skip
    """Return the restitution e the contact law gives, converged in the step (native runs).

    At each level (steps per undamped contact time) the step is set so that the impact's last
    change of force law (``_impact``: the opening, or the clipped force's zero) falls at
    ``phase`` of a step: two runs, the second with the event time of the first. Without it
    e(dt) carries a term of the event's place in its step, O(dt) and erratic. The value is
    ``extrapolate`` with the law's first ``terms`` powers (``error_exponents``) on the last
    terms + 1 levels; its error estimate, the change from the same on the terms + 1 levels
    before (one level back): at least terms + 2 levels.
    """
    if len(levels) < terms + 2:
        raise ValueError(f"{terms} terms take at least {terms + 2} levels")
    t_elastic = elastic_contact_time(column, setup, speed)
    t_event = _impact(column, setup, speed, levels[0])[1]
    steps, values = [], []
    for n in levels:
        dt = t_elastic / n
        for _ in range(2):
            dt = t_event / (math.floor(t_event / dt) + phase)
            impact, t_event = _impact(column, setup, speed, t_elastic / dt)
        steps.append(t_elastic / dt)
        values.append(impact.restitution)
    h = [1.0 / n for n in steps]
    exponents = error_exponents(column.contact_law, terms)
    value = extrapolate(h, values, exponents)
    before = extrapolate(h[:-1], values[:-1], exponents)
    return Converged(value, abs(value - before), observed_order(h, values), tuple(steps),
                     tuple(values), exponents)  # fmt: skip


def hertz_elastic(k: float, m_eff: float, speed: float) -> Impact:
    """Return the closed form of an elastic Hertz impact: e = 1, t_c, largest overlap, force."""
    overlap = (5.0 * m_eff * speed * speed / (4.0 * k)) ** 0.4
    t_c = impact_time("hertz", k, m_eff, speed)
    return Impact(1.0, t_c, overlap, k * overlap**1.5, 0)


def spring_dashpot(k: float, c: float, m_eff: float, speed: float, clipped: bool) -> Impact:
    """Return the exact impact of a linear spring k (N/m) with a dashpot c (N s/m).

    xi(t) = (v / wd) exp(-zeta w0 t) sin(wd t); unclipped, the contact ends at xi = 0
    (t = pi / wd), clipped where the force k xi + c dxi/dt first reaches zero.
    """
    w0 = math.sqrt(k / m_eff)
    zeta = c / (2.0 * math.sqrt(m_eff * k))
    wd = w0 * math.sqrt(1.0 - zeta * zeta)
    s = zeta * w0

    def xi(t):
        return speed / wd * math.exp(-s * t) * math.sin(wd * t)

    def rate(t):
        return speed * math.exp(-s * t) * (math.cos(wd * t) - s / wd * math.sin(wd * t))

    t_end = math.pi / wd
    contact = t_end
    if clipped and c > 0.0:  # k sin + c (wd cos - s sin) = 0 in (pi/2, pi) / wd
        t_end = (math.pi - math.atan2(c * wd, k - c * s)) / wd
        contact = t_end + xi(t_end) / -rate(t_end)  # then free flight until xi = 0
    t_peak = math.atan2(wd, s) / wd  # dxi/dt = 0
    ts = np.linspace(0.0, t_end, 4001)
    force = max(k * xi(t) + c * rate(t) for t in ts)
    return Impact(-rate(t_end) / speed, contact, xi(t_peak), float(force), 0)


def quarter_hertz_restitution(k: float, c: float, m_eff: float, clipped: bool) -> float:
    """Return e of Hertz with the damping c xi^(1/4) dxi/dt (restitution, Tsuji), exactly.

    With y = xi^(5/4) and the time d tau = xi^(1/4) dt, m xi'' = -k xi^1.5 - c xi^(1/4) xi'
    becomes the linear m y'' = -(5 k / 4) y - c y': zeta = c / sqrt(5 m k), any speed. The
    exit speeds are in the same ratio (dy/dtau = 5/4 dxi/dt) and the forces have the same
    sign, so clipped or not e is the spring-dashpot's (``spring_dashpot``).
    """
    return spring_dashpot(1.25 * k, c, m_eff, 1.0, clipped).restitution


def beta_star(k: float, c: float, m_eff: float, speed: float) -> float:
    """Return the viscoelastic Hertz impact's dimensionless damping (c/k)(k/m*)^(2/5) v^(1/5)."""
    return c / k * (k / m_eff) ** 0.4 * speed**0.2


def pade_restitution(beta_star: float) -> float:
    """Return the Mueller & Poeschel (2011) Pade form of the clipped viscoelastic Hertz e."""
    s = math.sqrt(beta_star)
    num = 1.0 + 1.07232 * s + 0.574198 * s**2 + 0.141552 * s**3
    den = (1.0 + 1.07232 * s + 1.72765 * s**2 + 1.37842 * s**3 + 1.19449 * s**4
           + 0.467273 * s**5 + 0.235585 * s**6)  # fmt: skip
    return num / den
