"""LAMMPS as an engine: coefficients, decks from the templates, in-process runs, extraction.

Only numbers the harness computed and enumerated choices reach a deck; no text of a scene
file is ever pasted into LAMMPS input.
"""

from __future__ import annotations

import ctypes
import math
import re
import sys
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from reference_solver.response import response_from_samples
from reference_solver.solver import schedule

from .scene import Scene

TEMPLATES = Path(__file__).resolve().parent.parent / "lammps_inputs"
REQUIRED_STYLES = (("pair", "granular"), ("pair", "gran/hertz/history"), ("fix", "wall/gran"))
SAFE_PATH = re.compile(r"^[A-Za-z0-9_./+-]+$")
PLACEHOLDER = re.compile(r"\{\{(\w+)\}\}")


class LammpsUnavailable(RuntimeError):
    """LAMMPS or a GRANULAR style it needs is missing."""


@cache
def lammps_module():
    """The ``lammps`` module, with the MPI library of the environment loaded first."""
    lib = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if lib.exists():
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
    try:
        import lammps
    except ImportError as err:
        raise LammpsUnavailable(f"the lammps Python module is not installed ({err})") from None
    return lammps


def new_instance(log: str | Path | None = None):
    """A LAMMPS instance writing its log to ``log`` (or nowhere)."""
    lammps = lammps_module()
    args = ["-screen", "none", "-nocite", "-log", str(log) if log else "none"]
    return lammps.lammps(cmdargs=args)


@cache
def lammps_info() -> dict:
    """LAMMPS version and which of the GRANULAR styles the harness needs exist."""
    lmp = new_instance()
    try:
        styles = {f"{c} {n}": bool(lmp.has_style(c, n)) for c, n in REQUIRED_STYLES}
        return {"version": str(lmp.version()), "styles": styles}
    finally:
        lmp.close()


def check_lammps() -> str:
    """The LAMMPS version; raises LammpsUnavailable when a needed style is missing."""
    info = lammps_info()
    missing = [name for name, ok in info["styles"].items() if not ok]
    if missing:
        raise LammpsUnavailable(f"LAMMPS {info['version']} lacks {', '.join(missing)}")
    return info["version"]


def lammps_coefficients(scene: Scene) -> dict:
    """LAMMPS kn and damping coefficients equal to the native contact laws.

    LAMMPS: F = sqrt(R_eff) (kn xi^1.5 + gamma m_eff dxi/dt sqrt(xi)). Native: the prefactor
    c (sqrt(R) for pairs, sqrt(2R) for the wall) times (mu xi^1.5 + alpha dxi/dt sqrt(xi)).
    Pairs: R_eff = R/2, m_eff = m/2; wall: R_eff = R, m_eff = m.
    """
    col = scene.column
    c = col.contact_prefactors(scene.drive.kind)
    m, r = col.mass, col.radius
    out = {}
    for name, prefactor, r_eff, m_eff in (("pair", c[-1], r / 2, m / 2), ("wall", c[0], r, m)):
        out[f"k_{name}"] = prefactor * col.mu / math.sqrt(r_eff)
        out[f"gamma_{name}"] = prefactor * col.alpha / (math.sqrt(r_eff) * m_eff)
    return out


def _number(x: float) -> str:
    if not math.isfinite(x):
        raise ValueError(f"non-finite number {x!r} for a LAMMPS deck")
    return repr(float(x))


@dataclass
class Deck:
    """A rendered deck: the set-up commands, the run command, and the files written."""

    setup: str
    run: str
    path: Path
    data_path: Path
    steps: int
    first_measured: int
    dt: float
    below_id: int  # atom below the top bead, 0 for the wall


def wiggle_origin(scene: Scene, dt: float) -> int:
    """Step origin of ``wiggle`` making the wall follow A cos(omega t + phase)."""
    shift = (scene.drive.phase + math.pi) / (scene.drive.omega * dt)
    steps, per_period = round(shift), round(scene.drive.period / dt)
    if abs(shift - steps) > 1e-6 or abs(scene.drive.period / dt - per_period) > 1e-6:
        raise ValueError(
            "the wall drive needs (phase + pi) / (omega dt) and the period / dt to be whole "
            'numbers of steps (use dt = "auto")'
        )
    return (-steps) % per_period


