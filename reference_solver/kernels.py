"""numba kernels of the column: one velocity-Verlet sweep per step, in LAMMPS' order.

State: displacements ``u[j]`` (m) from the rest state and half-step velocities ``v[j]``
(m/s) of beads j = 1..N; the driver's displacement u0 and velocity v0 are arguments.
Forces are per unit mass. Contact k joins beads k and k+1 with
overlap ``xi_k = xi_rest_k + u_k - u_{k+1}``.

One sweep at step n (time t_n) does, bead by bead from the bottom: the contact force from
``u^n`` and the half-step velocity, the second half kick of step n, the first half kick of
step n+1 and the drift to ``u^{n+1}``. This is LAMMPS' ``fix nve`` sequence (half kick, drift,
force, half kick) with the force loop fused into the integration loop, so each bead is read
and written once per step.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit, types
from numba.extending import overload

from .config import NJIT
from .driver import EXACT, drive_at, driver_state
from .response import accumulate, window_start

OK, NON_FINITE, OVERLAP, RUNAWAY = 0, 1, 2, 3
# Law codes: the elastic law, and the damping force's factor xi^q (q = 1/2, 1/4, 0).
HERTZ, HOOKE = 0, 1
UNDAMPED, SQRT, QUARTER, DASHPOT = 0, 1, 2, 3
DAMPING_CODES = {None: UNDAMPED, 0.5: SQRT, 0.25: QUARTER, 0.0: DASHPOT}
# Rows of the per-contact rest table (``rest_table``): the rest overlap xi_rest (m), its
# square root, the least force increment (minus the rest force when clipped, else -inf;
# m/s^2), 1 / xi_rest, 1 / (2 sqrt(xi_rest)), per mass k sqrt(xi_rest) and d xi_rest^q, and
# NEAR xi_rest, the largest overlap change (m) of a contact near rest (-1: never, without load);
# the inverses are 0 without load.
XI, ROOT, FLOOR, INV, HALF_INV, KROOT, DDAMP, LIMIT = range(8)
# A Hertz contact is near rest while |xi / xi_rest - 1| <= NEAR: there the sweeps take
# sqrt(1 + e) from its Taylor series, (sqrt(1 + e) - 1) / e = sum_n C(1/2, n + 1) e^n, whose
# five terms (exact binary fractions) leave a remainder below 2^-54 of it at |e| = 2^-10.
NEAR = 1.0 / 1024.0
# How a sweep computes the forces: the closed form, or (every contact near rest) the series,
# with the floor of a clipped law or without, or the closed form with predicted velocities.
CLOSED, NEAR_CLIPPED, NEAR_FREE, PREDICTED = 0, 1, 2, 3
SERIES = (1 / 2, -1 / 8, 1 / 16, -5 / 128, 7 / 256)  # fmt: skip


def law_code(elastic: str, damping_exponent: float | None) -> int:
    """Return the kernels' code of a contact law (elastic "hertz" or "hooke", exponent q)."""
    return (HERTZ if elastic == "hertz" else HOOKE) * 4 + DAMPING_CODES[damping_exponent]


@njit(**NJIT)
def viscoelastic_force(xi, xidot, k, d, floor):
    """Return the contact law: sqrt(xi) (k xi + d dxi/dt) per mass (m/s^2), at least floor.

    floor is 0 for a clipped law, -inf for one that is not. The sweeps compute it as rest force
    plus increment.
    """
    xp = xi if xi > 0.0 else 0.0
    f = math.sqrt(xp) * (k * xp + d * xidot)
    return f if f > floor else floor


