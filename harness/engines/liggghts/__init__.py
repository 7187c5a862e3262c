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
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from beadcol.harness.engines import schemes
from beadcol.harness.engines.external import ExternalCode, read_numbers
from beadcol.harness.engines.lammps.deck import SAFE_PATH, coefficients
from beadcol.harness.engines.process import (
    TransientProbe,
    ask,
    failure,
    probe_cache,
    resolve,
    run_code,
)
from beadcol.harness.engines.template import fill, number
from beadcol.harness.scene import Scene
from beadcol.reference_solver.params import Column, ContactLaw
from beadcol.reference_solver.solver import schedule

TEMPLATE = Path(str(resources.files(__package__) / "templates" / "column.lig"))
EXECUTABLE = "liggghts"
LAWS = ("Hertz with none, viscoelastic, restitution or tsuji damping; Hooke with none or "
        "a constant dashpot (velocity, mass_velocity, tsuji, restitution)")  # fmt: skip


@probe_cache
def _probe() -> tuple[str, str]:
    """Return (version, why it cannot run) of the ``liggghts`` executable.

    A probe that a signal or its time limit ended twice is not cached (``probe_cache``).
    """
    path = shutil.which(EXECUTABLE)
    if path is None:
        return "", f"{EXECUTABLE}: command not found (apt-get install liggghts)"
    try:
        done = ask([path, "-log", "none", "-h"])
    except TransientProbe:
        raise
    except RuntimeError as err:
        return "", str(err)
    found = re.search(r"LIGGGHTS \(Version LIGGGHTS-PUBLIC ([\w.]+)", done.output)
    if not found:
        said = done.last_lines()
        return "", (f"{path}: no LIGGGHTS-PUBLIC banner in its -h output ({done.status}"
                    + (f": {said})" if said else ", no output)"))  # fmt: skip
    missing = [s for s in ("mesh/surface", "move/mesh", "wall/gran") if s not in done.output]
    if missing:
        return found.group(1), f"LIGGGHTS {found.group(1)} lacks {', '.join(missing)}"
    return found.group(1), ""


def _restitution_for(c: float, k: float, m_eff: float) -> float:
    """Return e whose LIGGGHTS ``hertz`` damping sqrt(5) |beta(e)| sqrt(k m*) is c (ValueError)."""
    beta = c / math.sqrt(5.0 * k * m_eff)
    if beta == 0.0:  # no damping (e = 1): LIGGGHTS' restitution 1
        return 1.0
    if not 0.0 < beta < 1.0:
        raise ValueError(f"LIGGGHTS' model hertz cannot damp this much (beta = {beta:.6g} >= 1)"
                         if beta >= 1.0 else f"negative damping (beta = {beta:.6g})")  # fmt: skip
    return math.exp(-beta * math.pi / math.sqrt(1.0 - beta * beta))


def law_values(col: Column, drive_kind: str) -> dict:
    """Return the deck's words and numbers for the law (ValueError: LIGGGHTS lacks it).

    Type 1 is the beads', type 2 the wall's; per-type-pair matrices are row-major 2 x 2.
    """
    law: ContactLaw = col.contact_law
    q = law.damping_exponent
    m, r = col.mass, col.radius
    k, c = col.contact_coefficients(drive_kind)
    k_pair, k_wall, c_pair, c_wall = k[-1], law.k_wall, c[-1], law.c_wall
    out = {"absolute": "", "limit": " limitForce on" if col.clip_attractive else ""}
    flags = {"hertz": False, "stiffness": False, "damped": law.damped, "hard": False}

    def matrix(pair: float, wall: float) -> str:
        return " ".join(number(x) for x in (pair, wall, wall, pair))

    if law.elastic == "hertz" and q in (None, 0.5):
        coef = coefficients(col, "wall")
        out.update(model="hertz/stiffness", gamma_name="gamman", gamma_name_t="gammat",
                   k_n=matrix(coef["k_pair"], coef["k_wall"]),
                   gamma_n=matrix(coef["gamma_pair"], coef["gamma_wall"]))  # fmt: skip
        flags["stiffness"] = True
    elif law.elastic == "hertz" and q == 0.25:
        y_pair = 0.75 * k_pair / math.sqrt(0.5 * r)  # Y* of two beads (Pa)
        y_wall = 0.75 * k_wall / math.sqrt(r)
        young = 2.0 * y_pair  # nu = 0: Y* = Y / 2 between beads, Y Y_w / (Y + Y_w) on the wall
        if not y_wall < young:
            raise ValueError("LIGGGHTS' model hertz cannot make the wall this stiff "
                             f"(wall Y* {y_wall:.6g} Pa >= bead Y {young:.6g} Pa)")  # fmt: skip
        young_wall = young * y_wall / (young - y_wall)
        e_pair = _restitution_for(c_pair, k_pair, 0.5 * m)
        e_wall = _restitution_for(c_wall, k_wall, m) if c_wall > 0 else e_pair
        out.update(model="hertz", young=f"{number(young)} {number(young_wall)}",
                   poisson="0.0 0.0", restitution=matrix(e_pair, e_wall))  # fmt: skip
        flags["hertz"] = True
        flags["hard"] = max(young, young_wall) > 1e9
    elif law.elastic == "hooke" and q in (None, 0.0):
        absolute = law.damping == "velocity"
        g_pair, g_wall = (c_pair, c_wall) if absolute else (c_pair / (0.5 * m), c_wall / m)
        out.update(model="hooke/stiffness", k_n=matrix(k_pair, k_wall),
                   gamma_n=matrix(g_pair, g_wall),
                   gamma_name="gamman_abs" if absolute else "gamman",
                   gamma_name_t="gammat_abs" if absolute else "gammat",
                   absolute=" absolute_damping on" if absolute else "")  # fmt: skip
        flags["stiffness"] = True
    else:
        raise ValueError(f"LIGGGHTS expresses {LAWS}, not {law.name}")
    return out | {"_flags": flags}


