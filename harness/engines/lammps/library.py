"""The LAMMPS Python module: instances, a deck's two stages, the recorded heights."""

from __future__ import annotations

import ctypes
import sys
from functools import cache
from pathlib import Path

import numpy as np

from beadcol.harness.engines.lammps.inputs import (
    Deck,
)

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


def error_line(err: Exception, log: Path) -> str:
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
