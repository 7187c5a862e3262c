"""The collision study: single impacts per contact law on every engine that has a hook.

``run_collisions(out_dir, quick)`` writes ``collisions.csv`` (per law, setup, clipping,
speed and engine: e, contact time (s), largest overlap (m) and force (N), the reference
values and the relative errors) and ``collisions.png`` (e against impact speed per law).
The laws, speeds and engine hooks are in ``data/studies/collisions.toml``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from beadcol.model import collision
from beadcol.model.params import Column
from beadcol.report.figures import legend, pyplot, save
from beadcol.scene import contact_law
from beadcol.studies import files
from beadcol.tables import write_table

QUANTITIES = ("restitution", "contact_time", "max_overlap", "max_force")


def law_column(settings: dict, contact: dict, setup: str, clipped: bool, source: str) -> Column:
    """Return the column of one impact: 1 bead (wall) or 2, no gravity."""
    radius, density = settings["radius"], settings["density"]
    law = contact_law(contact, radius, density, source)
    return Column(1 if setup == "wall" else 2, radius, density, law.k_pair / radius**0.5,
                  gravity=0.0, clip_attractive=clipped, law=law)  # fmt: skip


def reference(column, setup: str, speed: float) -> collision.Impact | None:
    """Return the analytic impact of the law, where one is known (else None)."""
    law = column.contact_law
    k, c, m_eff, _ = collision.effective(column, setup)
    if law.elastic == "hooke" and law.damping_exponent in (None, 0.0):
        return collision.spring_dashpot(k, c, m_eff, speed, column.clip_attractive)
    if law.elastic == "hertz" and not law.damped:
        return collision.hertz_elastic(k, m_eff, speed)
    if law.damping == "viscoelastic" and column.clip_attractive:
        e = collision.pade_restitution(collision.beta_star(k, c, m_eff, speed))
        return collision.Impact(e, math.nan, math.nan, math.nan, 0)
    if law.restitution is not None:  # the input e: what the law is meant to give
        return collision.Impact(law.restitution, math.nan, math.nan, math.nan, 0)
    return None


def run_collisions(out_dir, quick: bool = False) -> pd.DataFrame:
    """Run every impact of the study; write collisions.csv and collisions.png."""
    settings = files.read("collisions")
    out_dir = Path(out_dir)
    speeds = settings["speeds"]["quick" if quick else "full"]
    rows = []
    for name, contact in settings["law"].items():
        for setup in settings["setups"]:
            for clipped in (False, True):
                column = law_column(settings, contact, setup, clipped, f"collisions: law.{name}")
                for speed in speeds:
                    ref = reference(column, setup, speed)
                    for engine, target in settings["impact"].items():
                        rows.append(_row(name, column, setup, clipped, speed, engine, target,
                                         ref, out_dir, settings["steps_per_contact"]))  # fmt: skip
    frame = pd.DataFrame(rows)
    out_dir.mkdir(parents=True, exist_ok=True)
    write_table(out_dir / "collisions.csv", frame)
    figure(frame, out_dir / "collisions.png")
    return frame


def _row(name, column, setup, clipped, speed, engine, target, ref, out_dir, steps) -> dict:
    row = {"law": name, "contact_law": column.contact_law.name, "setup": setup,
           "clipped": clipped, "speed": speed, "engine": engine, "status": "ok",
           "message": ""}  # fmt: skip
    try:
        work = out_dir / "runs" / f"{name}_{setup}_{int(clipped)}_{speed:g}_{engine}"
        function = files.hook(target, f"collisions: impact.{engine}")
        impact = function(column, setup, speed, work, steps_per_contact=steps)
    except Exception as err:  # noqa: BLE001 - an engine's trouble is a row
        row.update(status="failed", message=f"{type(err).__name__}: {err}")
        return row
    for quantity in QUANTITIES:
        value = getattr(impact, quantity)
        expected = getattr(ref, quantity) if ref is not None else math.nan
        row[quantity] = value
        row[f"reference_{quantity}"] = expected
        row[f"error_{quantity}"] = value / expected - 1.0 if expected == expected else math.nan
    return row


def figure(frame: pd.DataFrame, path: Path) -> Path:
    """Draw e against impact speed per law: engines as points, the references dashed."""
    plt = pyplot()
    ok = frame[frame.status == "ok"]
    laws = list(dict.fromkeys(ok.law))
    fig, axes = plt.subplots(1, 2, figsize=(16, 4.8), squeeze=False)
    for ax, clipped in zip(axes[0], (False, True), strict=True):
        sub = ok[(ok.clipped == clipped) & (ok.setup == "wall")]
        for i, law in enumerate(laws):
            rows = sub[sub.law == law].sort_values("speed")
            for engine, marker in zip(dict.fromkeys(rows.engine), "os^D", strict=False):
                points = rows[rows.engine == engine]
                ax.plot(points.speed, points.restitution, marker, color=f"C{i}", mfc="none",
                        label=f"{law} ({points.contact_law.iloc[0]}), {engine}")  # fmt: skip
            ref = rows.drop_duplicates("speed")
            if ref.reference_restitution.notna().any():
                ax.plot(ref.speed, ref.reference_restitution, "--", color=f"C{i}", lw=1)
        ax.set_xscale("log")
        ax.set_xlabel("impact speed v (m/s)")
        ax.set_ylabel("restitution coefficient e (dimensionless)")
        ax.set_title(f"bead on the wall, {'clipped' if clipped else 'not clipped'}: "
                     "engines (points), references (dashed)")  # fmt: skip
    legend(axes[0][1], outside=True)
    return save(plt, fig, path)