def render(scene: Scene, workdir: Path) -> Deck:
    """Write the scene's data file and deck into workdir."""
    col, drv, run = scene.column, scene.drive, scene.run
    workdir = Path(workdir).resolve()
    if not SAFE_PATH.match(str(workdir)):
        raise ValueError(f"LAMMPS work folder {workdir} has characters outside [A-Za-z0-9_./+-]")
    workdir.mkdir(parents=True, exist_ok=True)
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    wall = drv.kind == "wall"
    damped = col.alpha > 0
    if wall and drv.ramp_periods > 0:
        raise ValueError(
            "LAMMPS' wall wiggle cannot ramp the amplitude: set drive.ramp_periods = 0"
        )
    t_ramp = drv.ramp_periods * drv.period
    ramp0 = 0.0 if t_ramp > 0 else 1.0
    z_start = drv.amplitude * ramp0 * math.cos(drv.phase)
    heights = col.rest_heights(drv.kind) + z_start
    atoms = heights[1:] if wall else heights
    types = np.ones(atoms.size, int) if wall else np.r_[1, np.full(col.n_beads, 2)]
    d, side = _number(2 * col.radius), _number(6 * col.radius)
    zlo, zhi = heights[0] - 4 * col.radius - 2 * drv.amplitude, heights[-1] + 4 * col.radius
    lines = [
        "beadcol column", "", f"{atoms.size} atoms", f"{types.max()} atom types",
        f"-{side} {side} xlo xhi", f"-{side} {side} ylo yhi",
        f"{_number(zlo)} {_number(zhi)} zlo zhi", "", "Atoms # sphere", "",
    ]  # fmt: skip
    rho = _number(col.density)
    lines += [f"{i + 1} {t} {d} {rho} 0.0 0.0 {_number(z)}" for i, (t, z) in
              enumerate(zip(types, atoms, strict=True))]  # fmt: skip
    data_path = workdir / "column.data"
    data_path.write_text("\n".join(lines) + "\n")
    values = {
        "n_beads": str(col.n_beads), "scene_id": scene.scene_id, "data_file": str(data_path),
        "mass": _number(col.mass), "gravity": _number(col.gravity), "dt": _number(dt),
        "amplitude": _number(drv.amplitude), "omega": _number(drv.omega),
        "phase": _number(drv.phase), "z_start": _number(z_start), "t_ramp": _number(t_ramp),
        "period": _number(drv.period), "wall_lo": _number(-drv.amplitude),
        "skin": _number(0.2 * col.radius), "steps": str(n_end),
        "top_id": str(atoms.size), "below_id": str(atoms.size - 1),
        "limit_damping": " limit_damping" if (damped and col.clip_attractive) else "",
    }  # fmt: skip
    values.update({k: _number(v) for k, v in lammps_coefficients(scene).items()})
    values["gamma_wall_classic"] = values["gamma_wall"] if damped else "1e-300"
    if wall:
        values["wiggle_origin"] = str(wiggle_origin(scene, dt))
    flags = {"granular": scene.pair_style == "granular", "damped": damped, "ramp": t_ramp > 0,
             "below": run.separation and atoms.size > 1}  # fmt: skip
    flags["classic"] = not flags["granular"]
    text = _fill(TEMPLATES / ("wall_column.lmp" if wall else "bead_column.lmp"), flags, values)
    path = workdir / "in.lmp"
    path.write_text(text)
    setup, _, run_part = text.partition("# --- run ---\n")
    below = atoms.size - 1 if flags["below"] else 0
    return Deck(setup, run_part.strip(), path, data_path, n_end, n_trans, dt, below)


def _fill(template: Path, flags: dict, values: dict) -> str:
    out = []
    for line in template.read_text().splitlines():
        if line.startswith("?"):
            cond, _, line = line[1:].partition(" ")
            if not all(not flags[f[1:]] if f[0] == "!" else flags[f] for f in cond.split("&")):
                continue
        out.append(PLACEHOLDER.sub(lambda m: values[m.group(1)], line))
    return "\n".join(out) + "\n"


def _error_line(err: Exception, log: Path) -> str:
    """LAMMPS' own ERROR line: from the exception, else from the log."""
    text = str(err).strip()
    if "ERROR" not in text and log.exists():
        found = [ln for ln in log.read_text(errors="replace").splitlines() if "ERROR" in ln]
        text = found[-1] if found else text
    return " ".join(text.split())


