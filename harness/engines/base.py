"""The engine contract: the base class every engine subclasses, and the result row."""

from __future__ import annotations

import json
import math
import platform
from collections.abc import Callable
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pandas as pd

from beadcol.harness.engines.columns import COLUMN_TYPES, COLUMNS, DEFAULTS, SOURCED
from beadcol.harness.scene import OptionSection, Scene
from beadcol.reference_solver import linear

# What an engine solves. "discrete": the nonlinear column of N beads in time;
# "linear": the column linearised about rest (exact for vanishing amplitude);
# "continuum": the continuum limit N -> infinity of the linear column.
MODELS = ("discrete", "linear", "continuum")

# The result columns every engine fills, in this order (an engine's own columns follow),
# their types in a stored row and their values before the engine measures: one table,
# data/columns.toml (``columns``).
STATUSES = ("ok", "unsteady", "failed")  # unsteady: measured, not steady (``accuracy``)
REGIME = ("linear_strain", "linear_force_ratio", "linear_reciprocal_response")
PACKAGES = ("beadcol", "numpy", "numba", "scipy", "pandas")

Row = dict[str, Any]


class Outcome(NamedTuple):
    """What ``Engine.run`` returns: the result row and, if asked for, the top bead's height.

    The trajectory is the top bead's height z (m) at t = n dt, n = 0..steps, when the scene
    asks for it (else None).
    """

    row: Row
    trajectory: np.ndarray | None = None


class Engine:
    """A code or a reference that turns one resolved scene into one result row.

    The contract, for whoever adds an engine (a module under ``beadcol/engines/``, or a
    class in another package registered under the entry-point group ``beadcol.engines``):

    1. Subclass ``Engine`` and declare the class attributes below. ``name`` is what scene
       users, campaigns and result rows call the engine; it must be unique.
    2. Implement ``run(scene, workdir, progress)``. ``scene`` is a validated
       :class:`beadcol.harness.scene.Scene` in SI units; ``workdir`` a folder for the engine's own
       files (inputs, logs), in a sub-folder named after ``scene.scene_id``; ``progress``
       whether a progress bar may be shown (on standard error).
    3. Return ``Outcome(row, trajectory)``. Start the row from ``self.row(scene)`` (every
       column of ``COLUMNS`` holding the scene's values, NaN for what is measured) and
       fill what was measured: ``dt`` (s), ``steps``, ``reciprocal_response`` (A0 / A_N at
       the drive frequency, dimensionless), ``response_phase`` (rad), ``response_spread``
       (the window's own error estimate), ``separated`` and ``separation_time`` (s),
       ``wall_time_s``; then the engine's own ``columns``. Time-domain engines measure
       the top bead with ``beadcol.reference_solver.response`` so that every engine is measured by
       the same code; they honour ``scene.run`` (what to measure, the window, dt).
    4. Never raise for trouble with the run: numerical trouble, a missing or failing
       external code, a time-out are rows with ``status = "failed"`` and the reason in
       ``message`` (``self.failed(row, reason)``). An exception that escapes anyway is
       turned into such a row by the harness, so a campaign never loses a case.
    5. Options of the engine's own live in its scene section (``options``), validated by
       the scene loader; read them with ``self.options_of(scene)``.

    What the harness derives from the declarations:

    - ``time_domain``: the onset of separation is bisected on time-domain engines; the
      others give the linear criterion Gamma_c = |R^-1|.
    - ``model`` and ``scheme``: agreement tolerances follow from what a pair of engines
      differs in (same model and scheme: round-off; same model, other scheme: truncation;
      against the linear response; against the continuum). Rows carry both, so a run
      that uses another scheme (an engine option) says so in its row.
    - ``external``: a code outside beadcol (the reference of a regression baseline).
    - ``lacks(scene)``: what of a scene the engine cannot express (a law, a drive).

    Optional capabilities, None when the engine has none (the studies ask for them):
    ``time_run(scene, workdir, **options)`` times one run (the speed study: a dict of
    ``seconds``, ``cpu_seconds``, ``steps``, ``dt`` (s), ``z_top`` (m)); ``impact(column,
    setup, speed, workdir, steps_per_contact)`` runs one impact at speed (m/s) without
    gravity, "wall" or "pair" (the collision study: a ``collision.Impact``).
    """

    name: ClassVar[str] = ""
    description: ClassVar[str] = ""
    time_domain: ClassVar[bool] = True
    model: ClassVar[str] = "discrete"
    scheme: ClassVar[str] = ""  # one id per time scheme: equal ids, equal arithmetic
    external: ClassVar[bool] = False
    options: ClassVar[OptionSection | None] = None
    columns: ClassVar[tuple[str, ...]] = ()
    time_run: ClassVar[Callable[..., dict] | None] = None
    impact: ClassVar[Callable[..., Any] | None] = None

    @classmethod
    def version(cls) -> str:
        """Return the version of the code behind the engine ('' when it has none of its own)."""
        return ""

    @classmethod
    def unavailable(cls) -> str:
        """Why the engine cannot run here ('' when it can)."""
        return ""

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why the engine cannot express this scene, e.g. its contact law ('' when it can).

        ``run`` gives a failed row with this reason; ``beadcol compare`` leaves such an
        engine out when it is not named.
        """
        return ""

    @classmethod
    def info(cls) -> list[str]:
        """Lines for ``beadcol info`` beyond name, version and availability."""
        return []

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Run one scene; see the class docstring."""
        raise NotImplementedError

    def row(self, scene: Scene) -> Row:
        """Return the scene's columns of a result row, before the engine's numbers."""
        return base_row(scene, self.name, self.model, self.scheme) | dict.fromkeys(self.columns, "")

    def options_of(self, scene: Scene) -> dict[str, Any]:
        """Return the engine's options in this scene, defaults filled in ({} without options)."""
        if self.options is None:
            return {}
        return self.options.resolve(scene.options.get(self.options.section, {}))

    @staticmethod
    def failed(row: Row, reason: str) -> Outcome:
        """Return a failed outcome with its reason."""
        row["status"], row["message"] = "failed", reason
        return Outcome(row, None)


