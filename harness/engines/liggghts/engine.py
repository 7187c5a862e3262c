"""LIGGGHTS-PUBLIC as an engine: its own deck, the executable ``liggghts``, the same measurement.

The deck (``templates/column.lig``) holds only what the scene needs. The law is beadcol's,
expressed by one of LIGGGHTS' normal models (R*, m*: R/2, m/2 for a pair of beads, R, m on
the wall):

- ``hertz/stiffness``: F = sqrt(R* xi) (k_n xi + m* gamma_n dxi/dt), Hertz with ``none`` or
  ``viscoelastic`` damping: k_n = k / sqrt(R*), gamma_n = c / (m* sqrt(R*));
- ``hertz``: F = 4/3 Y* sqrt(R* xi) xi + 2 sqrt(5/6) |beta| sqrt(2 Y* sqrt(R* xi) m*) dxi/dt,
  beta = ln e / sqrt(ln^2 e + pi^2): Hertz with damping c xi^(1/4) (``restitution``,
  ``tsuji``). Poisson's ratios 0, Young's moduli Y (beads) and Y_w (wall type) with
  Y* = 4/3 k / sqrt(R*), and per contact type the e whose beta gives c (for
  ``restitution`` the scene's e);
- ``hooke/stiffness``: F = k_n xi + m* gamma_n dxi/dt (``mass_velocity``), with
  ``absolute_damping on`` F = k_n xi + gamma_n dxi/dt (``velocity``), or undamped.

``limitForce on`` clips attractive forces (``clip_attractive``). The wall is a one-triangle
mesh moved by ``fix move/mesh linear/variable`` with the secant velocity, so that it is at
the drive's height at every step, and that velocity enters the damping of the wall contact
(the native twin ``native-secant``); the driven bead moves by ``fix move variable`` as in
LAMMPS (the native scheme). ``${var}`` prints 15 digits: the deck prints displacements from
rest.
"""

from __future__ import annotations

import math
import re
import resource
import shutil
import time
from pathlib import Path

import numpy as np

from beadcol.harness.engines import schemes
from beadcol.harness.engines.external import ExternalCode, read_numbers, reason
from beadcol.harness.engines.liggghts.inputs import LAWS, Deck, law_values, render
from beadcol.harness.engines.process import (
    ask_banner,
    failure,
    probe_cache,
    resolve,
    run_code,
)
from beadcol.harness.scene import Scene

EXECUTABLE = "liggghts"


@probe_cache
def _probe() -> tuple[str, str]:
    """Return (version, why it cannot run) of the ``liggghts`` executable.

    A probe that a signal or its time limit ended twice is not cached (``probe_cache``).
    """
    path = shutil.which(EXECUTABLE)
    if path is None:
        return "", f"{EXECUTABLE}: command not found (apt-get install liggghts)"
    done, found, why = ask_banner(
        [path, "-log", "none", "-h"],
        r"LIGGGHTS \(Version LIGGGHTS-PUBLIC ([\w.]+)",
        "LIGGGHTS-PUBLIC",
    )
    if not found:
        return "", why
    missing = [s for s in ("mesh/surface", "move/mesh", "wall/gran") if s not in done.output]
    if missing:
        return found.group(1), f"LIGGGHTS {found.group(1)} lacks {', '.join(missing)}"
    return found.group(1), ""


def run_deck(deck: Deck, timeout_s: float) -> None:
    """Run liggghts on the deck in its folder (RuntimeError: why it failed)."""
    folder = deck.path.parent
    (folder / "top.txt").unlink(missing_ok=True)
    # (not -screen none: LIGGGHTS 3.8.0 then crashes reading the mesh)
    command = [*resolve([EXECUTABLE]), "-in", deck.path.name, "-log", "log.liggghts", "-echo",
               "none"]  # fmt: skip
    why = failure(run_code(command, folder, timeout_s, "screen.txt"), "ERROR")
    if why:
        raise RuntimeError(why)


def read_heights(deck: Deck) -> tuple[np.ndarray, np.ndarray | None]:
    """Return the heights (m) of the deck's record: printed displacements from rest, steps 1..n."""
    u = read_numbers(deck.path.parent / "top.txt", deck.steps)
    columns = 1 + bool(deck.below_id)
    if u.shape[1] != columns:
        raise RuntimeError(f"record top.txt has {u.shape[1]} columns, expected {columns}")
    u = np.vstack([np.full((1, u.shape[1]), deck.u_start), u])  # step 0: the data file
    if u.shape[0] != deck.steps + 1:
        raise RuntimeError(f"recorded {u.shape[0]} samples, expected {deck.steps + 1}")
    below = u[:, 1] + deck.z_rest_below if deck.below_id else None
    return u[:, 0] + deck.z_rest_top, below


