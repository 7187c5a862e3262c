"""LAMMPS decks: coefficients equal to the native law, data file and deck from the templates.

Only numbers the harness computed and enumerated choices reach a deck; no text of a scene
file is ever pasted into LAMMPS input.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from beadcol.harness.engines.template import fill, number
from beadcol.harness.scene import Scene
from beadcol.reference_solver.solver import schedule

TEMPLATES = Path(str(resources.files("beadcol.lammps_inputs")))  # the LAMMPS input scripts
PAIR_STYLES = ("granular", "gran/hertz/history", "gran/hooke", "gran/hooke/history")
# the laws a classic pair style expresses: style -> (elastic law, damping models)
CLASSIC = {"gran/hertz/history": ("hertz", ("none", "viscoelastic")),
           "gran/hooke": ("hooke", ("none", "mass_velocity")),
           "gran/hooke/history": ("hooke", ("none", "mass_velocity"))}  # fmt: skip
# beadcol's damping models -> LAMMPS' (pair_style granular, 22Jul2025)
DAMPING = {"viscoelastic": "viscoelastic", "velocity": "velocity",
           "mass_velocity": "mass_velocity", "tsuji": "tsuji",
           "restitution": "coeff_restitution"}  # fmt: skip
SAFE_PATH = re.compile(r"^[A-Za-z0-9_./+-]+$")


def pair_style(scene: Scene) -> str:
    """Return the scene's ``[lammps] pair_style``."""
    return scene.options.get("lammps", {}).get("pair_style", PAIR_STYLES[0])


def lammps_coefficients(scene: Scene) -> dict:
    """LAMMPS' normal and damping coefficients equal to the native contact law.

    LAMMPS (pair_style granular, 22Jul2025): F = k delta (hooke) or k a delta (hertz,
    a = sqrt(R_eff delta)) plus eta times the approach speed, with eta = eta0 (velocity),
    eta0 m_eff (mass_velocity), eta0 m_eff a (viscoelastic), or alpha(e) or beta(e) times
    sqrt(m_eff F / delta) (tsuji, coeff_restitution: eta0 is e). Native: k xi^p + c xi^q
    dxi/dt. Pairs: R_eff = R/2, m_eff = m/2; wall: R_eff = R, m_eff = m. The classic styles
    take the same k and eta0 (gran/hertz/history as viscoelastic hertz, gran/hooke and
    gran/hooke/history as mass_velocity hooke).
    """
    return coefficients(scene.column, scene.drive.kind)


def coefficients(col, drive_kind: str) -> dict:
    """LAMMPS' coefficients of a column's contact law (see ``lammps_coefficients``)."""
    law = col.contact_law
    k, c = col.contact_coefficients(drive_kind)
    m, r = col.mass, col.radius
    out = {}
    for name, k_contact, c_contact, r_eff, m_eff in (("pair", k[-1], c[-1], r / 2, m / 2),
                                                       ("wall", k[0], c[0], r, m)):  # fmt: skip
        out[f"k_{name}"] = k_contact / math.sqrt(r_eff) if law.elastic == "hertz" else k_contact
        if law.damping in ("tsuji", "restitution"):
            eta = law.restitution
        elif law.damping == "viscoelastic" or not law.damped:
            eta = c_contact / (math.sqrt(r_eff) * m_eff)
        elif law.damping == "mass_velocity":
            eta = c_contact / m_eff
        else:  # velocity
            eta = c_contact
        out[f"gamma_{name}"] = eta
    return out


def check(scene: Scene) -> dict:
    """Return the deck's words for the law (ValueError: a law the pair style lacks, a ramp)."""
    if scene.drive.kind == "wall" and scene.drive.ramp_periods > 0:
        raise ValueError(
            "LAMMPS' wall wiggle cannot ramp the amplitude: set drive.ramp_periods = 0"
        )
    return law_words(scene.column.contact_law, pair_style(scene))


def law_words(law, style: str) -> dict:
    """Return the deck's words for a contact law under a pair style (ValueError: it lacks it)."""
    if style in CLASSIC:
        elastic, models = CLASSIC[style]
        if law.elastic != elastic or law.damping not in models:
            raise ValueError(f"pair_style {style} expresses only the {elastic} law with "
                             f"{' or '.join(models)} damping, not {law.name}")  # fmt: skip
    if law.damped and law.damping not in DAMPING:
        raise ValueError(f"LAMMPS has no damping model for the law {law.name}")
    damping = f" damping {DAMPING[law.damping]}" if law.damped else ""
    return {"normal": law.elastic, "damping": damping,
            "classic_wall": style.removeprefix("gran/") if style in CLASSIC else ""}  # fmt: skip


