"""LAMMPS executables as engines: the LAMMPS a user has (any build, any version, MPI).

Each is named in an engines file (``beadcol --engines FILE``, or the environment variable
``BEADCOL_ENGINES``)::

    [engine.lmp2021]
    kind = "lammps-executable"
    command = ["lmp"]                 # or ["mpirun", "--allow-run-as-root", "-np", "2", "lmp"]
    timeout_s = 600                   # optional

It runs the in-process engine's deck, the shipped script with the scene's variables
(``-in SCRIPT -var NAME VALUE ...``, the row's ``lammps_command``), recording the top bead
with ``fix ave/time`` to a file at 17 digits, by the command (its programs resolved,
``process.resolve``) in the deck's own folder, and measures the heights with the same
code. Its version is read from the executable's own output. A name taken by a built-in or a
plug-in, and a time limit that is not a finite number of seconds in (0, 1e7], are refused
when the file is read.
"""

from __future__ import annotations

import re
import shlex
from datetime import datetime
from pathlib import Path

import numpy as np

from beadcol.harness.engines.external import read_numbers
from beadcol.harness.engines.lammps.engine import LammpsEngine
from beadcol.harness.engines.lammps.inputs import Deck
from beadcol.harness.engines.process import (
    ask_banner,
    failure,
    one_line,
    probe_cache,
    resolve,
    run_code,
)
from beadcol.harness.engines.registry import command_of, timeout_of
from beadcol.harness.reader import InputError

KEYS = {"kind", "command", "timeout_s"}

BANNER = r"Large-scale Atomic/Molecular Massively Parallel Simulator - ([^\n]*)"


@probe_cache
def _probe(command: tuple[str, ...]) -> tuple[str, str]:
    """Return (version, why it cannot run) of a LAMMPS command line, asked with ``-h``.

    Why it cannot quotes the command's own last lines of output when it is not LAMMPS; a
    probe that a signal or its time limit ended twice is not cached (``probe_cache``).
    """
    shown = shlex.join(command)
    done, banner, why = ask_banner([*command, "-h"], BANNER, "LAMMPS")
    if not banner:
        return "", why
    date = banner.group(1)[:11].strip()
    try:
        version = datetime.strptime(date, "%d %b %Y").strftime("%Y%m%d")
    except ValueError:
        return "", f"{shown}: a LAMMPS banner whose date does not read: {one_line(date, 80)!r}"
    text = done.output
    missing = [s for s in ("granular", "wall/gran") if not re.search(rf"\b{re.escape(s)}\b", text)]
    if missing:
        return version, f"LAMMPS {version} at {command[0]} lacks {', '.join(missing)} (GRANULAR)"
    return version, ""


class LammpsExecutable(LammpsEngine):
    """A LAMMPS executable, named in an engines file; subclassed once per named command."""

    description = "a LAMMPS executable"
    options = LammpsEngine.options
    columns = (*LammpsEngine.columns, "engine_command")
    record = "file"
    command: tuple[str, ...] = ()
    timeout_s: float = 3600.0
    time_run = impact = None  # LammpsEngine's run the library, not an executable

    @classmethod
    def configure(cls, name: str, spec: dict, where: str) -> type[LammpsExecutable]:
        """Return the engine an engines file's ``[engine.NAME]`` table names (InputError)."""
        if set(spec) - KEYS:
            raise InputError(f"{where}: allowed keys are {', '.join(sorted(KEYS))}")
        command, timeout = command_of(spec, where), timeout_of(spec, where)
        return type(f"LammpsExecutable_{name}", (cls,), {
            "name": name, "command": command, "timeout_s": timeout,
            "description": f"LAMMPS executable: {' '.join(command)}",
        })  # fmt: skip

    @classmethod
    def probe(cls) -> tuple[str, str]:
        """Return the executable's version date, from its banner, and why it cannot run."""
        return _probe(cls.command)

    @classmethod
    def commands(cls) -> list[str]:
        """Return the command line, its program (and an MPI launcher's program) resolved."""
        return resolve(cls.command)

    @classmethod
    def lammps_program(cls) -> list[str]:
        """Return the LAMMPS command of ``lammps_command``: the command line, resolved."""
        return cls.commands()

    @classmethod
    def info(cls) -> list[str]:
        """Return the command line, as given and as resolved."""
        return [f"command: {shlex.join(cls.command)}", f"runs: {cls.command_text()}"]

    def simulate(self, deck: Deck) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the executable on the deck; the heights it printed."""
        folder = deck.path.parent
        record = folder / "top.txt"
        record.unlink(missing_ok=True)
        # the row's lammps_command (Deck.command), in the folder; its log is log.lammps there
        command = [*self.commands(), *deck.arguments("file", here=True)]
        done = run_code(command, folder, self.timeout_s, "screen.txt")
        why = failure(done, "ERROR")
        if why:
            raise RuntimeError(why)
        return read_heights(record, deck.steps, deck.first_recorded, bool(deck.below_id))


def read_heights(record: Path, steps: int, first: int,
                 below: bool) -> tuple[np.ndarray, np.ndarray | None]:  # fmt: skip
    """Return the heights (m) at steps 0..steps a deck wrote with ``file`` 1 (``top.txt``).

    fix ave/time writes the step, then the top bead's height (and the one's below), from
    step ``first`` on; the earlier samples are copies of that step's. RuntimeError: a record
    of other steps or columns.
    """
    expected = np.arange(first, steps + 1)
    values = read_numbers(record, expected.size)
    if values.shape[0] != expected.size or not np.array_equal(values[:, 0], expected):
        raise RuntimeError(f"recorded {values.shape[0]} samples, expected {expected.size}")
    columns = 2 + below
    if values.shape[1] != columns:
        raise RuntimeError(f"record top.txt has {values.shape[1]} columns, expected {columns}")
    z = np.empty((steps + 1, values.shape[1] - 1))
    z[first:] = values[:, 1:]
    z[:first] = values[0, 1:]
    return z[:, 0], (z[:, 1] if below else None)
