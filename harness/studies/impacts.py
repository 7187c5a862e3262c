"""The collision study: single impacts per contact law on every engine that has ``impact``.

It keeps the law apart from the scheme. Per law, setup, clipping and speed: e_law, the e
the law gives (native impacts at shrinking steps, extrapolated to dt = 0:
``collision.law_restitution``) with its error estimate, checked against the law's
reference (``reference``: closed form, exact solution, input e, Pade form) within a stated
tolerance (the verdict); and per engine e_at_step, e at the study's step, whose difference
from e_law is the scheme's error.

``run(settings, out, quick)`` (``beadcol bench --only collisions``) writes
``collisions.csv`` (those columns; then restitution (= e_at_step), contact time (s),
largest overlap (m) and force (N) at the study's step with their reference values and
relative errors) and ``collisions.png`` (``figure``). The laws, speeds, levels, tolerances
and engines are in ``data/studies/collisions.toml``; each engine runs an impact with its
``Engine.impact``.
"""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from beadcol.harness.contact import contact_law
from beadcol.harness.engines import get
from beadcol.harness.output import write_table
from beadcol.harness.reader import InputError
from beadcol.harness.report.plotting import pyplot, save
from beadcol.harness.report.styles import engine_markers
from beadcol.harness.studies.study import Key, Outcome, modes, positive
from beadcol.reference_solver import collision
from beadcol.reference_solver.params import Column

NAME = "collisions"
KEYS = (
    Key("radius", check=positive), Key("density", check=positive),
    Key("setups", "list", item="string", check=lambda v: "" if set(v) <= {"wall", "pair"}
        else "the setups are wall and pair"),
    Key("speeds", modes("number")), Key("steps_per_contact", check=positive),
    Key("levels", "list", item="number"), Key("terms", "integer"),
    Key("tolerance", (Key("law", check=positive), Key("pade", check=positive))),
    Key("engines", "list", item="string"),
    Key("law", "table", each="name"),
)  # fmt: skip
QUANTITIES = ("restitution", "contact_time", "max_overlap", "max_force")


def law_column(settings: dict, contact: dict, setup: str, clipped: bool, source: str) -> Column:
    """Return the column of one impact: 1 bead (wall) or 2, no gravity."""
    radius, density = settings["radius"], settings["density"]
    law = contact_law(contact, radius, density, source)
    return Column(1 if setup == "wall" else 2, radius, density, law.k_pair / radius**0.5,
                  gravity=0.0, clip_attractive=clipped, law=law)  # fmt: skip


def reference(column, setup: str, speed: float) -> collision.Impact | None:
    """Return the analytic impact of the law, where one is known (else None).

    Its kind: ``reference_kind``. Restitution-based Hertz and Tsuji (damping xi^(1/4)) by
    their linear equivalent, which gives the input e exactly unclipped for the restitution
    mapping (``collision.quarter_hertz_restitution``).
    """
    law = column.contact_law
    k, c, m_eff, _ = collision.effective(column, setup)
    clipped = column.clip_attractive
    if law.elastic == "hooke" and law.damping_exponent in (None, 0.0):
        return collision.spring_dashpot(k, c, m_eff, speed, clipped)
    if law.elastic == "hertz" and not law.damped:
        return collision.hertz_elastic(k, m_eff, speed)
    if law.elastic == "hertz" and law.damping_exponent == 0.25:
        e = collision.quarter_hertz_restitution(k, c, m_eff, clipped)
        return collision.Impact(e, math.nan, math.nan, math.nan, 0)
    if law.damping == "viscoelastic" and clipped:
        e = collision.pade_restitution(collision.beta_star(k, c, m_eff, speed))
        return collision.Impact(e, math.nan, math.nan, math.nan, 0)
    return None