@njit(**NJIT)
def elastic_increment(xi, dxi, xi_rest, root_rest, half_inv_root, k):
    """K (xi^1.5 - xi_rest^1.5) per mass (m/s^2): the Hertz force minus its rest value.

    Computed from the overlap change dxi = xi - xi_rest as dxi sqrt(xi) + xi_rest dr, with
    dr = sqrt(xi) - sqrt(xi_rest) from (sqrt(xi_rest) + dr)^2 = xi: dr = (dxi - dr^2) /
    (2 sqrt(xi_rest)) evaluated at the rounded difference of the roots. A change many orders
    below the rest overlap keeps its digits, without a division (half_inv_root is
    1 / (2 sqrt(xi_rest)), 0 for a contact without load); -k xi_rest^1.5 when it is open.
    """
    xp = xi if xi > 0.0 else 0.0
    change = dxi if xi > 0.0 else -xi_rest
    root = math.sqrt(xp)
    dr = root - root_rest
    dr = (change - dr * dr) * half_inv_root
    return k * (change * root + xi_rest * dr)


@njit(**NJIT, inline="always")
def _root_series(e):
    """(sqrt(1 + e) - 1) / e for |e| <= NEAR to the last bit: its Taylor series, Horner."""
    p = SERIES[-1]
    for i in range(len(SERIES) - 2, -1, -1):
        p = p * e + SERIES[i]
    return p


@njit(**NJIT)
def _kick_drift(u, v, j, a, kick, h):
    """Advance bead j at acceleration a: two half kicks and the drift; returns u_j^{n+1}.

    The previous step's second half kick, this step's first half kick (two additions, as
    LAMMPS does) and the drift.
    """
    w = v[j] + kick * a
    w = w + 0.5 * h * a
    v[j] = w
    moved = u[j] + h * w
    u[j] = moved
    return moved


@njit(**NJIT, inline="always")
def _hooke_increment(xi, dxi, xi_rest, k):
    """Return k (xi - xi_rest) per mass (m/s^2): the Hooke force minus its rest value.

    -k xi_rest when the contact is open.
    """
    return k * (dxi if xi > 0.0 else -xi_rest)


@njit(**NJIT, inline="always")
def _contact(xi, dxi, xi_rest, root_rest, half_inv_root, floor, k, d, dv, elastic, damping):
    """Return the force increment of one contact (m/s^2) under the law (elastic, damping).

    The closed form, for any overlap; dv is the approach speed dxi/dt (m/s). Literal law codes
    at the call sites let the compiler keep only the arithmetic of that law: no square root in
    a Hooke law without one, no damping arithmetic without damping, no fourth root but where
    q = 1/4.
    """
    if elastic == HERTZ:
        f = elastic_increment(xi, dxi, xi_rest, root_rest, half_inv_root, k)
    else:
        f = _hooke_increment(xi, dxi, xi_rest, k)
    if damping == UNDAMPED:
        return f  # an elastic increment is never below minus the rest force
    if damping == DASHPOT:
        f = f + d * (1.0 if xi > 0.0 else 0.0) * dv
    else:
        root = math.sqrt(xi if xi > 0.0 else 0.0)
        if damping == QUARTER:
            root = math.sqrt(root)
        f = f + d * root * dv
    return f if f > floor else floor


@njit(**NJIT, inline="always")
def _near(e, dxi, kroot, ddamp, floor, dv, damping, series):
    """Return the Hertz force increment of a contact near rest (m/s^2), |e| <= NEAR.

    e = dxi / xi_rest. With p = (sqrt(1 + e) - 1) / e from its series and s = 1 + e p =
    sqrt(1 + e): k (xi^1.5 - xi_rest^1.5) = k sqrt(xi_rest) dxi (p + s), and the damping
    factor xi^q = xi_rest^q s (q = 1/2), xi_rest^q sqrt(s) (q = 1/4, the series again): no
    square root, no division. series: NEAR_CLIPPED or NEAR_FREE (no floor: not clipped).
    """
    p = _root_series(e)
    s = 1.0 + e * p
    elastic = kroot * dxi
    if damping == UNDAMPED:
        return elastic * (p + s)
    if damping == SQRT:
        f = s * (elastic + ddamp * dv) + elastic * p
    elif damping == QUARTER:
        w = s - 1.0
        f = elastic * (p + s) + ddamp * (1.0 + w * _root_series(w)) * dv
    else:
        f = elastic * (p + s) + ddamp * dv
    if series == NEAR_FREE:
        return f
    return f if f > floor else floor


