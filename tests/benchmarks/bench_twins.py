"""Every external code against its native twin, per law it expresses, drive and clipping.

For each code (LAMMPS, LIGGGHTS, Yade, KRATOS; one not installed is left out, said) and each
contact law of beadcol (Hertz and Hooke with each damping model), both drives, unclipped at a
weak drive (1 % of the top overlap, 0.4 of the first resonance) and clipped at a strong one
(twice the first resonance, Gamma = 2.5: the top contact opens): the code's row and its twin's
(the engine of beadcol's own whose scheme is the row's), the relative difference in R^-1 and
the largest difference of the top bead's z(t) in units of A0. A law the code cannot express is
a row with what it lacks. Writes ``twins.csv`` and prints the largest differences per code.

    python tests/benchmarks/bench_twins.py [--out DIR] [--code NAME ...]   # about 2 minutes
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.engines import get, names, run_engine, scene_from_dict
from beadcol.reference_solver import linear

CODES = ("lammps", "liggghts", "yade", "kratos")
LAWS = {"hertz": {"law": "hertz", "young": 1e7, "poisson": 0.3},
        "hooke": {"law": "hooke", "k_n": 10.0}}  # fmt: skip
DAMPINGS = {"none": {}, "viscoelastic": {"gamma_n": 1e5}, "velocity": {"eta_n": 5e-5},
            "mass_velocity": {"gamma_n": 10.0}, "tsuji": {"restitution": 0.7},
            "restitution": {"restitution": 0.7}}  # fmt: skip


def scene(law: str, damping: str, kind: str, strong: bool):
    """A 10-bead column of 1 mm beads: weak and unclipped, or strong and clipped."""
    data = {
        "column": {"n_beads": 10, "radius": 1e-3, "density": 2500.0, "clip_attractive": strong},
        "contact": LAWS[law] | {"damping": damping} | DAMPINGS[damping],
        "drive": {"kind": kind, "omega": 1.0, "amplitude": 1e-9},
        "run": {"transient_periods": 2, "periods": 4}, "measure": {"trajectory": True},
    }  # fmt: skip
    col = scene_from_dict(data).column
    first = linear.eigenfrequencies(col, kind, 1)[0]
    omega = (2.0 if strong else 0.4) * first
    amplitude = 2.5 * col.gravity / omega**2 if strong else 0.01 * col.rest_overlaps(kind)[-1]
    data["drive"] |= {"omega": omega, "amplitude": amplitude}
    return scene_from_dict(data)


def twins() -> dict[str, str]:
    """Scheme -> the engine of beadcol's own that runs it."""
    out = {}
    for name in names():
        cls = get(name)
        if not cls.external and cls.time_domain and cls.model == "discrete":
            out.setdefault(cls.scheme, name)
    return out


def main(argv=None) -> int:
    """Run the table; write twins.csv into --out."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=".", help="folder for twins.csv")
    parser.add_argument("--code", action="append", choices=CODES, help="only these codes")
    args = parser.parse_args(argv)
    twin_of, rows = twins(), []
    with tempfile.TemporaryDirectory(prefix="beadcol_twins_") as tmp:
        for code in args.code or CODES:
            why = get(code).unavailable()
            if why:
                print(f"{code}: left out: {why}")
                continue
            for law in LAWS:
                for damping in DAMPINGS:
                    for kind in ("bead", "wall"):
                        for strong in (False, True):
                            sc = scene(law, damping, kind, strong)
                            entry = {"code": code, "law": f"{law}/{damping}", "drive": kind,
                                     "clipped": strong}  # fmt: skip
                            lacks = get(code).lacks(sc)
                            if lacks:
                                rows.append(entry | {"lacks": lacks})
                                continue
                            row, z = run_engine(code, sc, Path(tmp))
                            twin = twin_of.get(row["scheme"], "")
                            entry |= {"status": row["status"], "scheme": row["scheme"],
                                      "twin": twin, "message": row["message"],
                                      "seconds": row["wall_time_s"]}  # fmt: skip
                            if row["status"] == "ok" and twin:
                                other, z_twin = run_engine(twin, sc, Path(tmp))
                                entry["relative_difference"] = abs(
                                    row["reciprocal_response"] / other["reciprocal_response"] - 1
                                )
                                entry["trajectory_difference_A0"] = float(
                                    np.max(np.abs(z - z_twin)) / sc.drive.amplitude
                                )
                            rows.append(entry)
    frame = pd.DataFrame(rows)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    frame.to_csv(out / "twins.csv", index=False, float_format="%.3g")
    for code, group in frame.groupby("code", sort=False):
        ran = group[group.get("relative_difference", pd.Series(dtype=float)).notna()]
        failed = group[group.get("status", pd.Series(dtype=str)).eq("failed")]
        print(f"{code}: {len(ran)} cases against {', '.join(sorted(set(ran.twin)))}: at most "
              f"{ran.relative_difference.max():.2g} in R^-1, "
              f"{ran.trajectory_difference_A0.max():.2g} A0; "
              f"{group.lacks.notna().sum()} laws it lacks, {len(failed)} failed")  # fmt: skip
    print(f"wrote {out / 'twins.csv'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
