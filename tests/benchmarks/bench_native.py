"""Cost of the native solver in ns per bead-step over N, undamped, damped and damped+clipped.

Response-only runs (the top bead's response accumulated every step; no separation detection,
no trajectory) of the paper's scene (kappa = 2000 m^2/s^2, L = 50 m, Omega = 1, A0 = 0.1 mm)
scaled to N beads, with the automatic time step, through ``solver.ColumnState.advance`` as
``simulate`` calls it. A fixed number of steps, 2e8 / N bounded to [2e3, 2e6], gives each
measurement 2e7..2e8 bead-steps. numba is warmed up first; the best of --repeats runs counts.

The paper's law is timed twice more in ``closed`` form: every contact takes the closed form
(its rest table says none is near rest), which a contact far from rest does.

Also written beside the CSV (``--out`` with ``_ceiling`` before the suffix): the ceilings at
each N, a numpy copy of the sweep's working set (u, v, xi_rest), a numba loop with the
sweep's loads and stores but no sqrt and no force law, and one taking a square root per
element and step. ``--asm`` counts
packed (zmm/ymm) and scalar sqrt and arithmetic instructions in the compiled kernels (numba
compiles afresh into a temporary cache for that: it shows no code loaded from its cache).
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import re
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

if "--asm" in sys.argv:  # numba shows no code loaded from its cache: compile afresh
    os.environ.setdefault("NUMBA_CACHE_DIR", tempfile.mkdtemp(prefix="bench_native_numba_"))

from numba import njit

from beadcol.reference_solver import kernels, laws, params
from beadcol.reference_solver.response import new_accumulator
from beadcol.reference_solver.solver import ColumnState, Run, time_step

SIZES = (10, 30, 100, 300, 1000, 3000, 10000, 30000, 100000)
QUICK_SIZES = (10, 1000, 30000)
DAMPINGS = (
    "none",
    "viscoelastic",
    "clipped",
    "hertz/restitution",
    "hertz/velocity",
    "hooke",
    "hooke/velocity",
)  # the paper's law three ways, then the other laws' kernels
CLOSED = ("none", "viscoelastic")  # timed again with every contact in the closed form
BEAD_STEPS = 2e8  # work per measurement
STEPS_RANGE = (2_000, 2_000_000)
BYTES_PER_BEAD_STEP = 40  # u[j], v[j] read and written, xi_rest[j] read (u[j+1] from cache)
KAPPA, LENGTH, DENSITY, GRAVITY, B = 2000.0, 50.0, 2500.0, 9.81, 0.03


def paper_scene(n_beads: int, damping: str) -> tuple[params.Column, params.Drive]:
    """The paper's column with N beads: undamped, damped (b = 0.03) or damped and clipped."""
    t_scale = params.time_scale(LENGTH, KAPPA, GRAVITY)
    beta = 0.0 if damping == "none" else B * KAPPA * t_scale
    column = params.Column(
        n_beads=n_beads,
        radius=params.radius_from_length(n_beads, LENGTH, "paper"),
        density=DENSITY,
        mu=params.mu_from_kappa(KAPPA, DENSITY),
        alpha=params.alpha_from_beta(beta, DENSITY),
        gravity=GRAVITY,
        clip_attractive=damping == "clipped",
    )
    drive = params.Drive("bead", 1.0e-4, 1.0 / t_scale)
    if "/" in damping or damping == "hooke":  # another law, of the paper column's stiffness
        column = dataclasses.replace(column, alpha=0.0, law=other_law(column, damping))
    return column, drive


def other_law(column: params.Column, name: str) -> params.ContactLaw:
    """A law of about the paper column's stiffness and a damping ratio of a few percent."""
    k_hertz = math.sqrt(column.radius) * column.mu
    m_eff = 0.5 * column.mass
    if name.startswith("hertz"):
        if name == "hertz/restitution":
            return laws.contact_law("hertz", k_hertz, k_hertz * math.sqrt(2), "restitution",
                                    0.9, column.mass, column.radius)  # fmt: skip
        eta = 0.05 * math.sqrt(m_eff * 1.5 * k_hertz * math.sqrt(column.rest_overlaps("bead")[0]))
        return params.ContactLaw("hertz", k_hertz, k_hertz * math.sqrt(2), 0.0, eta, eta,
                                 "velocity")  # fmt: skip
    k = 1.5 * k_hertz * math.sqrt(column.rest_overlaps("bead")[0])
    if name == "hooke":
        return params.ContactLaw("hooke", k, k, damping="none")
    eta = 0.05 * math.sqrt(m_eff * k)
    return params.ContactLaw("hooke", k, k, 0.0, eta, eta, "velocity")


