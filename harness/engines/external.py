"""External codes as engines: one run of input files, a record of heights, one measurement.

Every external engine (LAMMPS, LIGGGHTS, Yade, KRATOS) is an :class:`ExternalCode`: it
writes the scene's input files (``write``), runs the code on them (``simulate``), which
records the top bead's height (and the one's below) every step, and the harness checks and
measures that record as native is measured (``trouble``, ``measure_heights``). A subclass
gives ``probe`` (version and why it cannot run), ``write`` and ``simulate``, and may refuse
what it cannot express (``check``), fill its own columns (``describe``) and name the scheme a
scene runs (``scheme_of``) and the command it runs (``commands``).

Programs run through one runner (``process``).
"""

from __future__ import annotations

import io
import math
import shlex
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import ClassVar, Protocol

import numpy as np

from beadcol.harness.engines.base import Engine, Outcome, Row
from beadcol.harness.engines.process import one_line
from beadcol.harness.engines.schemes import TWIN_ENGINES, TWINS
from beadcol.harness.engines.twin import error_columns
from beadcol.harness.scene import Scene
from beadcol.reference_solver import accuracy
from beadcol.reference_solver.response import response_from_samples


def reason(express: Callable, *args) -> str:
    """Why a code cannot express something: the ValueError ``express(*args)`` raises, or ''."""
    try:
        express(*args)
    except ValueError as err:
        return str(err)
    return ""


class Inputs(Protocol):
    """What a code's input writer returns: its main file, and the run's steps and dt (s)."""

    path: Path
    steps: int
    first_measured: int
    dt: float


def trouble(z: np.ndarray, below: np.ndarray | None, scene: Scene, dt: float) -> str:
    """Return what makes recorded absolute heights untrustworthy ('' when nothing does).

    A drive step below ten times the spacing of doubles at the top's height is lost to
    round-off; an overlap beyond the bead radius is outside the contact law's range.
    """
    if not np.all(np.isfinite(z)) or (below is not None and not np.all(np.isfinite(below))):
        return "non-finite positions"
    drive_step = scene.drive.amplitude * scene.drive.omega * dt
    spacing = float(np.spacing(np.max(np.abs(z))))
    if drive_step < 10 * spacing:
        return (
            f"the drive moves the beads by {drive_step:.3g} m per step, below ten times the "
            f"spacing {spacing:.3g} m of doubles at the top's height: lost to round-off"
        )
    radius = scene.column.radius
    if below is not None and np.max(2 * radius - (z - below)) > radius:
        return "the top contact's overlap exceeded the bead radius"
    return ""


def measure_heights(row: Row, scene: Scene, dt: float, first_measured: int, z: np.ndarray,
                    below: np.ndarray | None) -> Outcome:  # fmt: skip
    """Fill the row's response and separation from the top bead's z(t_n) (m), n = 0..steps.

    below: the height (m) of the bead below the top one (None for one bead on the wall).
    Returns the outcome, with the trajectory when the scene asks for it.
    """
    col, drv, run = scene.column, scene.drive, scene.run
    n0, steps = first_measured, z.size - 1
    if run.response:
        u = z[n0:] - col.rest_heights(drv.kind)[-1]
        rr, phase, spread = response_from_samples(
            u, n0, dt, drv.omega, drv.phase, drv.amplitude, run.window
        )
        row.update(reciprocal_response=rr, response_phase=phase, response_spread=spread)
    if run.separation:
        t = np.arange(n0, steps + 1) * dt
        if below is None:  # one bead on the wall
            xi = col.radius - (z[n0:] - drv.amplitude * np.cos(drv.omega * t + drv.phase))
        else:
            xi = 2 * col.radius - (z[n0:] - below[n0:])
        opened = np.flatnonzero(xi <= 0.0)
        row["separated"] = bool(opened.size)
        row["separation_time"] = t[opened[0]] if opened.size else math.nan
    return Outcome(row, z if run.trajectory else None)


def read_numbers(path: Path, rows: int, name: str | None = None) -> np.ndarray:
    """Return a code's record: rows of numbers ('#' comments), as a 2-d array.

    RuntimeError: no such file, one much larger than rows lines of numbers can be, or text
    that is not a table of numbers (its line and what is wrong with it).
    """
    name = name or path.name
    if not path.is_file():
        raise RuntimeError(f"no record {name} written")
    size = path.stat().st_size
    if size > 400 * (rows + 1) + (1 << 16):
        raise RuntimeError(f"record {name} has {size} bytes: not {rows} lines of numbers")
    text = path.read_bytes().decode("utf-8", "replace")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # an empty record: zero rows, said below
            values = np.loadtxt(io.StringIO(text), comments="#", ndmin=2, dtype=float)
    except ValueError as err:
        why = one_line(str(err), 200)
        raise RuntimeError(f"record {name} is not a table of numbers: {why}") from None
    return values


def read_record(path: Path, steps: int, below: bool) -> tuple[np.ndarray, np.ndarray | None]:
    """Return the heights (m) a code wrote, one step a line (top, and below if recorded)."""
    values = read_numbers(path, steps + 1)
    if values.shape[0] != steps + 1:
        raise RuntimeError(f"recorded {values.shape[0]} samples, expected {steps + 1}")
    if values.shape[1] != 1 + below:
        raise RuntimeError(
            f"record {path.name} has {values.shape[1]} columns, expected {1 + below}"
        )
    return values[:, 0], (values[:, 1] if below else None)


