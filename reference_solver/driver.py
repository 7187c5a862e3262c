"""The driver's motion (wall or bottom bead) at each step, as each code moves it (numba).

``drive_at``: the drive z0 = A r(t) cos(omega t + phase), r the smooth ramp; ``driver_state``:
what the force at t_n takes under another code's motion (the motion codes below).
"""

from __future__ import annotations

import math

from numba import njit

from .config import NJIT

# How the driver (wall or bottom bead) enters the force at t_n, as other codes move it:
# EXACT: the drive's position and velocity at t_n; SECANT: the position at t_n, the velocity
# (u0(t_n) - u0(t_{n-1})) / dt, 0 at t_0 (LIGGGHTS' mesh moved by its secant velocity);
# EULER: the velocity at t_n, the position advanced by forward Euler from u0(0),
# u0_{n+1} = u0_n + dt v0(t_n) (Yade's HarmonicMotionEngine); AHEAD: position and velocity
# at t_{n+1} (KRATOS' rigid face, moved before the forces). Under EULER and AHEAD the drive
# reads the codes' clock, t_{n+1} = t_n + dt in doubles (Yade's scene time, KRATOS' time),
# which drifts from n dt by about n eps t: over 10^7 steps a phase of 1e-8 rad.
EXACT, SECANT, EULER, AHEAD = 0, 1, 2, 3


@njit(**NJIT)
def drive_at(t, amplitude, omega, phase, t_ramp):
    """Driver displacement (m), velocity (m/s) and cos, sin of the drive phase at time t (s).

    A smooth ramp r(t) = s^3 (10 - 15 s + 6 s^2), s = t / t_ramp, multiplies the amplitude
    while t < t_ramp.
    """
    theta = omega * t + phase
    c = math.cos(theta)
    s = math.sin(theta)
    if t < t_ramp:
        x = t / t_ramp
        r = x * x * x * (10.0 + x * (6.0 * x - 15.0))
        dr = 30.0 * x * x * (1.0 - x) * (1.0 - x) / t_ramp
        return amplitude * r * c, amplitude * (dr * c - r * omega * s), c, s
    return amplitude * c, -amplitude * omega * s, c, s


@njit(**NJIT)
def driver_state(motion, n, h, amplitude, omega, phase, t_ramp, driver):
    """Return the driver's displacement (m) and velocity (m/s) in the force at t_n, cos, sin.

    Under the driver motion code (not EXACT); cos and sin are the drive phase's at t_n = n h,
    where the response is measured. driver[0] carries the Euler-advanced position from step
    to step, driver[1] the accumulated clock (s) of EULER and AHEAD.
    """
    t = n * h
    u0, v0, c, s = drive_at(t, amplitude, omega, phase, t_ramp)
    if motion == SECANT:
        if n == 0:
            v0 = 0.0
        else:
            before, _, _, _ = drive_at(t - h, amplitude, omega, phase, t_ramp)
            v0 = (u0 - before) / h
        return u0, v0, c, s
    if n == 0:
        driver[1] = 0.0
    clock = driver[1]
    driver[1] = clock + h
    if motion == EULER:
        _, v0, _, _ = drive_at(clock, amplitude, omega, phase, t_ramp)
        if n == 0:
            driver[0] = u0
        u0 = driver[0]
        driver[0] = u0 + h * v0
    else:  # AHEAD
        u0, v0, _, _ = drive_at(driver[1], amplitude, omega, phase, t_ramp)
    return u0, v0, c, s