@njit(**NJIT, inline="always")
def _far(below, above, limit):
    """Whether a contact is far from rest at u below, above: |dxi| > limit = NEAR xi_rest."""
    return abs(below - above) > limit


@njit(**NJIT)
def _sweep(u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, elastic, damping, series):
    """Advance every bead one step under the law (elastic, damping).

    rest: the per-contact rest table (``rest_table``); rest[FLOOR, k] is the least force
    increment of contact k: minus its rest force when attractive forces are clipped (total
    force >= 0), -inf otherwise. k0, k, d0, d: stiffness and damping prefactors per mass of
    contact 0 and of the others. Forces are increments over the rest state, whose contact
    forces balance gravity exactly, so neither the rest forces nor gravity appear. kick is
    the second half kick of the previous step (0 at the very first step); u0, v0: the
    driver's displacement (m) and velocity (m/s).

    series (a literal at the call sites): CLOSED, every contact takes the closed form;
    PREDICTED, the closed form with the velocities in the damping predicted to t_n,
    v^{n-1/2} + dt/2 a^{n-1} (a_prev: the accelerations of the last sweep, m/s^2), which makes
    the damped scheme second order; else every contact 1..N-1 is near rest at t_n and takes
    ``_near``. Returns the top contact's overlap at t_n (m) and whether any of contacts
    1..N-1 is far from rest at t_{n+1} (the next sweep takes the series when none is; always
    False for PREDICTED, which checks nothing).
    """
    literally(elastic)  # compiled once per law and mode, each on its own (cached)
    literally(damping)
    literally(series)
    n = u.size - 1
    xi_top = rest[XI, n - 1] + ((u[n - 1] if n > 1 else u0) - u[n])
    dxi = u0 - u[1]
    hh = 0.5 * h
    dv = v0 - v[1]
    if series == PREDICTED:
        dv = dv - hh * a_prev[1]
    f_below = _contact(rest[XI, 0] + dxi, dxi, rest[XI, 0], rest[ROOT, 0], rest[HALF_INV, 0],
                       rest[FLOOR, 0], k0, d0, dv, elastic, damping)  # fmt: skip
    far = False
    moved = math.nan  # u^{n+1} of the bead below: none below bead 1 (NaN counts as near)
    for j in range(1, n):
        dxi = u[j] - u[j + 1]
        dv = v[j] - v[j + 1]
        if series == PREDICTED:
            dv = dv + hh * (a_prev[j] - a_prev[j + 1])
        if series == NEAR_CLIPPED or series == NEAR_FREE:
            f = _near(dxi * rest[INV, j], dxi, rest[KROOT, j], rest[DDAMP, j], rest[FLOOR, j],
                      dv, damping, series)  # fmt: skip
        else:
            f = _contact(rest[XI, j] + dxi, dxi, rest[XI, j], rest[ROOT, j], rest[HALF_INV, j],
                         rest[FLOOR, j], k, d, dv, elastic, damping)  # fmt: skip
        a = f_below - f
        if series == PREDICTED:
            a_prev[j] = a
        now = _kick_drift(u, v, j, a, kick, h)
        if series != PREDICTED:  # (a predicted sweep takes no series: nothing to check)
            far |= _far(moved, now, rest[LIMIT, j - 1])  # contact j-1 at t_{n+1}
        f_below, moved = f, now
    if series == PREDICTED:
        a_prev[n] = f_below
    now = _kick_drift(u, v, n, f_below, kick, h)
    if series != PREDICTED:
        far |= _far(moved, now, rest[LIMIT, n - 1])
    return xi_top, far