class ExternalCode(Engine):
    """An external code run on input files written from the scene (see the module)."""

    external = True
    label: ClassVar[str] = ""  # the code's name in messages: "LIGGGHTS 3.8.0: ..."
    inputs_name: ClassVar[str] = "inputs"  # what the messages call the main input file
    timeout_s: ClassVar[float] = 3600.0  # a run longer than this is a failed row
    # the column of the code's own timing of its step loop (s), which the run writes into
    # run_seconds.txt in its folder ('' when it does not)
    loop_column: ClassVar[str] = ""

    @classmethod
    def probe(cls) -> tuple[str, str]:
        """Return (version, why the code cannot run here or '')."""
        raise NotImplementedError

    @classmethod
    def probed(cls) -> tuple[str, str]:
        """``probe``'s (version, why), never an exception: a probe that raises says why."""
        try:
            version, why = cls.probe()
        except Exception as err:  # noqa: BLE001 - a broken probe: unavailable, with its reason
            return "", f"its probe failed: {type(err).__name__}: {one_line(str(err))}"
        return str(version or ""), str(why or "")

    @classmethod
    def version(cls) -> str:
        """Return the code's version, as ``probe`` found it."""
        return cls.probed()[0]

    @classmethod
    def unavailable(cls) -> str:
        """Why the code cannot run here ('' when it can), as ``probe`` found it."""
        return cls.probed()[1]

    @classmethod
    def commands(cls) -> list[str]:
        """Return the command line the code runs as, its programs resolved (``resolve``).

        [] when it runs in beadcol's process. Rows (``engine_command``, when the engine
        declares that column) and ``versions.json`` record it.
        """
        return []

    @classmethod
    def command_text(cls) -> str:
        """``commands`` as one shell-quoted line ('' when none)."""
        return shlex.join(cls.commands())

    @classmethod
    def scheme_of(cls, scene: Scene) -> str:
        """Return the scheme the code runs on this scene (by default the class's)."""
        return cls.scheme

    def write(self, scene: Scene, folder: Path) -> Inputs:
        """Write the scene's input files into folder (ValueError: the code cannot run it)."""
        raise NotImplementedError

    def simulate(self, inputs: Inputs) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the code; the top bead's heights (m) at steps 0..n, and the one's below or None.

        RuntimeError with the reason when the run fails.
        """
        raise NotImplementedError

    def describe(self, row: Row, scene: Scene, inputs: Inputs) -> None:
        """Fill the engine's own columns (by default none)."""

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """One row, and the top bead's z(t) when the scene asks for it."""
        row = self.row(scene)
        row["engine_version"] = self.version()
        row["scheme"] = self.scheme_of(scene)
        if "engine_command" in self.columns:
            row["engine_command"] = self.command_text()
        start = time.perf_counter()  # again after the twin's runs: wall_time_s is the code's
        folder = Path(workdir).resolve() / f"{self.name}_{scene.scene_id}"

        def failed(reason: str) -> Outcome:
            row["wall_time_s"] = time.perf_counter() - start
            return self.failed(row, reason)

        why = self.lacks(scene)
        if why:
            return failed(why)
        plan = None
        twin = TWINS.get(row["scheme"])
        if scene.run.response and twin is not None:  # the step and its error, by the twin
            plan = accuracy.plan(accuracy.own_step(scene), twin)
            scene = plan.scene
            start = time.perf_counter()
        try:
            inputs = self.write(scene, folder)
        except ValueError as err:
            return failed(str(err))
        row["dt"], row["steps"] = inputs.dt, inputs.steps
        self.describe(row, scene, inputs)
        where = f"({self.inputs_name} {inputs.path})"
        try:
            z, below = self.simulate(inputs)
        except RuntimeError as err:
            version = f" {row['engine_version']}" if row["engine_version"] else ""
            return failed(f"{self.label}{version}: {' '.join(str(err).split())} {where}")
        row["wall_time_s"] = time.perf_counter() - start
        if self.loop_column:
            try:
                row[self.loop_column] = float((folder / "run_seconds.txt").read_text())
            except (OSError, ValueError, UnicodeDecodeError):  # the code's own timing: not a result
                row[self.loop_column] = math.nan
        why = trouble(z, below, scene, inputs.dt)
        if why:
            return self.failed(row, f"{self.label}: {why} {where}")
        outcome = measure_heights(row, scene, inputs.dt, inputs.first_measured, z, below)
        if plan is not None and outcome.row["status"] == "ok":
            error_columns(outcome.row, plan)
            if plan.twin.status == "ok":  # the twin at this row's step: its round-off pair
                outcome.row.update(twin_engine=TWIN_ENGINES[row["scheme"]],
                                   twin_reciprocal_response=plan.twin.reciprocal_response,
                                   twin_response_phase=plan.twin.response_phase)  # fmt: skip
        return outcome


def time_loop(engine: type[ExternalCode], scene: Scene, workdir: Path) -> dict:
    """Time one run of an external code that times its own step loop (``loop_column``).

    Returns ``seconds`` (the code's own timing of its step loop), ``cpu_seconds`` (NaN: the
    code's process is not this thread), ``steps``, ``dt`` (s), ``z_top`` (m; NaN unless the
    scene records the trajectory) and ``compare`` {``process``: the whole run, s}.
    """
    row, z = engine().run(scene, workdir)
    if row["status"] != "ok":
        raise RuntimeError(f"{engine.name}: {row['message']}")
    return {"seconds": row[engine.loop_column], "cpu_seconds": math.nan, "steps": row["steps"],
            "dt": row["dt"], "z_top": float(z[-1]) if z is not None else math.nan,
            "compare": {"process": row["wall_time_s"]}}  # fmt: skip