def reference_kind(column) -> str:
    """Name the reference of ``reference``: what e_law is checked against ("" if none)."""
    law = column.contact_law
    if law.damping == "restitution" and not column.clip_attractive:
        return "input e"
    if law.elastic == "hooke" and law.damping_exponent in (None, 0.0):
        return "exact solution"
    if law.elastic == "hertz" and not law.damped:
        return "closed form"
    if law.elastic == "hertz" and law.damping_exponent == 0.25:
        return "linear equivalent"
    if law.damping == "viscoelastic" and column.clip_attractive:
        return "Pade form"
    return ""


def verdict(e_law: float, error: float, e_ref: float, tolerance: float) -> str:
    """Whether e_law matches its reference within the tolerance, its error estimate counted.

    "matches": |e_law - e_ref| and the error estimate both within it; "differs": the gap
    beyond tolerance + estimate; else "unresolved"; "no reference".
    """
    if not e_ref == e_ref:
        return "no reference"
    gap = abs(e_law - e_ref)
    if gap <= tolerance and error <= tolerance:
        return "matches"
    return "differs" if gap > tolerance + error else "unresolved"


def impact_engines(settings: dict, source: str) -> dict:
    """Engine name -> its ``impact`` function (InputError for an engine without one)."""
    out = {}
    for name in settings["engines"]:
        try:
            impact = get(name).impact
        except InputError as err:
            raise InputError(f"{source}: engines: {err}") from None
        if impact is None:
            raise InputError(f"{source}: engines: engine {name} cannot run a single impact")
        out[name] = impact
    return out


def run(settings: dict, out: Path, quick: bool = False) -> Outcome:
    """Run every impact of the study; write collisions.csv and collisions.png."""
    engines = impact_engines(settings, f"studies/{NAME}.toml")
    speeds = settings["speeds"]["quick" if quick else "full"]
    rows = []
    for name, contact in settings["law"].items():
        for setup in settings["setups"]:
            for clipped in (False, True):
                column = law_column(settings, contact, setup, clipped, f"collisions: law.{name}")
                for speed in speeds:
                    ref = reference(column, setup, speed)
                    law_e = law_restitution(settings, column, setup, speed)
                    for engine, impact in engines.items():
                        rows.append(_row(name, column, setup, clipped, speed, engine, impact,
                                         ref, out, settings["steps_per_contact"], law_e,
                                         settings["tolerance"]))  # fmt: skip
    frame = pd.DataFrame(rows)
    out.mkdir(parents=True, exist_ok=True)
    write_table(out / f"{NAME}.csv", frame)
    figures = [figure(frame, out / f"{NAME}.png")]
    judged = frame[frame.status == "ok"].drop_duplicates(["law", "setup", "clipped", "speed"])
    judged = judged[judged.verdict != "no reference"]
    matches, failed = int((judged.verdict == "matches").sum()), int((frame.status != "ok").sum())
    summary = (f"{NAME}: e_law matches its reference in {matches} of {len(judged)} impacts; "
               f"{failed} of {len(frame)} engine impacts failed")  # fmt: skip
    return Outcome({NAME: frame}, figures, summary, matches == len(judged) and not failed)


def law_restitution(settings: dict, column, setup: str, speed: float):
    """Return the law's converged e (``collision.law_restitution``) with the study's levels."""
    return collision.law_restitution(column, setup, speed, tuple(settings["levels"]),
                                     settings["terms"])  # fmt: skip