@njit(**NJIT)
def far_contacts(u, rest):
    """Return how many of contacts 1..N-1 are far from rest (|dxi / xi_rest| > NEAR)."""
    far = 0
    for j in range(1, u.size - 1):
        far += _far(u[j], u[j + 1], rest[LIMIT, j])
    return far


def _sweep_law(law, u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, series):
    """Sweep under a law code (ELASTIC * 4 + DAMPING, a literal) in mode series (numba only).

    Typed per law (``_sweep_law_typed``): a kernel compiles the sweeps of its law alone, in
    the modes ``_modes`` gives it.
    """
    raise NotImplementedError("numba only")


def _modes(elastic: int, damping: int) -> tuple[int, int, int, int]:
    """Return the mode a law's sweep runs for each asked one (CLOSED .. PREDICTED).

    Hooke has no series (no square root to spare); without damping there is nothing to
    predict and no floor to the series.
    """
    near_clipped = NEAR_FREE if damping == UNDAMPED else NEAR_CLIPPED
    if elastic == HOOKE:
        near_clipped = near_free = CLOSED
    else:
        near_free = NEAR_FREE
    predicted = CLOSED if damping == UNDAMPED else PREDICTED
    return CLOSED, near_clipped, near_free, predicted


@overload(_sweep_law, inline="always", jit_options={"fastmath": NJIT["fastmath"]})
def _sweep_law_typed(law, u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, series):
    if not isinstance(law, types.IntegerLiteral):
        return None
    elastic, damping = divmod(law.literal_value, 4)
    closed, near_clipped, near_free, predicted = _modes(elastic, damping)  # constants here

    def sweep(law, u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, series):
        if series == NEAR_CLIPPED:
            return _sweep(u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, elastic, damping,
                          near_clipped)  # fmt: skip
        if series == NEAR_FREE:
            return _sweep(u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, elastic, damping,
                          near_free)  # fmt: skip
        if series == PREDICTED:
            return _sweep(u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, elastic, damping,
                          predicted)  # fmt: skip
        return _sweep(u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, elastic, damping,
                      closed)  # fmt: skip

    return sweep


def rest_table(xi_rest, k0, k, d0, d, elastic, damping_exponent, clip):
    """Return the rest table (rows XI .. DDAMP, one column per contact) of a column.

    xi_rest: rest overlaps (m); k0, k, d0, d: stiffness and damping prefactors per mass of
    contact 0 and of the others; clip: attractive forces clipped.
    """
    n = xi_rest.size
    rest = np.zeros((8, n))
    rest[XI] = xi_rest
    rest[ROOT] = np.sqrt(xi_rest)
    loaded = xi_rest > 0.0
    rest[INV] = np.divide(1.0, xi_rest, out=np.zeros(n), where=loaded)
    rest[HALF_INV] = np.divide(0.5, rest[ROOT], out=np.zeros(n), where=loaded)
    stiffness = np.r_[k0, np.full(n - 1, k)]
    rest[KROOT] = stiffness * rest[ROOT]
    rest[LIMIT] = np.where(loaded, NEAR * xi_rest, -1.0)  # without load: never near
    rest[DDAMP] = np.r_[d0, np.full(n - 1, d)] * xi_rest ** (damping_exponent or 0.0)
    force = stiffness * xi_rest
    if elastic == "hertz":
        force = force * rest[ROOT]
    rest[FLOOR] = -force if clip else -math.inf
    return rest