def open_deck(deck: Deck, log: Path):
    """A LAMMPS instance with the deck's set-up done (everything before its run)."""
    lmp = new_instance(log)
    try:
        lmp.commands_string(deck.setup)
    except Exception:
        lmp.close()
        raise
    return lmp


def recorded(lmp, name: str, n: int) -> np.ndarray:
    """A height (m) the deck recorded at steps 0..n-1 (``zrecord`` top bead, ``zbelow``)."""
    lammps = lammps_module()
    z = np.array(lmp.numpy.extract_variable(name, vartype=lammps.LMP_VAR_VECTOR))
    if z.size != n:
        raise RuntimeError(f"LAMMPS recorded {z.size} samples of {name}, expected {n}")
    return z


def _health(z: np.ndarray, below: np.ndarray | None, radius: float, drive, dt: float) -> str:
    """What makes LAMMPS' recorded run untrustworthy ('' when nothing does).

    LAMMPS integrates absolute heights: when the drive moves a bead by less than the spacing
    of doubles at the top's height in one step, x + v dt rounds back to x and the motion is
    lost. And it has no check of its own for an overlap beyond the bead radius.
    """
    step = drive.amplitude * drive.omega * dt
    spacing = float(np.spacing(np.max(np.abs(z))))
    if step < 10 * spacing:
        return (
            f"the drive moves the beads by {step:.3g} m per step, below ten times the spacing "
            f"{spacing:.3g} m of doubles at the top's height: lost to round-off"
        )
    if below is not None and np.max(2 * radius - (z - below)) > radius:
        return "the top contact's overlap exceeded the bead radius"
    return ""


def run_lammps(scene: Scene, workdir: Path, progress: bool = False):
    """The LAMMPS engine: one row, and the top bead's z(t) when the scene asks for it."""
    from .engines import base_row

    row = base_row(scene, "lammps")
    start = time.perf_counter()
    workdir = Path(workdir) / f"lammps_{scene.scene_id}"
    log = workdir / "log.lammps"
    try:
        row["lammps_version"] = check_lammps()
        deck = render(scene, workdir)
    except (ValueError, LammpsUnavailable) as err:
        row["status"], row["message"] = "failed", str(err)
        row["wall_time_s"] = time.perf_counter() - start
        return row, None
    row["dt"], row["steps"] = deck.dt, deck.steps
    lmp = None
    try:
        lmp = open_deck(deck, log)
        lmp.command(deck.run)
        z = recorded(lmp, "zrecord", deck.steps + 1)
        below = recorded(lmp, "zbelow", deck.steps + 1) if deck.below_id else None
    except Exception as err:  # noqa: BLE001 - a LAMMPS error is a failed row
        row["status"] = "failed"
        row["message"] = f"LAMMPS: {_error_line(err, log)} (deck {deck.path})"
        row["wall_time_s"] = time.perf_counter() - start
        return row, None
    finally:
        if lmp is not None:
            lmp.close()
    row["wall_time_s"] = time.perf_counter() - start
    if not np.all(np.isfinite(z)):
        row["status"], row["message"] = "failed", f"LAMMPS: non-finite positions (deck {deck.path})"
        return row, None
    col, drv, run = scene.column, scene.drive, scene.run
    n0 = deck.first_measured
    trouble = _health(z, below, col.radius, drv, deck.dt)
    if trouble:
        row["status"], row["message"] = "failed", f"LAMMPS: {trouble} (deck {deck.path})"
        return row, None
    if run.response:
        u = z[n0:] - col.rest_heights(drv.kind)[-1]
        rr, phase, spread = response_from_samples(
            u, n0, deck.dt, drv.omega, drv.phase, drv.amplitude, run.window
        )
        row["reciprocal_response"], row["response_phase"], row["response_spread"] = (
            rr,
            phase,
            spread,
        )
    if run.separation:
        t = np.arange(n0, deck.steps + 1) * deck.dt
        if below is None:  # one bead on the wall
            xi = col.radius - (z[n0:] - drv.amplitude * np.cos(drv.omega * t + drv.phase))
        else:
            xi = 2 * col.radius - (z[n0:] - below[n0:])
        opened = np.flatnonzero(xi <= 0.0)
        row["separated"] = bool(opened.size)
        row["separation_time"] = t[opened[0]] if opened.size else math.nan
    return row, (z if run.trajectory else None)
