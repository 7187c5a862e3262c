"""LAMMPS as an engine: coefficients, decks (the installed scripts), in-process runs, extraction.

Only numbers the harness computed and enumerated choices reach a deck; no text of a scene
file is ever pasted into LAMMPS input.
"""

from __future__ import annotations

import ctypes
import sys
from functools import cache
from pathlib import Path

import numpy as np

from beadcol.harness.engines.base import Row
from beadcol.harness.engines.external import ExternalCode
from beadcol.harness.engines.lammps.deck import (
    PAIR_STYLES,
    Deck,
    check,
    lammps_coefficients,
    render,
)
from beadcol.harness.scene import OptionSection, Scene

__all__ = ["PAIR_STYLES", "Deck", "LammpsEngine", "lammps_coefficients", "render", "run_deck"]
REQUIRED_STYLES = (("pair", "granular"), ("pair", "gran/hertz/history"), ("fix", "wall/gran"))


class LammpsUnavailable(RuntimeError):
    """LAMMPS or a GRANULAR style it needs is missing."""


@cache
def lammps_module():
    """Return the ``lammps`` module, with the MPI library of the environment loaded first."""
    lib = Path(sys.prefix) / "lib" / "libmpi.so.12"
    if lib.exists():
        ctypes.CDLL(str(lib), mode=ctypes.RTLD_GLOBAL)
    try:
        import lammps
    except ImportError as err:
        raise LammpsUnavailable(f"the lammps Python module is not installed ({err})") from None
    return lammps


def new_instance(log: str | Path | None = None, variables: dict[str, str] | None = None):
    """Return a new LAMMPS instance writing its log to ``log`` (or nowhere).

    ``variables``: index variables, given as on the command line (``-var NAME VALUE``).
    """
    lammps = lammps_module()
    args = ["-screen", "none", "-nocite", "-log", str(log) if log else "none"]
    for name, value in (variables or {}).items():
        args += ["-var", name, value]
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
    """Return the LAMMPS version; raise LammpsUnavailable when a needed style is missing."""
    info = lammps_info()
    missing = [name for name, ok in info["styles"].items() if not ok]
    if missing:
        raise LammpsUnavailable(f"LAMMPS {info['version']} lacks {', '.join(missing)}")
    return info["version"]


def _error_line(err: Exception, log: Path) -> str:
    """LAMMPS' own ERROR line: from the exception, else from the log."""
    text = str(err).strip()
    if "ERROR" not in text and log.exists():
        found = [ln for ln in log.read_text(errors="replace").splitlines() if "ERROR" in ln]
        text = found[-1] if found else text
    return " ".join(text.split())


def open_deck(deck: Deck, log: Path):
    """Return a LAMMPS instance with the deck's set-up done (everything before its run).

    The instance reads the deck's script with its variables and ``stage`` setup (the script
    jumps to its end before the run commands).
    """
    lmp = new_instance(log, deck.variables | {"stage": "setup"})
    try:
        lmp.file(str(deck.script))
    except Exception:
        lmp.close()
        raise
    return lmp


def run_deck(lmp, deck: Deck) -> None:
    """Run the deck's run commands on an instance ``open_deck`` set up (``stage`` run)."""
    lmp.command("variable stage delete")
    lmp.command("variable stage index run")
    lmp.file(str(deck.script))


def recorded(lmp, name: str, n: int) -> np.ndarray:
    """Return a height (m) the deck recorded at steps 0..n-1 (``zrecord`` top bead, ``zbelow``)."""
    lammps = lammps_module()
    z = np.array(lmp.numpy.extract_variable(name, vartype=lammps.LMP_VAR_VECTOR))
    if z.size != n:
        raise RuntimeError(f"LAMMPS recorded {z.size} samples of {name}, expected {n}")
    return z


def filled(z: np.ndarray | None, first: int) -> np.ndarray | None:
    """Return the heights with the samples before ``first`` (not recorded) set to its sample."""
    if z is not None and first > 0:
        z[:first] = z[first]
    return z


