"""LAMMPS decks: coefficients equal to the native law, the data file, the scripts' variables.

The decks are plain LAMMPS input scripts (``beadcol/lammps_inputs/*.lmp``), parameterised by
index variables (``-var NAME VALUE``) and choosing their commands with ``if``: ``render``
writes the data file, copies the script into the run's folder and computes the variables;
both engines run that copy with them. Only numbers the harness computed and enumerated
choices reach a deck; no text of a scene file is ever pasted into LAMMPS input.
"""

from __future__ import annotations

import math
import operator
import re
import shlex
import shutil
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path

import numpy as np

from beadcol.harness.engines.granular import coefficients
from beadcol.harness.engines.template import SAFE_PATH, number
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


def pair_style(scene: Scene) -> str:
    """Return the scene's ``[lammps] pair_style``."""
    return scene.options.get("lammps", {}).get("pair_style", PAIR_STYLES[0])


def lammps_coefficients(scene: Scene) -> dict:
    """LAMMPS' normal and damping coefficients equal to the native contact law (``granular``)."""
    return coefficients(scene.column, scene.drive.kind)


def check(scene: Scene) -> dict:
    """Return the deck's words for the law (ValueError: a law the pair style lacks, a ramp)."""
    if scene.drive.kind == "wall" and scene.drive.ramp_periods > 0:
        raise ValueError(
            "LAMMPS' wall wiggle cannot ramp the amplitude: set drive.ramp_periods = 0"
        )
    return law_words(scene.column.contact_law, pair_style(scene))


def law_words(law, style: str) -> dict:
    """Return the deck's words for a contact law under a pair style (ValueError: it lacks it).

    ``normal`` (hertz or hooke), ``damping`` ("damping MODEL", "" undamped) and
    ``classic_wall`` (a classic style's name after ``gran/``, else "").
    """
    if style in CLASSIC:
        elastic, models = CLASSIC[style]
        if law.elastic != elastic or law.damping not in models:
            raise ValueError(f"pair_style {style} expresses only the {elastic} law with "
                             f"{' or '.join(models)} damping, not {law.name}")  # fmt: skip
    if law.damped and law.damping not in DAMPING:
        raise ValueError(f"LAMMPS has no damping model for the law {law.name}")
    damping = f"damping {DAMPING[law.damping]}" if law.damped else ""
    return {"normal": law.elastic, "damping": damping,
            "classic_wall": style.removeprefix("gran/") if style in CLASSIC else ""}  # fmt: skip


VARIABLE = re.compile(r"\$\{(\w+)\}")
COMPARISON = re.compile(r"^\s*(\S+)\s*(==|!=|<=|>=|<|>)\s*(\S+)\s*$")
OPERATORS = {"==": operator.eq, "!=": operator.ne, "<": operator.lt, ">": operator.gt,
             "<=": operator.le, ">=": operator.ge}  # fmt: skip


def substitute(text: str, variables: dict) -> str:
    """Return text with each ``${name}`` replaced by its value, as LAMMPS substitutes it.

    KeyError: an undefined variable; ValueError: another form of ``$`` (``$x``, ``$(...)``),
    which the decks do not use.
    """
    if "$" in VARIABLE.sub("", text):
        raise ValueError(f"a $ other than ${{name}} in {text!r}")
    return VARIABLE.sub(lambda m: variables[m.group(1)], text)


def holds(condition: str, variables: dict) -> bool:
    """Whether an ``if`` condition of the decks holds: comparisons joined by ``&&``.

    Numbers compare as numbers, other words (``==``, ``!=``) as strings, as in LAMMPS.
    """
    out = True
    for part in substitute(condition, variables).split("&&"):
        found = COMPARISON.match(part)
        if not found:
            raise ValueError(f"if {condition!r}: only comparisons joined by && are read")
        a, op, b = found.groups()
        try:
            x, y = float(a), float(b)
        except ValueError:
            x, y = a, b
        out = out and OPERATORS[op](x, y)
    return out