@dataclass
class Deck:
    """A rendered deck: the set-up commands, the run commands, and the files written."""

    setup: str
    run: str  # one run, or a ramp's two (its end, ``ramp_end``, switches the drive's formula)
    path: Path
    data_path: Path
    steps: int
    first_measured: int
    dt: float
    below_id: int  # atom below the top bead when it is recorded, else 0
    # the first step the run records (steps + 1 samples are returned all the same: the earlier
    # ones are copies of this step's); steps: the run records nothing, the engine reads the
    # final heights
    first_recorded: int = 0
    drive: str = ""  # how a bead drive moves the driven bead: follow or ramp


def wiggle_origin(scene: Scene, dt: float) -> int:
    """Step origin of ``wiggle`` making the wall follow A cos(omega t + phase)."""
    shift = (scene.drive.phase + math.pi) / (scene.drive.omega * dt)
    steps, per_period = round(shift), round(scene.drive.period / dt)
    if abs(shift - steps) > 1e-6 or abs(scene.drive.period / dt - per_period) > 1e-6:
        raise ValueError(
            f"LAMMPS' wall wiggle needs (phase + pi) / (omega dt) = {shift:.6g} and the period /"
            f" dt to be whole numbers of steps: give a phase that is a multiple of omega dt"
        )
    return (-steps) % per_period


def exact_period(omega: float, period: float) -> float:
    """Return a period whose 2 pi / period in double precision (fix move's w) is omega itself.

    The nearest such double to ``period`` within 4 ulps, else ``period``.
    """
    candidates = [period]
    for direction in (math.inf, -math.inf):
        p = period
        for _ in range(4):
            p = math.nextafter(p, direction)
            candidates.append(p)
    return next((p for p in candidates if 2.0 * math.pi / p == omega), period)


def ramp_end(t_ramp: float, dt: float) -> int:
    """Return the last step n whose time n dt (s), as LAMMPS computes it, is before t_ramp.

    The ramp's formula holds up to it; from step n + 1 on its factor is 1.
    """
    n = math.ceil(t_ramp / dt)
    while n > 0 and n * dt >= t_ramp:
        n -= 1
    while (n + 1) * dt < t_ramp:
        n += 1
    return n


def first_recorded(scene: Scene, n_trans: int, n_end: int) -> int:
    """Return the first step whose heights the measurement uses.

    0 for a trajectory, the first measured step for a response or a separation, else the last
    step (only the final state is checked).
    """
    run = scene.run
    if run.trajectory:
        return 0
    if run.response or run.separation:
        return n_trans
    return n_end


