"""Time the discrete linear response top_response over a frequency grid; write a CSV."""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from beadcol.reference_solver import params
from beadcol.reference_solver.linear import top_response


def paper_column(n_beads: int, b: float = 0.03) -> tuple[params.Column, float]:
    """The paper's scene (kappa = 2000 m^2/s^2, L = 50 m, rho = 2500 kg/m^3) with N beads."""
    kappa, length, density, g = 2000.0, 50.0, 2500.0, 9.81
    t_scale = params.time_scale(length, kappa, g)
    column = params.Column(
        n_beads=n_beads,
        radius=params.radius_from_length(n_beads, length, "paper"),
        density=density,
        mu=params.mu_from_kappa(kappa, density),
        alpha=params.alpha_from_beta(b * kappa * t_scale, density),
        gravity=g,
    )
    return column, t_scale


def time_top_response(n_beads: int, n_frequencies: int, repeats: int = 3) -> float:
    """Best wall-clock time (s) of one top_response call over Omega in [0.01, 10]."""
    column, t_scale = paper_column(n_beads)
    omega = np.linspace(0.01, 10.0, n_frequencies) / t_scale
    top_response(column, "bead", omega[:2])  # warm-up (numba compilation / cache load)
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        top_response(column, "bead", omega)
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str] | None = None) -> None:
    """Run the benchmark and write the CSV (columns n_beads, n_frequencies, seconds)."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=Path("tests/benchmarks/out/linear.csv"))
    parser.add_argument("--frequencies", type=int, default=1000)
    parser.add_argument("--beads", type=int, nargs="+", default=[100, 1000, 10000, 100000])
    args = parser.parse_args(argv)
    rows = [(n, args.frequencies, time_top_response(n, args.frequencies)) for n in args.beads]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    with args.out.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(["n_beads", "n_frequencies", "seconds"])
        writer.writerows((n, f, f"{s:.6g}") for n, f, s in rows)
    for n, f, s in rows:
        print(f"N = {n:>6d}, {f} frequencies: {s:.4f} s")


if __name__ == "__main__":
    main()
