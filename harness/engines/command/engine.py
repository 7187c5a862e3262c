"""A program in any language as an engine: ``kind = "command"`` of an engines file.

::

    [engine.mycode]
    kind = "command"
    command = ["/path/to/mycode"]        # beadcol appends: input.json output.txt
    scheme = "velocity-verlet-lammps"    # one of schemes.SCHEMES: its native twin checks it
    timeout_s = 600                      # optional (s)

Per row beadcol writes ``input.json`` (``protocol``: the resolved scene in SI units) into the
row's folder ``NAME_SCENEID/`` and runs ``command input.json output.txt`` there
(``process.run_code``: its own process group, the time limit, output bounded into
``screen.txt``). The program writes ``output.txt``: optional header lines starting with
``#`` (``# code NAME VERSION`` gives the row's ``engine_version``), then one line
``STEP Z_TOP [Z_BELOW]`` per recorded step (heights in m above the driver's rest level, every
digit), which beadcol measures as every code's record. A missing command, a crash (exit
status, the last lines of output), a time-out and a record that does not read (missing,
garbage, rows or columns other than the input's, non-finite numbers, other steps) are
failed rows. The declared scheme is a promise: the native twin of that scheme sets the step,
the run's length and the error estimate, and the pair is held to round-off.
"""

from __future__ import annotations

import shlex
import shutil
from pathlib import Path
from typing import ClassVar

import numpy as np

from beadcol.harness.engines.base import Outcome
from beadcol.harness.engines.external import ExternalCode
from beadcol.harness.engines.process import one_line, resolve, run_code
from beadcol.harness.engines.protocol import (
    INPUT,
    OUTPUT,
    Inputs,
    code_line,
    read_output,
    write_inputs,
)
from beadcol.harness.engines.registry import command_of, timeout_of
from beadcol.harness.engines.schemes import SCHEMES
from beadcol.harness.reader import InputError
from beadcol.harness.scene import Scene

KEYS = ("command", "kind", "scheme", "timeout_s")


def scheme_of_table(spec: dict, where: str) -> str:
    """Return an engines file table's ``scheme``: an id of ``schemes.SCHEMES`` (InputError)."""
    known = ", ".join(SCHEMES)
    if "scheme" not in spec:
        raise InputError(f"{where}.scheme: missing: the scheme the code runs, one of {known}")
    scheme = spec["scheme"]
    if not isinstance(scheme, str) or scheme not in SCHEMES:
        got = one_line(repr(scheme), 60)
        raise InputError(f"{where}.scheme: {got} is not a scheme beadcol knows ({known})")
    return scheme


class CommandEngine(ExternalCode):
    """A program named in an engines file, fed ``input.json``; subclassed once per table."""

    name = "command"  # the kind's; each table's engine takes the table's name
    description = "a program in any language (kind = 'command')"
    columns = ("engine_command",)
    inputs_name = "input"
    command: ClassVar[tuple[str, ...]] = ()
    code_version = ""  # the ``# code NAME VERSION`` of the last record read ('' if none)

    @classmethod
    def configure(cls, name: str, spec: dict, where: str) -> type[CommandEngine]:
        """Return the engine an engines file's ``[engine.NAME]`` table names (InputError)."""
        unknown = sorted(set(spec) - set(KEYS))
        if unknown:
            raise InputError(f"{where}.{unknown[0]}: unknown key (allowed keys are "
                             f"{', '.join(KEYS)})")  # fmt: skip
        command, timeout = command_of(spec, where), timeout_of(spec, where)
        scheme = scheme_of_table(spec, where)
        return type(f"CommandEngine_{name}", (cls,), {
            "name": name, "label": name, "command": command, "timeout_s": timeout,
            "scheme": scheme, "description": f"command: {shlex.join(command)} ({scheme})",
        })  # fmt: skip

    @classmethod
    def probe(cls) -> tuple[str, str]:
        """Return ('', why the program cannot run): a program not found or not executable.

        The version comes from the program's record (``# code NAME VERSION``) when it runs.
        """
        program = cls.command[0] if cls.command else ""
        if not program or shutil.which(program) is None:
            return "", f"{program}: command not found (or not executable)"
        return "", ""

    @classmethod
    def commands(cls) -> list[str]:
        """Return the command line, its program resolved (the input and output names follow)."""
        return resolve(cls.command)

    @classmethod
    def info(cls) -> list[str]:
        """Return the command line, as given and as resolved, and the scheme it declares."""
        return [f"command: {shlex.join(cls.command)}",
                f"runs: {cls.command_text()} {INPUT} {OUTPUT}",
                f"scheme: {cls.scheme}"]  # fmt: skip

    def write(self, scene: Scene, folder: Path) -> Inputs:
        """Write the scene's ``input.json`` into folder (``protocol.write_inputs``)."""
        return write_inputs(scene, folder, self.scheme)

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """Run as the base does; ``engine_version`` from the record's ``# code`` line."""
        self.code_version = ""
        outcome = super().run(scene, workdir, progress)
        if self.code_version:
            outcome.row["engine_version"] = self.code_version
        return outcome

    def simulate(self, inputs: Inputs) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the command on the input; the heights (m) it recorded at steps 0..n."""
        folder = inputs.path.parent
        record = folder / OUTPUT
        record.unlink(missing_ok=True)
        done = run_code([*self.commands(), INPUT, OUTPUT], folder, self.timeout_s, "screen.txt")
        if done.returncode != 0:
            raise RuntimeError(f"{done.status}: {done.last_lines() or 'no output'}")
        self.code_version = code_line(record)
        return read_output(record, inputs)
