"""Agreement between engines on one scene, and its figure."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd

# What the difference between two engines measures.
SOURCES = {
    frozenset(("native", "lammps")): "the two codes (same model, dt and window)",
    frozenset(("lammps", "linear")): "finite amplitude, time step, window",
    frozenset(("lammps", "bessel")): "all of the above",
    frozenset(("native", "linear")): "finite amplitude, time step, window",
    frozenset(("linear", "bessel")): "finite N (discrete vs continuum)",
    frozenset(("native", "bessel")): "all of the above",
}


def agreement(rows: list[dict], trajectories: dict | None = None, amplitude: float = 1.0):
    """One row per pair of successful engines: response and phase differences, wall times.

    Where both engines recorded the top bead's z(t), the largest difference over A0 too.
    """
    trajectories = trajectories or {}
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r["reciprocal_response"])]
    out = []
    for a, b in itertools.combinations(ok, 2):
        ra, rb = a["reciprocal_response"], b["reciprocal_response"]
        dphase = (a["response_phase"] - b["response_phase"] + math.pi) % (2 * math.pi) - math.pi
        spread = np.nanmax([a["response_spread"], b["response_spread"]])
        za, zb = trajectories.get(a["engine"]), trajectories.get(b["engine"])
        traj = math.nan
        if za is not None and zb is not None and za.shape == zb.shape:
            traj = float(np.max(np.abs(za - zb))) / amplitude
        out.append({
            "scene_id": a["scene_id"], "engine_a": a["engine"], "engine_b": b["engine"],
            "reciprocal_response_a": ra, "reciprocal_response_b": rb,
            "relative_difference": (ra - rb) / rb, "phase_difference_rad": dphase,
            "window_spread": spread, "trajectory_max_difference_over_A0": traj,
            "difference_from": SOURCES.get(
                frozenset((a["engine"], b["engine"])), ""),
            "wall_time_a_s": a["wall_time_s"], "wall_time_b_s": b["wall_time_s"],
        })  # fmt: skip
    return pd.DataFrame(out)


def response_figure(scene, rows: list[dict], path) -> None:
    """R^-1 over Omega: continuum theory, discrete linear response, engine points at the scene."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from reference_solver import linear, theory

    col, kind = scene.column, scene.drive.kind
    Omega = np.linspace(0.02, max(6.0, 1.2 * scene.Omega), 600)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    ax.plot(Omega, np.abs(theory.reciprocal_response(Omega, 0.0)), "k-", lw=1,
            label="continuum theory, undamped (paper)")  # fmt: skip
    if col.b > 0:
        ax.plot(Omega, np.abs(theory.reciprocal_response(Omega, col.b)), "k--", lw=1,
                label=f"continuum theory, b = {col.b:.3g}")  # fmt: skip
    h = linear.top_response(col, kind, Omega / col.time_scale)
    ax.plot(Omega, 1 / np.abs(h), "C0-", lw=1, alpha=0.8,
            label=f"discrete linear, N = {col.n_beads}, {kind} drive")  # fmt: skip
    markers = {"native": "o", "lammps": "s", "linear": "x", "bessel": "+"}
    for r in rows:
        if r["status"] == "ok":
            label = f"{r['engine']}: {r['reciprocal_response']:.6g}"
            marker = markers.get(r["engine"], "d")
            ax.plot(r["Omega"], r["reciprocal_response"], marker, ms=8, mfc="none", label=label)
    ax.axhline(1.0, color="0.6", lw=0.8)
    ax.set_xlabel(rf"$\Omega = \omega T$ (dimensionless; T = {col.time_scale:.4g} s)")
    ax.set_ylabel(r"reciprocal response $R^{-1} = A_0 / A_N$ (dimensionless)")
    ax.set_ylim(0, max(1.5, 1.1 * max((r["reciprocal_response"] for r in rows
                                           if r["status"] == "ok"), default=1)))  # fmt: skip
    ax.set_title(f"{scene.source}: A0 = {scene.drive.amplitude:.3g} m, Gamma = {scene.Gamma:.3g}")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