def _row(name, column, setup, clipped, speed, engine, impact, ref, out_dir, steps, law_e,
         tolerances) -> dict:  # fmt: skip
    """Return one engine's impact as a row: the law's e and the scheme's error, quantities.

    impact: the engine's ``impact``; law_e: the law's converged e; tolerances: the
    ``[tolerance]`` table.
    """
    kind = reference_kind(column)
    e_ref = ref.restitution if ref is not None else math.nan
    tolerance = tolerances["pade" if kind == "Pade form" else "law"] if kind else math.nan
    e_input = column.contact_law.restitution
    e_input = math.nan if e_input is None else e_input
    row = {"law": name, "contact_law": column.contact_law.name, "setup": setup,
           "clipped": clipped, "speed": speed, "engine": engine, "status": "ok",
           "message": "", "steps_per_contact": steps, "e_input": e_input,
           "e_law": law_e.value, "e_law_error": law_e.error, "e_law_order": law_e.order,
           "e_reference": e_ref, "reference": kind, "tolerance": tolerance,
           "verdict": verdict(law_e.value, law_e.error, e_ref, tolerance),
           "input_gap": law_e.value - e_input, "e_at_step": math.nan,
           "scheme_error": math.nan}  # fmt: skip
    try:
        work = out_dir / "runs" / f"{name}_{setup}_{int(clipped)}_{speed:g}_{engine}"
        result = impact(column, setup, speed, work, steps_per_contact=steps)
    except Exception as err:  # noqa: BLE001 - an engine's trouble is a row
        row.update(status="failed", message=f"{type(err).__name__}: {err}")
        return row
    row.update(e_at_step=result.restitution, scheme_error=result.restitution - law_e.value)
    for quantity in QUANTITIES:
        value = getattr(result, quantity)
        expected = getattr(ref, quantity) if ref is not None else math.nan
        row[quantity] = value
        row[f"reference_{quantity}"] = expected
        row[f"error_{quantity}"] = value / expected - 1.0 if expected == expected else math.nan
    return row


SETUP_LINES = {"wall": "-", "pair": "--"}  # bead on the wall, two beads head on