def render(scene: Scene, workdir: Path, record: str = "memory") -> Deck:
    """Write the scene's data file and deck into workdir.

    record: "memory" (``fix vector``, read through the Python module) or "file" (``fix
    ave/time`` writing the step and 17 digits of each height into ``top.txt``, for an
    executable). Heights are recorded from ``first_recorded`` on (``Deck.first_recorded``).

    The driven bead of an unramped bead drive follows an atom far from the column (in no
    neighbour list) turning about an axis along y by ``fix move rotate``, whose height is A
    cos(w t + phase) exactly, at any phase (``Deck.drive`` "follow"; at phase 0 its height is
    the drive formula's to the bit, its velocity to an ulp). A ramped drive ("ramp")
    evaluates its formula every step up to ``ramp_end`` (``fix move variable``), then
    follows that atom: the deck's run is two runs joined by ``pre no``.
    """
    col, drv, run = scene.column, scene.drive, scene.run
    workdir = Path(workdir).resolve()
    if not SAFE_PATH.match(str(workdir)):
        raise ValueError(f"LAMMPS work folder {workdir} has characters outside [A-Za-z0-9_./+-]")
    workdir.mkdir(parents=True, exist_ok=True)
    dt, _, _, n_trans, n_end = schedule(col, drv, run)
    wall = drv.kind == "wall"
    damped = col.contact_law.damped
    words = check(scene)
    t_ramp = drv.ramp_periods * drv.period
    ramp0 = 0.0 if t_ramp > 0 else 1.0
    z_start = drv.amplitude * ramp0 * math.cos(drv.phase)
    heights = col.rest_heights(drv.kind) + z_start
    atoms = heights[1:] if wall else heights
    types = np.ones(atoms.size, int) if wall else np.r_[1, np.full(col.n_beads, 2)]
    motion = "" if wall else ("ramp" if t_ramp > 0 else "follow")
    ramp_steps = ramp_end(t_ramp, dt) if motion == "ramp" else 0  # at most n_trans
    phase_atom = not wall  # followed from the start, or from the ramp's end
    r, d, side = col.radius, number(2 * col.radius), number(6 * col.radius)
    zlo = heights[0] - 4 * r - 2 * drv.amplitude  # (below -A, the phase atom's lowest)
    zhi = heights[-1] + 4 * r
    lines = [
        "beadcol column", "", f"{atoms.size + phase_atom} atoms",
        f"{types.max()} atom types", f"-{side} {side} xlo xhi", f"-{side} {side} ylo yhi",
        f"{number(zlo)} {number(zhi)} zlo zhi", "", "Atoms # sphere", "",
    ]  # fmt: skip
    rho = number(col.density)
    lines += [f"{i + 1} {t} {d} {rho} 0.0 0.0 {number(z)}" for i, (t, z) in
              enumerate(zip(types, atoms, strict=True))]  # fmt: skip
    # the phase atom: at (A sin(phase), 4 R, A cos(phase)), turning about the axis along y
    # through (0, 4 R, 0); 4 R from the column, beyond the pair cutoff 2 R + skin
    phase_y = number(4 * r)
    if phase_atom:
        a_x = number(drv.amplitude * math.sin(drv.phase))
        a_z = number(drv.amplitude * math.cos(drv.phase))
        lines.append(f"{atoms.size + 1} 1 {d} {rho} {a_x} {phase_y} {a_z}")
    data_path = workdir / "column.data"
    data_path.write_text("\n".join(lines) + "\n")
    below = run.separation and atoms.size > 1
    first = first_recorded(scene, n_trans, n_end)
    values = {
        "n_beads": str(col.n_beads), "scene_id": scene.scene_id, "data_file": str(data_path),
        "mass": number(col.mass), "gravity": number(col.gravity), "dt": number(dt),
        "amplitude": number(drv.amplitude), "omega": number(drv.omega),
        "phase": number(drv.phase), "z_start": number(z_start), "t_ramp": number(t_ramp),
        "s": f"(time/{number(t_ramp)})",
        "period": number(drv.period), "wall_lo": number(-drv.amplitude),
        "skin": number(0.2 * r), "steps": str(n_end),
        "top_id": str(atoms.size), "below_id": str(atoms.size - 1),
        "limit_damping": " limit_damping" if (damped and col.clip_attractive) else "",
        "v_driver": number(-drv.amplitude * drv.omega * math.sin(drv.phase)),
        "phase_id": str(atoms.size + 1),
        "drive_period": number(exact_period(drv.omega, drv.period)),
        "phase_y": phase_y, "first_recorded": str(first),
        "ramp_steps": str(ramp_steps), "rest_steps": str(n_end - ramp_steps),
        "record_values": " v_ztop v_zlow" if below else " v_ztop",
        "window_values": (" f_record_window[1] f_record_window[2]" if below
                          else " f_record_window"),
    }  # fmt: skip
    values.update({k: number(v) for k, v in lammps_coefficients(scene).items()})
    values.update(words)
    # the classic wall turns gamma_n = 0 into NaN (0/0 in this LAMMPS): 1e-300 is zero force
    values["gamma_wall_classic"] = values["gamma_wall"] if float(values["gamma_wall"]) else "1e-300"
    if wall:
        values["wiggle_origin"] = str(wiggle_origin(scene, dt))
    flags = {"granular": pair_style(scene) == "granular", "damped": damped,
             "ramp": motion == "ramp", "follow": motion == "follow", "phase": phase_atom,
             "below": below}  # fmt: skip
    flags["classic"] = not flags["granular"]
    flags["memory"], flags["file"] = record == "memory", record == "file"
    # memory: every step's heights (fix vector), from a later step through fix ave/time, or
    # none (the engine reads the final heights)
    flags["full"], flags["window"] = first == 0, 0 < first < n_end
    flags["recorded"] = record == "file" or first < n_end
    values["record_file"] = str(workdir / "top.txt")
    text = fill(TEMPLATES / ("wall_column.lmp" if wall else "bead_column.lmp"), flags, values)
    path = workdir / "in.lmp"
    path.write_text(text)
    setup, _, run_part = text.partition("# --- run ---\n")
    return Deck(setup, run_part.strip(), path, data_path, n_end, n_trans, dt,
                atoms.size - 1 if below else 0, first, motion)  # fmt: skip