class LiggghtsEngine(ExternalCode):
    """LIGGGHTS-PUBLIC, the executable ``liggghts`` on a deck of its own."""

    name = "liggghts"
    description = "LIGGGHTS-PUBLIC (executable liggghts)"
    scheme = schemes.SECANT
    label = "LIGGGHTS"
    inputs_name = "deck"
    columns = ("liggghts_model", "engine_command")

    @staticmethod
    def time_run(scene: Scene, workdir: Path, **options) -> dict:
        """Time one run of the scene (the speed study): ``time_run`` below."""
        return time_run(scene, workdir, **options)

    probe = staticmethod(_probe)

    @classmethod
    def scheme_of(cls, scene: Scene) -> str:
        """Return the mesh wall's secant scheme, or native's for a bead moved as in LAMMPS."""
        return cls.scheme if scene.drive.kind == "wall" else schemes.VERLET

    @classmethod
    def lacks(cls, scene: Scene) -> str:
        """Why LIGGGHTS cannot express the scene: a ramped drive, a law it lacks."""
        if scene.drive.ramp_periods > 0:
            return "the LIGGGHTS deck does not ramp the drive: set drive.ramp_periods = 0"
        return reason(law_values, scene.column, scene.drive.kind)

    @classmethod
    def commands(cls) -> list[str]:
        """Return the executable, resolved on PATH."""
        return resolve([EXECUTABLE])

    @classmethod
    def info(cls) -> list[str]:
        """Return the executable and the laws it expresses."""
        return [f"runs: {cls.command_text()}", f"laws: {LAWS}"]

    def write(self, scene: Scene, folder: Path) -> Deck:
        """Write the deck, data file and wall mesh (``render``)."""
        return render(scene, folder)

    def describe(self, row, scene: Scene, inputs: Deck) -> None:
        """Fill the LIGGGHTS normal model the deck uses."""
        row["liggghts_model"] = law_values(scene.column, scene.drive.kind)["model"]

    def simulate(self, inputs: Deck) -> tuple[np.ndarray, np.ndarray | None]:
        """Run liggghts on the deck; the recorded heights (m) at steps 0..n."""
        run_deck(inputs, self.timeout_s)
        return read_heights(inputs)


_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps", re.M)
# LIGGGHTS' breakdown: Pair, Neigh, Comm, Outpt and Other (the fixes: integration, the drive,
# the mesh and the recording)
_SECTION = re.compile(r"^(\w+)\s+time \(%\) = (\S+) \((\S+)\)", re.M)


def time_run(scene: Scene, workdir: Path, record: bool = True) -> dict:
    """Time one LIGGGHTS run of the scene's deck, for the speed study.

    record: keep the deck's recording of the top bead (``fix print`` every step), as the
    engine runs it. Returns ``seconds`` (LIGGGHTS' own loop time), ``cpu_seconds`` (the
    process', set-up included), ``steps``, ``dt`` (s), ``z_top`` (the top bead's final
    height, m; NaN without recording), ``compare`` {``process``: the whole run, s} and
    ``breakdown`` (LIGGGHTS' loop time and the fraction of each section of its log).
    """
    deck = render(scene, Path(workdir) / f"liggghts_{scene.scene_id}")
    if not record:
        text = deck.path.read_text()
        deck.path.write_text(re.sub(r"^fix\s+record\s.*\n", "", text, flags=re.M))
    start = time.perf_counter()
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run_deck(deck, LiggghtsEngine.timeout_s)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    process = time.perf_counter() - start
    log = (deck.path.parent / "log.liggghts").read_text(errors="replace")
    loops = _LOOP.findall(log)
    if not loops:
        raise RuntimeError(f"no 'Loop time' line in {deck.path.parent / 'log.liggghts'}")
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    z_top = float(read_heights(deck)[0][-1]) if record else math.nan
    tail = log[log.rfind("Loop time of") :]
    breakdown = {"loop_seconds": float(loops[-1][0])} | {
        f"{name.lower()}_fraction": float(percent) / 100.0
        for name, _, percent in _SECTION.findall(tail)
    }  # fmt: skip
    return {"seconds": float(loops[-1][0]), "cpu_seconds": cpu, "steps": deck.steps,
            "dt": deck.dt, "z_top": z_top, "compare": {"process": process},
            "breakdown": breakdown}  # fmt: skip