def steps_for(n_beads: int, bead_steps: float = BEAD_STEPS) -> int:
    """Steps of one measurement: bead_steps / N, bounded to STEPS_RANGE."""
    lo, hi = STEPS_RANGE
    return int(min(hi, max(lo, round(bead_steps / n_beads))))


def time_native(n_beads: int, damping: str, steps: int, repeats: int = 3,
                closed: bool = False) -> float:  # fmt: skip
    """Best wall-clock time (s) of `steps` response-measuring steps from the rest state.

    closed: no contact counts as near rest (its limit -1 in the rest table), every sweep
    takes the closed form.
    """
    column, drive = paper_scene(n_beads, damping)
    dt, _, _ = time_step(column, drive, Run())
    best = math.inf
    for _ in range(repeats):
        state = ColumnState(column, drive, dt)
        if closed:
            state.rest[kernels.LIMIT] = -1.0
        acc, win = new_accumulator(), np.zeros(4)
        start = time.perf_counter()
        status, _ = state.advance(steps, window=(0, steps, True), acc=acc, win=win)
        elapsed = time.perf_counter() - start
        if status != kernels.OK:
            raise RuntimeError(f"N = {n_beads}, {damping}: kernel status {status}")
        best = min(best, elapsed)
    return best


def warm_up() -> None:
    """Compile (or load from numba's cache) everything the timed calls use."""
    for damping in DAMPINGS:
        column, drive = paper_scene(10, damping)
        dt, _, _ = time_step(column, drive, Run())
        ColumnState(column, drive, dt).advance(64, window=(0, 64, True))
    _traffic(np.zeros(11), np.zeros(11), np.zeros(10), 1e-3, 1)
    _roots(np.ones(10), 1)


@njit(cache=False, nogil=True, error_model="numpy", boundscheck=False)
def _traffic(u, v, xi_rest, h, steps):
    """The sweep's memory traffic with a few additions but no sqrt and no force law: per bead,
    read u[j+1] and xi_rest[j], read and write u[j] and v[j]."""
    n = u.size - 1
    for _ in range(steps):
        for j in range(1, n):
            d = xi_rest[j] + (u[j] - u[j + 1])
            v[j] = v[j] + h * d
            u[j] = u[j] + h * v[j]
    return u[1]


@njit(cache=False, nogil=True, error_model="numpy", boundscheck=False)
def _roots(x, steps):
    """A square root per element and step, and nothing else (x stays near 1)."""
    for _ in range(steps):
        for j in range(x.size):
            x[j] = math.sqrt(x[j] + 0.5) * 0.8
    return x[0]


def ceilings(n_beads: int, steps: int, repeats: int = 3) -> dict:
    """ns per bead of a numpy copy of the working set (u, v, xi_rest), of `_traffic` and of
    `_roots` (ns per square root)."""
    n = n_beads
    src, dst = np.random.default_rng(0).random(3 * n + 2), np.empty(3 * n + 2)
    copies = max(1, steps)
    best_copy = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(copies):
            np.copyto(dst, src)
        best_copy = min(best_copy, time.perf_counter() - start)
    u, v, xi = np.zeros(n + 1), np.zeros(n + 1), np.full(n, 1e-6)
    best_traffic = math.inf
    for _ in range(repeats):
        start = time.perf_counter()
        _traffic(u, v, xi, 1e-9, steps)
        best_traffic = min(best_traffic, time.perf_counter() - start)
    best_roots = math.inf
    for _ in range(repeats):
        x = np.ones(n)
        start = time.perf_counter()
        _roots(x, steps)
        best_roots = min(best_roots, time.perf_counter() - start)
    bead_steps = n * steps
    return {
        "n_beads": n,
        "steps": steps,
        "numpy_copy_ns_per_bead": 1e9 * best_copy / (n * copies),
        "copy_gb_per_s": 2 * 8 * (3 * n + 2) * copies / best_copy / 1e9,
        "traffic_loop_ns_per_bead_step": 1e9 * best_traffic / bead_steps,
        "traffic_loop_gb_per_s": BYTES_PER_BEAD_STEP * bead_steps / best_traffic / 1e9,
        "sqrt_loop_ns_per_element": 1e9 * best_roots / bead_steps,
    }


