"""The paper's figure campaign on the native engine: wall time, and the figure against theory.

Writes a CSV (default tests/benchmarks/out/paper_figure.csv) with, per case, the native R^-1, the
discrete linear and damped continuum values and the relative differences; prints the
campaign's wall time (the goal: under a minute on two cores).
"""

import argparse
import tempfile
import time
from pathlib import Path

import pandas as pd

from beadcol.harness.campaigns.campaign import load_campaign
from beadcol.harness.campaigns.sweep import sweep
from beadcol.harness.shipped import shipped_path

ROOT = Path(__file__).resolve().parents[2]


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    out = ROOT / "tests" / "benchmarks" / "out" / "paper_figure.csv"
    parser.add_argument("--out", default=str(out))
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    campaign = load_campaign(shipped_path("campaign", "paper_figure"))
    campaign.cases = [c for c in campaign.cases if c.engine in ("native", "linear", "bessel")]
    with tempfile.TemporaryDirectory() as folder:
        start = time.perf_counter()
        rows = sweep(campaign, folder, workers=args.workers)
        seconds = time.perf_counter() - start
    frame = pd.DataFrame(rows).pivot_table(
        index=["b", "Omega"], columns="engine", values="reciprocal_response"
    )
    frame["native_vs_linear"] = frame.native / frame.linear - 1
    frame["native_vs_bessel"] = frame.native / frame.bessel - 1
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(args.out, float_format="%.10g")
    native = sum(r["engine"] == "native" for r in rows)
    print(frame.to_string(float_format=lambda x: f"{x:.4g}"))
    print(f"{native} native cases (+ linear and Bessel) in {seconds:.1f} s on "
          f"{args.workers} workers; worst |native/linear - 1| = "
          f"{frame.native_vs_linear.abs().max():.2e}, worst |native/Bessel - 1| = "
          f"{frame.native_vs_bessel.abs().max():.2e}; wrote {args.out}")  # fmt: skip


if __name__ == "__main__":
    main()