def script_lines(text: str) -> list[str]:
    """Return a script's commands: continuation lines (``&``) joined, comments stripped."""
    out, pending = [], ""
    for raw in text.splitlines():
        line = pending + raw
        if line.rstrip().endswith("&"):
            pending = line.rstrip()[:-1] + " "
            continue
        pending, quote = "", ""
        for n, char in enumerate(line):
            if char == "#" and not quote:
                line = line[:n]
                break
            quote = "" if char == quote else (char if char in "\"'" and not quote else quote)
        if line.strip():
            out.append(line.rstrip())
    return out


def executed(text: str, variables: dict) -> tuple[str, str]:
    """Return the set-up and the run commands a deck executes with these variables.

    What ``lmp -in SCRIPT -var ...`` runs (``stage`` all): each ``if``'s commands when its
    condition holds (``then``, ``elif``, ``else``), variables substituted; the run commands
    follow ``label run``. The engines' record of a run (``in.lmp``); LAMMPS itself reads
    the script.
    """
    known = dict(variables)
    parts: tuple[list[str], list[str]] = ([], [])
    stage = 0

    def run(line: str) -> None:
        nonlocal stage
        words = shlex.split(line)
        if words[0] == "label":
            stage = 1 if words[1] == "run" else stage
        elif words[0] == "if":
            for command in chosen(words):
                run(command)
        elif words[0] == "jump":
            raise ValueError(f"{line!r}: a jump outside the stages")
        else:
            if words[0] == "variable" and words[2] == "index":
                known.setdefault(words[1], words[3])
            parts[stage].append(substitute(line, known).rstrip())

    def chosen(words: list[str]) -> list[str]:
        i = 1
        while True:
            if words[i + 1] != "then":
                raise ValueError(f"if {words[i]!r}: no then")
            j = next((n for n in range(i + 2, len(words)) if words[n] in ("elif", "else")),
                     len(words))  # fmt: skip
            if holds(words[i], known):
                return words[i + 2 : j]
            if j == len(words):
                return []
            if words[j] == "else":
                return words[j + 1 :]
            i = j + 1

    for line in script_lines(text):
        run(line)
    setup, run_part = ("".join(f"{line}\n" for line in part) for part in parts)
    return setup, run_part


def arguments(script: Path, variables: dict) -> list[str]:
    """LAMMPS' command-line arguments running a script: ``-in SCRIPT -var NAME VALUE ...``.

    One argument per value (a value of several words, like ``damping viscoelastic``, is
    one value of an index variable, substituted as its words; an empty one substitutes
    nothing).
    """
    out = ["-in", str(script)]
    for name, value in variables.items():
        out += ["-var", name, value]
    return out


@dataclass
class Deck:
    """A deck: the script and its variables, the commands it executes, the files written."""

    setup: str  # the set-up commands the script executes (the record in.lmp, path)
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
    script: Path = Path()  # the LAMMPS input script, copied into the run's folder
    variables: dict[str, str] = field(default_factory=dict)  # its -var values

    def arguments(self, record: str = "", here: bool = False) -> list[str]:
        """LAMMPS' arguments running the deck (``arguments``).

        record "file": the heights written to top.txt; here: the deck's files by their names,
        for a run in the deck's folder (else by absolute path).
        """
        variables = dict(self.variables)
        if record == "file" and "file" in variables:
            variables["file"] = "1"
        for name in ("data_file", "record_file"):
            if here and name in variables:
                variables[name] = Path(variables[name]).name
        return arguments(Path(self.script.name) if here else self.script, variables)

    def command(self, program: tuple[str, ...] | list[str] = ("lmp",)) -> str:
        """Return the shell command line running the deck by hand, heights written to top.txt.

        ``program``: the LAMMPS command (an MPI launcher and its program). Run it in the
        deck's folder: it names the deck's files there by name (and writes its log there).
        """
        return shlex.join([*program, *self.arguments("file", here=True)])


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