@njit(**NJIT)
def health(u, v, xi_rest, u0, xi_limit, v_limit):
    """Status of the state: OK, NON_FINITE, OVERLAP (an overlap beyond xi_limit) or RUNAWAY.

    A branch-free screen (it vectorises; its comparisons fail for NaN) says whether all is
    well; only a state that fails it is diagnosed, bead by bead.
    """
    n = u.size - 1
    bad = not (xi_rest[0] + (u0 - u[1]) <= xi_limit)
    for j in range(1, n):
        bad |= not (xi_rest[j] + (u[j] - u[j + 1]) <= xi_limit)
        bad |= not (abs(v[j]) <= v_limit)
    bad |= not (abs(v[n]) <= v_limit)
    bad |= not (abs(u[n]) < math.inf)
    if not bad:
        return OK
    for j in range(1, n + 1):
        if not (math.isfinite(u[j]) and math.isfinite(v[j])):
            return NON_FINITE
    return OVERLAP if np.abs(v[1:]).max() <= v_limit else RUNAWAY


def _advance_of(law: int):
    """Return the step loop of one law code as a kernel of its own (cached per law).

    The law code is a constant of the kernel: it compiles the sweeps of its law alone.
    """

    @njit(**NJIT)
    def advance_law(
        u, v, a_prev, rest, k0, k, d0, d, h,
        n_begin, n_end, first, motion, predict, driver,
        amplitude, omega, phase, t_ramp,
        measure_response, n_win0, n_win1, hann, acc, win,
        measure_separation, n_sep0, separation,
        trajectory, check_every, xi_limit, v_limit,
    ):  # fmt: skip
        """Run sweeps n_begin..n_end-1; return (status, step reached).

        Samples the top bead at t_n before the sweep moves it: the response over steps
        n_win0..n_win1, the first time the top contact is open at or after step n_sep0
        (``separation[0]``, left as is when already set), and z(t_n) into trajectory[n] when
        trajectory is not empty. acc and win carry the response over calls. rest: the rest table
        (``rest_table``). A sweep takes the near-rest series when no contact is far at t_n;
        predict: every sweep predicts the velocities in the damping (a_prev, ``_sweep``).
        """
        top = u.size - 1
        n_win = n_win1 - n_win0
        # the mode of a sweep with no contact far from rest (a predicting scheme's always)
        near = NEAR_CLIPPED if rest[FLOOR, 0] > -math.inf else NEAR_FREE
        if predict:
            near = PREDICTED
        far = not predict and far_contacts(u, rest) > 0
        for n in range(n_begin, n_end):
            t = n * h
            if motion == EXACT:
                u0, v0, c, s = drive_at(t, amplitude, omega, phase, t_ramp)
            else:
                u0, v0, c, s = driver_state(motion, n, h, amplitude, omega, phase, t_ramp, driver)
            z = u[top]
            if trajectory.size > 0:
                trajectory[n] = z
            if measure_response and n >= n_win0 and n <= n_win1:
                if hann and n == n_win0:
                    window_start(win, 0, n_win)
                accumulate(acc, win, n - n_win0, n_win, hann, z, c, s)
            kick = 0.0 if (first and n == n_begin) else 0.5 * h
            series = CLOSED if far else near
            xi_top, far = _sweep_law(law, u, v, a_prev, rest, k0, k, d0, d, h, kick, u0, v0, series)
            if measure_separation and n >= n_sep0 and xi_top <= 0.0 and separation[0] < 0.0:
                separation[0] = t
            if (n + 1) % check_every == 0:
                status = health(u, v, rest[XI], u0, xi_limit, v_limit)
                if status != OK:
                    return status, n
        return health(u, v, rest[XI], u0, xi_limit, v_limit), n_end

    return advance_law


# one kernel per law code: a law's first run compiles its sweeps alone, and a call from
# Python dispatches on ordinary types (a literal argument would be resolved at every call)
ADVANCE = {(e * 4 + q): _advance_of(e * 4 + q) for e in (HERTZ, HOOKE) for q in range(4)}


def advance(u, v, a_prev, rest, k0, k, d0, d, law, h, *run):
    """Run the sweeps n_begin..n_end-1 in the kernel of the law code (``_advance_of``)."""
    return ADVANCE[law](u, v, a_prev, rest, k0, k, d0, d, h, *run)