@dataclass
class Deck:
    """A rendered LIGGGHTS deck and what reading its output needs (heights in m)."""

    path: Path
    steps: int
    first_measured: int
    dt: float
    below_id: int  # atom below the top bead, 0 when not recorded
    z_rest_top: float
    z_rest_below: float
    u_start: float  # every bead's displacement from rest in the data file


def render(scene: Scene, workdir: Path) -> Deck:
    """Write the scene's data file, wall mesh and deck into workdir (ValueError: cannot)."""
    col, drv, run = scene.column, scene.drive, scene.run
    workdir = Path(workdir).resolve()
    if not SAFE_PATH.match(str(workdir)):
        raise ValueError(f"LIGGGHTS work folder {workdir} has characters outside [A-Za-z0-9_./+-]")
    workdir.mkdir(parents=True, exist_ok=True)
    values = law_values(col, drv.kind)
    flags = values.pop("_flags")
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    wall = drv.kind == "wall"
    z_start = drv.amplitude * math.cos(drv.phase)
    rest = col.rest_heights(drv.kind)
    heights = rest + z_start
    atoms, rest_atoms = (heights[1:], rest[1:]) if wall else (heights, rest)
    side = 3 * col.radius
    lines = [
        "beadcol column", "", f"{atoms.size} atoms", "2 atom types",
        f"{number(-side)} {number(side)} xlo xhi", f"{number(-side)} {number(side)} ylo yhi",
        f"{number(heights[0] - 2 * col.radius - 2 * drv.amplitude)} "
        f"{number(heights[-1] + 4 * col.radius)} zlo zhi", "", "Atoms", "",
    ]  # fmt: skip
    d, rho = number(2 * col.radius), number(col.density)
    lines += [f"{i + 1} 1 {d} {rho} 0.0 0.0 {number(z)}" for i, z in enumerate(atoms)]
    data_path = workdir / "column.data"
    data_path.write_text("\n".join(lines) + "\n")
    mesh_path = workdir / "floor.stl"
    s, z0 = number(2 * col.radius), number(z_start)
    mesh_path.write_text(
        "solid floor\n  facet normal 0 0 1\n    outer loop\n"
        f"      vertex -{s} -{s} {z0}\n      vertex {s} -{s} {z0}\n      vertex 0 {s} {z0}\n"
        "    endloop\n  endfacet\nendsolid floor\n"
    )
    below = run.separation and atoms.size > 1
    record = workdir / "top.txt"
    values |= {
        "n_beads": str(col.n_beads), "scene_id": scene.scene_id,
        "driver": "vibrating wall" if wall else "driven bottom bead (atom 1)",
        "data_file": str(data_path), "mesh_file": str(mesh_path),
        "amplitude": number(drv.amplitude), "omega": number(drv.omega),
        "phase": number(drv.phase), "dt": number(dt), "z_start": number(z_start),
        "v_start": number(-drv.amplitude * drv.omega * math.sin(drv.phase)),
        "gravity": number(col.gravity), "skin": number(0.2 * col.radius),
        "top_id": str(atoms.size), "below_id": str(atoms.size - 1),
        "z_rest_top": number(rest_atoms[-1]),
        "z_rest_below": number(rest_atoms[-2] if atoms.size > 1 else 0.0),
        "record_file": str(record), "steps": str(n_end),
    }  # fmt: skip
    flags |= {"wall": wall, "bead": not wall, "below": below}
    path = workdir / "in.liggghts"
    path.write_text(fill(TEMPLATE, flags, values))
    return Deck(path, n_end, n_trans, dt, atoms.size - 1 if below else 0, float(rest_atoms[-1]),
                float(rest_atoms[-2]) if below else 0.0, z_start)  # fmt: skip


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

    @classmethod
    def probe(cls) -> tuple[str, str]:
        """LIGGGHTS' version, from its banner, and why it cannot run ('' when it can)."""
        return _probe()

    @classmethod
    def scheme_of(cls, scene: Scene) -> str:
        """Return the mesh wall's secant scheme, or native's for a bead moved as in LAMMPS."""
        return cls.scheme if scene.drive.kind == "wall" else schemes.VERLET

    @classmethod
    def check(cls, scene: Scene) -> None:
        """Refuse a ramped drive and a law LIGGGHTS does not express."""
        if scene.drive.ramp_periods > 0:
            raise ValueError(
                "the LIGGGHTS deck does not ramp the drive: set drive.ramp_periods = 0"
            )
        law_values(scene.column, scene.drive.kind)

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