def vector_census(dispatcher, signature) -> dict[str, int]:
    """Instruction counts in a dispatcher's compiled code for one signature: packed (zmm: 8
    doubles, ymm: 4) and scalar sqrt, and all packed-double vs scalar-double arithmetic."""
    asm = dispatcher.inspect_asm(signature)
    patterns = {
        "vsqrtpd zmm": r"vsqrtpd\s+[^\n]*%zmm",
        "vsqrtpd ymm": r"vsqrtpd\s+[^\n]*%ymm",
        "vsqrtsd": r"\bv?sqrtsd\b",
        "packed pd ops": r"\bv(?:add|sub|mul|div|max|min)pd\b",
        "scalar sd ops": r"\bv(?:add|sub|mul|div|max|min)sd\b",
    }
    return {name: len(re.findall(pattern, asm)) for name, pattern in patterns.items()}


def write_csv(path: Path, rows: list[dict]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: f"{v:.6g}" if isinstance(v, float) else v for k, v in row.items()})


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("tests/benchmarks/out/native.csv"))
    parser.add_argument("--quick", action="store_true", help=f"only N in {QUICK_SIZES}")
    parser.add_argument("--beads", type=int, nargs="+", help="sizes (default: all)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--bead-steps", type=float, default=BEAD_STEPS)
    parser.add_argument("--no-ceiling", action="store_true", help="skip the memory ceilings")
    parser.add_argument("--asm", action="store_true", help="count vector/scalar sqrt in kernels")
    args = parser.parse_args(argv)
    sizes = args.beads or (QUICK_SIZES if args.quick else SIZES)
    bead_steps = args.bead_steps / (10 if args.quick else 1)

    warm_up()
    rows = []
    print(f"{'n_beads':>8} {'damping':>12} {'steps':>9} {'seconds':>9} {'ns/bead-step':>12}")
    for n in sizes:
        steps = steps_for(n, bead_steps)
        for damping, form in [(d, "auto") for d in DAMPINGS] + [(d, "closed") for d in CLOSED]:
            seconds = time_native(n, damping, steps, args.repeats, form == "closed")
            ns = 1e9 * seconds / (n * steps)
            rows.append({"n_beads": n, "damping": damping, "form": form, "steps": steps,
                         "seconds": seconds, "ns_per_bead_step": ns})  # fmt: skip
            label = damping if form == "auto" else f"{damping} closed"
            print(f"{n:>8} {label:>12} {steps:>9} {seconds:>9.4f} {ns:>12.3f}", flush=True)
    write_csv(args.out, rows)
    print(f"wrote {args.out}")

    if not args.no_ceiling:
        ceil = [ceilings(n, steps_for(n, bead_steps), args.repeats) for n in sizes]
        path = args.out.with_name(f"{args.out.stem}_ceiling{args.out.suffix}")
        write_csv(path, ceil)
        print(f"\n{'n_beads':>8} {'copy ns/bead':>12} {'copy GB/s':>10} "
              f"{'traffic ns/bead-step':>20} {'traffic GB/s':>12} {'sqrt ns':>8}")  # fmt: skip
        for c in ceil:
            print(f"{c['n_beads']:>8} {c['numpy_copy_ns_per_bead']:>12.3f} "
                  f"{c['copy_gb_per_s']:>10.1f} {c['traffic_loop_ns_per_bead_step']:>20.3f} "
                  f"{c['traffic_loop_gb_per_s']:>12.1f} "
                  f"{c['sqrt_loop_ns_per_element']:>8.3f}")  # fmt: skip
        print(f"wrote {path}")

    if args.asm:  # the kernels the timed runs compiled: each sweep (law, mode), each loop
        print()
        for sig in kernels._sweep.signatures:
            elastic, damping, series = (t.literal_value for t in sig[-3:])
            name = f"sweep {elastic} {damping} {series}"
            print(f"{name:>22}: {vector_census(kernels._sweep, sig)}")
        for law, dispatcher in kernels.ADVANCE.items():
            for sig in dispatcher.signatures:
                print(f"{f'advance law {law}':>22}: {vector_census(dispatcher, sig)}")


if __name__ == "__main__":
    main()
