"""Single collisions (Chung & Ooi 2011, tests 1 and 2) on the native kernels, and analytics.

A bead hits the still wall, or two free beads meet head on, without gravity.
``collide`` measures the restitution coefficient (speed out over speed in), the contact
time, the largest overlap and the largest force of one impact at speed v (m/s), with the
column's contact law. The references: elastic Hertz in closed form, the linear
spring-dashpot exactly (clipped or not), viscoelastic Hertz by the Mueller-Poeschel Pade
form of the clipped restitution.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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


def collide(column: Column, setup: str, speed: float, workdir=None,
            steps_per_contact: int = 400) -> Impact:  # fmt: skip
    """Run one impact at speed (m/s) on the native kernels; column: 1 bead (wall) or 2.

    workdir is not used (the engines' impact functions share one signature).
    """
    if column.gravity != 0.0:
        raise ValueError("collisions are measured without gravity")
    k, c, m_eff, _ = effective(column, setup)
    dt = elastic_contact_time(column, setup, speed) / steps_per_contact
    kind = "wall" if setup == "wall" else "bead"
    state = ColumnState(column, Drive(kind, 0.0, 1.0), dt)
    if setup == "wall":
        state.u[1], state.v[1] = 0.0, -speed  # touching the wall, moving into it
        contact = 0
    else:  # the driven bead far below: bead 1 and 2 touch and close at the speed
        state.u[1:] = 2.0 * column.radius
        state.v[1], state.v[2] = 0.5 * speed, -0.5 * speed
        contact = 1
    state.v_limit = 10.0 * speed
    p = column.contact_law.exponent
    overlaps, forces, v_half = [0.0], [0.0], []
    opened = None
    for n in range(20 * steps_per_contact):
        status, _ = state.advance(1)
        if status != kernels.OK:
            raise RuntimeError(f"the impact failed (kernel status {status})")
        xi = state.xi_rest[contact] + (state.u[contact] - state.u[contact + 1])
        rate = state.v[contact] - state.v[contact + 1]  # the half-step speed the force takes
        xp = max(xi, 0.0)
        q = column.contact_law.damping_exponent
        force = k * xp**p + (c * xp**q * rate if q is not None else 0.0)
        if column.clip_attractive:
            force = max(force, 0.0)
        overlaps.append(xi)
        forces.append(force if xi > 0.0 else 0.0)
        v_half.append(state.v[contact] - state.v[contact + 1])
        if xi <= 0.0:
            opened = n + 1
            break
    if opened is None:
        raise RuntimeError("the beads did not separate within 20 contact times")
    # the contact opened between steps opened-1 and opened: interpolate its time
    x0, x1 = overlaps[-2], overlaps[-1]
    t_open = (opened - 1 + x0 / (x0 - x1)) * dt
    return Impact(restitution=-v_half[-1] / speed, contact_time=t_open,
                  max_overlap=float(max(overlaps)), max_force=float(max(forces)),
                  steps=opened)  # fmt: skip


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