def base_row(scene: Scene, engine: str, model: str = "", scheme: str = "") -> Row:
    """Every column of ``COLUMNS``: the scene's values, NaN, 0 or empty for what is measured.

    The defaults are the table's (``columns.DEFAULTS``), the rest ``_sourced``.
    """
    values = _sourced(scene, engine, model, scheme)
    return {c: values[c] if c in SOURCED else DEFAULTS[c] for c in COLUMNS}


def _sourced(scene: Scene, engine: str, model: str, scheme: str) -> Row:
    """Return the columns ``columns.SOURCED`` marks: the scene's, the engine's, the host's."""
    col, drv = scene.column, scene.drive
    return {
        "scene_id": scene.scene_id, "engine": engine, "n_beads": col.n_beads,
        "drive_kind": drv.kind, "amplitude": drv.amplitude, "omega": drv.omega,
        "Omega": scene.Omega, "b": col.b, "Gamma": scene.Gamma,
        "clip_attractive": col.clip_attractive, "length_convention": col.length_convention,
        "model": model, "scheme": scheme, "window": scene.run.window, "source": scene.source,
        "versions": package_versions(), "contact_law": col.contact_law.name,
        "tolerance": scene.run.tolerance or math.nan,
        "top_height": float(col.rest_heights(drv.kind)[-1]),
        **_regime(scene), "ramp_periods": drv.ramp_periods,
        "transient_periods": scene.run.transient_periods, "periods": scene.run.periods,
    }  # fmt: skip


def _regime(scene: Scene) -> dict[str, float]:
    """Return the scene's ``linear.regime`` (NaN where the linear column has no solution)."""
    col, drv = scene.column, scene.drive
    try:
        with np.errstate(all="ignore"):
            return linear.regime(col, drv.kind, drv.omega, drv.amplitude)
    except (np.linalg.LinAlgError, ValueError, ZeroDivisionError):
        return dict.fromkeys(REGIME, math.nan)


@cache
def package_versions() -> str:
    """Python's and the packages' versions a row depends on, as compact JSON."""
    out = {"python": platform.python_version()}
    for package in PACKAGES:
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    return json.dumps(out, separators=(",", ":"))


def check_row(row: object) -> str:
    """Why a stored row is not a well-formed result row ('' when it is)."""
    if not isinstance(row, dict):
        return "not a JSON object"
    for column, kind in COLUMN_TYPES.items():
        if column not in row:
            return f"no {column}"
        value = row[column]
        if isinstance(value, bool) and kind is not bool or not isinstance(value, kind):
            return f"{column} = {value!r} is not of type {getattr(kind, '__name__', 'number')}"
    if row["status"] not in STATUSES:
        return f"status = {row['status']!r} is not one of {', '.join(STATUSES)}"
    return ""


def rows_frame(rows: list[Row]) -> pd.DataFrame:
    """Return result rows as a table with the contract's columns first, then the engines' own."""
    frame = pd.DataFrame(rows)
    extra = [c for c in frame.columns if c not in COLUMNS]
    return frame[[c for c in COLUMNS if c in frame.columns] + extra]