def deck_heights(lmp, deck: Deck) -> tuple[np.ndarray, np.ndarray | None]:
    """Return the top bead's heights (m) at steps 0..steps after the run, and the bead's below.

    Samples before ``deck.first_recorded`` are copies of that step's (``Deck``); a deck that
    records nothing gives the final heights at every step.
    """
    n = deck.steps + 1
    if deck.first_recorded >= deck.steps:
        z = np.full(n, float(lmp.extract_variable("ztop")))
        below = np.full(n, float(lmp.extract_variable("zlow"))) if deck.below_id else None
        return z, below
    z = recorded(lmp, "zrecord", n)
    below = recorded(lmp, "zbelow", n) if deck.below_id else None
    return filled(z, deck.first_recorded), filled(below, deck.first_recorded)


class LammpsEngine(ExternalCode):
    """LAMMPS' GRANULAR package through its Python module, in the harness' process.

    The deck is an installed LAMMPS script run with the scene's variables (``deck.render``);
    the top bead's z is recorded every step the measurement uses and measured by the same
    code as the native engine. ``lammps_command`` is the shell command that runs it by hand.
    """

    name = "lammps"
    description = "LAMMPS (GRANULAR package) through its Python module"
    scheme = "velocity-verlet-lammps"
    options = OptionSection("lammps", {"pair_style": PAIR_STYLES[0]},
                            {"pair_style": PAIR_STYLES}, in_scene_id=True)  # fmt: skip
    columns = ("lammps_version", "pair_style")

    inputs_name = "deck"
    label = "LAMMPS"
    record = "memory"  # how the deck records the top bead (see deck.render)

    @staticmethod
    def time_run(scene: Scene, workdir: Path, **options) -> dict:
        """Time one run through LAMMPS' run command (the speed study): ``timing.time_run``."""
        from beadcol.harness.engines.lammps import timing

        return timing.time_run(scene, workdir, **options)

    @staticmethod
    def impact(column, setup: str, speed: float, workdir: Path, steps_per_contact=400):
        """Run one impact on LAMMPS (the collision study): ``collision.lammps_impact``."""
        from beadcol.harness.engines.lammps.collision import lammps_impact

        return lammps_impact(column, setup, speed, workdir, steps_per_contact)

    @classmethod
    def probe(cls) -> tuple[str, str]:
        """LAMMPS' version date, as the library reports it, and why it cannot run ('' if it can).

        It cannot when the module or a needed style is missing, or the library fails to load.
        """
        try:
            return check_lammps(), ""
        except LammpsUnavailable as err:
            return "", str(err)
        except Exception as err:  # noqa: BLE001 - a library that fails to load, too
            return "", f"{type(err).__name__}: {err}"

    @classmethod
    def info(cls) -> list[str]:
        """List the GRANULAR styles the decks need, present or missing."""
        styles = lammps_info()["styles"]
        return [f"{style:24} {'yes' if ok else 'MISSING'}" for style, ok in styles.items()]

    def write(self, scene: Scene, folder: Path) -> Deck:
        """Render the scene's deck and data file (``deck.render``)."""
        return render(scene, folder, self.record)

    def describe(self, row: Row, scene: Scene, inputs: Deck) -> None:
        """Fill ``lammps_command``: the deck run by hand (``Deck.command``), heights to top.txt."""
        row["lammps_command"] = inputs.command(self.lammps_program())

    @classmethod
    def lammps_program(cls) -> list[str]:
        """Return the LAMMPS command of ``lammps_command``: ``lmp`` (this module's build)."""
        return ["lmp"]

    def row(self, scene: Scene) -> Row:
        """Return the row with the pair style and LAMMPS' version filled in."""
        row = super().row(scene)
        row["pair_style"] = self.options_of(scene)["pair_style"]
        row["lammps_version"] = self.version()
        return row

    @classmethod
    def check(cls, scene: Scene) -> None:
        """Refuse a law the pair style lacks, a ramped wall (``deck.check``)."""
        check(scene)

    def simulate(self, deck: Deck) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the deck in this process; the recorded top heights (and the bead's below)."""
        log = deck.path.parent / "log.lammps"
        lmp = None
        try:
            lmp = open_deck(deck, log)
            run_deck(lmp, deck)
            z, below = deck_heights(lmp, deck)
        except Exception as err:
            raise RuntimeError(_error_line(err, log)) from None
        finally:
            if lmp is not None:
                lmp.close()
        return z, below