def figure(frame: pd.DataFrame, path: Path) -> Path:
    """Draw the law's error and the scheme's, apart, against impact speed on log axes.

    Top row: |e_law - e_ref|, the law (native, extrapolated to dt = 0) against its
    reference, with the verdict's tolerances dotted; bottom row: |e_at_step - e_law|, the
    scheme at the study's step, per engine. Columns: not clipped, clipped; one shared
    y axis. One colour per law (labelled at the right of its line), the setups by line
    style, the engines by marker (``engine_markers``: the first drawn larger, so that
    engines that agree nest); laws without a reference named in the panel.
    """
    plt = pyplot()
    ok = frame[frame.status == "ok"].copy()
    ok["law_gap"] = (ok.e_law - ok.e_reference).abs()
    ok["scheme_gap"] = ok.scheme_error.abs()
    laws = list(dict.fromkeys(frame.law))
    palette = [f"C{i}" for i in (0, 1, 2, 4, 5, 6, 8, 9, 7)]  # no red (C3): red is failure
    colours = {law: palette[i % len(palette)] for i, law in enumerate(laws)}
    engines = list(dict.fromkeys(frame.engine))
    shapes = engine_markers(engines)
    steps = ", ".join(f"{s:g}" for s in dict.fromkeys(frame.steps_per_contact))
    fig, axes = plt.subplots(2, 2, figsize=(15, 9.6), squeeze=False, sharex=True, sharey=True,
                             layout="constrained")  # fmt: skip
    floor = 1e-13
    for row, (what, column) in zip(axes, (("law", "law_gap"), ("scheme", "scheme_gap")),
                                   strict=True):  # fmt: skip
        for ax, clipped in zip(row, (False, True), strict=True):
            sub = ok[ok.clipped == clipped]
            ends, missing = {}, []
            for law in laws:
                rows = sub[(sub.law == law) & sub[column].notna()].sort_values("speed")
                if what == "law":  # one e_law per law, setup and speed: native's rows
                    rows = rows.drop_duplicates(["setup", "speed"])
                if rows.empty:
                    missing.append(law)
                    continue
                for setup, ls in SETUP_LINES.items():
                    points = rows[rows.setup == setup]
                    kinds = [engines[0]] if what == "law" else dict.fromkeys(points.engine)
                    for k, engine in enumerate(kinds):
                        line = points if what == "law" else points[points.engine == engine]
                        ax.plot(line.speed, line[column].clip(lower=floor), ls,
                                marker=shapes[engine], ms=9 - 4 * min(k, 1),
                                lw=0.9 if k == 0 else 0, color=colours[law],
                                mfc="none" if k == 0 else colours[law])  # fmt: skip
                ends[law] = float(rows[rows.speed == rows.speed.max()][column].clip(floor).max())
            if what == "law":
                for tol in sorted(set(sub.tolerance.dropna())):
                    ax.axhline(tol, color="0.45", lw=0.8, ls=":")
                    ax.annotate(f"tolerance {tol:g}", (0.01, tol), xycoords=("axes fraction",
                                "data"), fontsize=7.5, color="0.35", va="bottom")  # fmt: skip
            _direct_labels(ax, ends, colours, sub)
            if missing:
                ax.text(0.01, 0.98, "no reference: " + ", ".join(missing), fontsize=8,
                        color="0.35", va="top", transform=ax.transAxes)  # fmt: skip
            ax.set_xscale("log")
            ax.set_yscale("log")
            ax.set_xlabel("impact speed v (m/s)")
            state = "clipped" if clipped else "not clipped"
            if what == "law":
                ax.set_ylabel(r"$|e_\mathrm{law} - e_\mathrm{ref}|$ (dimensionless)")
                ax.set_title(f"the law, {state}: e_law (dt -> 0) against its reference",
                             fontsize=10.5)  # fmt: skip
            else:
                ax.set_ylabel(r"$|e(\Delta t) - e_\mathrm{law}|$ (dimensionless)")
                ax.set_title(f"the scheme, {state}: e at {steps} steps per contact",
                             fontsize=10.5)  # fmt: skip
            ax.grid(color="0.92", lw=0.6)
    keys = [plt.Line2D([], [], ls="none", marker=shapes[e], color="0.3",
                       mfc="none" if k == 0 else "0.3", ms=9 - 4 * min(k, 1), label=e)
            for k, e in enumerate(engines)]  # fmt: skip
    keys += [plt.Line2D([], [], ls=ls, color="0.3", label=f"setup: {setup}")
             for setup, ls in SETUP_LINES.items()]  # fmt: skip
    axes[0][1].legend(handles=keys, title="engine, setup", fontsize=8, loc="upper left",
                      bbox_to_anchor=(1.25, 1.0))  # fmt: skip
    judged = ok.drop_duplicates(["law", "setup", "clipped", "speed"])
    judged = judged[judged.verdict != "no reference"]
    text = "restitution e of single impacts"
    if len(judged):
        matches = int((judged.verdict == "matches").sum())
        text += (f": the law within {judged.law_gap.max():.1e} of its reference "
                 f"({matches} of {len(judged)} match)")  # fmt: skip
    if ok.scheme_gap.notna().any():
        text += (f"; the scheme's error at the step {ok.scheme_gap.min():.1e} to "
                 f"{ok.scheme_gap.max():.1e}")  # fmt: skip
    failed = int((frame.status != "ok").sum())
    wrong = failed or (len(judged) and (judged.verdict != "matches").any())
    fig.suptitle(text + (f"; {failed} impacts failed" if failed else ""), fontweight="bold",
                 color="#d62728" if wrong else "black")  # fmt: skip
    return save(plt, fig, path)


def _direct_labels(ax, ends: dict, colours: dict, sub: pd.DataFrame) -> None:
    """Label each law's line at its right end, spread so that no two labels overlap."""
    if not ends:
        return
    x = float(sub.speed.max())
    placed = []
    for law, y in sorted(ends.items(), key=lambda kv: kv[1]):
        level = math.log10(y)
        if placed and level < placed[-1] + 0.45:
            level = placed[-1] + 0.45
        placed.append(level)
        law_name = sub.loc[sub.law == law, "contact_law"].iloc[0]
        ax.annotate(f"{law} ({law_name})", (x, y), xytext=(x * 1.25, 10**level), fontsize=8,
                    color=colours[law], va="center",
                    arrowprops={"arrowstyle": "-", "color": colours[law], "lw": 0.5})  # fmt: skip