def copy_script(name: str, workdir: Path) -> Path:
    """Copy an installed LAMMPS script into the run's folder, which the run then reads.

    The folder holds everything a run by hand needs (``Deck.command``): the script, the
    data file; the installed one may change with beadcol's version.
    """
    workdir.mkdir(parents=True, exist_ok=True)
    script = workdir / name
    shutil.copyfile(TEMPLATES / name, script)
    return script


def script_variables(script: Path, values: dict) -> dict[str, str]:
    """Return the values of the variables a script substitutes, in ``values``' order.

    KeyError: one it substitutes that values lacks (``stage`` has its default, all).
    """
    names = set(VARIABLE.findall(script.read_text())) - {"stage"}
    missing = sorted(names - set(values))
    if missing:
        raise KeyError(f"{script.name} substitutes {', '.join(missing)}, not given")
    return {name: value for name, value in values.items() if name in names}


def write_record(deck: Deck, what: str) -> None:
    """Write ``deck.path`` (in.lmp): the commands the script executes, after how it was run."""
    head = (f"# beadcol: {what}: the commands {deck.script.name} executes with its variables\n"
            f"# (if commands resolved), a record; by hand:\n# {deck.command()}\n")  # fmt: skip
    deck.path.write_text(head + deck.setup + (f"# --- run ---\n{deck.run}" if deck.run else ""))


def render(scene: Scene, workdir: Path, record: str = "memory") -> Deck:
    """Write the scene's data file into workdir; the deck: its script and variables.

    record: "memory" (``fix vector``, read through the Python module) or "file" (``fix
    ave/time`` writing the step and 17 digits of each height into ``top.txt``, for an
    executable). Heights are recorded from ``first_recorded`` on (``Deck.first_recorded``).
    The commands the script executes are written to ``in.lmp`` (``executed``), a record.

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
    coef = {k: number(v) for k, v in lammps_coefficients(scene).items()}
    flag = {True: "1", False: "0"}
    values = {
        "data_file": str(data_path), "mass": number(col.mass),
        "granular": flag[pair_style(scene) == "granular"], **words,
        "limit_damping": "limit_damping" if (damped and col.clip_attractive) else "", **coef,
        # the classic wall turns gamma_n = 0 into NaN (0/0 in this LAMMPS): 1e-300 is zero force
        "gamma_wall_classic": coef["gamma_wall"] if float(coef["gamma_wall"]) else "1e-300",
        "wiggle_origin": str(wiggle_origin(scene, dt)) if wall else "",
        "wall_lo": number(-drv.amplitude), "period": number(drv.period),
        "phase_id": str(atoms.size + 1), "phase_y": phase_y,
        "drive_period": number(exact_period(drv.omega, drv.period)),
        "z_start": number(z_start), "ramp": flag[motion == "ramp"], "damped": flag[damped],
        "v_driver": number(-drv.amplitude * drv.omega * math.sin(drv.phase)),
        "ramp_steps": str(ramp_steps), "t_ramp": number(t_ramp),
        "s": f"(time/{number(t_ramp)})", "amplitude": number(drv.amplitude),
        "omega": number(drv.omega), "phase": number(drv.phase),
        "gravity": number(col.gravity), "skin": number(0.2 * r), "dt": number(dt),
        "top_id": str(atoms.size), "below": flag[below], "below_id": str(atoms.size - 1),
        "first_recorded": str(first), "steps": str(n_end),
        "record_values": "v_ztop v_zlow" if below else "v_ztop",
        "window_values": "f_record_window[1] f_record_window[2]" if below else "f_record_window",
        "file": flag[record == "file"], "record_file": str(workdir / "top.txt"),
        "rest_steps": str(n_end - ramp_steps),
    }  # fmt: skip
    script = copy_script("wall_column.lmp" if wall else "bead_column.lmp", workdir)
    variables = script_variables(script, values)
    setup, run_part = executed(script.read_text(), variables)
    deck = Deck(setup, run_part, workdir / "in.lmp", data_path, n_end, n_trans, dt,
                atoms.size - 1 if below else 0, first, motion, script, variables)  # fmt: skip
    write_record(deck, f"{col.n_beads} free beads, scene {scene.scene_id}")
    return deck
