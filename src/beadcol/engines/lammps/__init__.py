"""LAMMPS as an engine: coefficients, decks from the templates, in-process runs, extraction.

Only numbers the harness computed and enumerated choices reach a deck; no text of a scene
file is ever pasted into LAMMPS input.
"""

from __future__ import annotations

import ctypes
import sys
import time
from functools import cache
from pathlib import Path

import numpy as np

from beadcol.engines.base import Engine, Outcome
from beadcol.engines.lammps.deck import PAIR_STYLES, Deck, lammps_coefficients, render
from beadcol.engines.recorded import measure_heights, trouble
from beadcol.scene import OptionSection, Scene

__all__ = ["PAIR_STYLES", "Deck", "LammpsEngine", "lammps_coefficients", "render"]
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


def new_instance(log: str | Path | None = None):
    """Return a new LAMMPS instance writing its log to ``log`` (or nowhere)."""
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
    """Return a LAMMPS instance with the deck's set-up done (everything before its run)."""
    lmp = new_instance(log)
    try:
        lmp.commands_string(deck.setup)
    except Exception:
        lmp.close()
        raise
    return lmp


def recorded(lmp, name: str, n: int) -> np.ndarray:
    """Return a height (m) the deck recorded at steps 0..n-1 (``zrecord`` top bead, ``zbelow``)."""
    lammps = lammps_module()
    z = np.array(lmp.numpy.extract_variable(name, vartype=lammps.LMP_VAR_VECTOR))
    if z.size != n:
        raise RuntimeError(f"LAMMPS recorded {z.size} samples of {name}, expected {n}")
    return z


class LammpsEngine(Engine):
    """LAMMPS' GRANULAR package through its Python module, in the harness' process.

    The deck is rendered from the templates beside this module (``deck.render``); the top
    bead's z is recorded every step and measured by the same code as the native engine.
    """

    name = "lammps"
    description = "LAMMPS (GRANULAR package) through its Python module"
    scheme = "velocity-verlet-lammps"
    external = True
    options = OptionSection("lammps", {"pair_style": PAIR_STYLES[0]},
                            {"pair_style": PAIR_STYLES}, in_scene_id=True)  # fmt: skip
    columns = ("lammps_version", "pair_style")

    @classmethod
    def version(cls) -> str:
        """LAMMPS' version date, as the library reports it."""
        return lammps_info()["version"]

    @classmethod
    def unavailable(cls) -> str:
        """Why LAMMPS cannot run: the module or a needed style missing ('' if it can)."""
        try:
            check_lammps()
        except Exception as err:  # noqa: BLE001 - a library that fails to load, too
            return (
                str(err) if isinstance(err, LammpsUnavailable) else f"{type(err).__name__}: {err}"
            )
        return ""

    @classmethod
    def info(cls) -> list[str]:
        """List the GRANULAR styles the decks need, present or missing."""
        styles = lammps_info()["styles"]
        return [f"{style:24} {'yes' if ok else 'MISSING'}" for style, ok in styles.items()]

    record = "memory"  # how the deck records the top bead (see deck.render)

    def run(self, scene: Scene, workdir: Path, progress: bool = False) -> Outcome:
        """One row, and the top bead's z(t) when the scene asks for it."""
        row = self.row(scene)
        row["pair_style"] = self.options_of(scene)["pair_style"]
        row["lammps_version"] = row["engine_version"] = self.version()
        start = time.perf_counter()
        workdir = Path(workdir) / f"{self.name}_{scene.scene_id}"

        def failed(reason: str) -> Outcome:
            row["wall_time_s"] = time.perf_counter() - start
            return self.failed(row, reason)

        try:
            deck = render(scene, workdir, self.record)
        except ValueError as err:
            return failed(str(err))
        row["dt"], row["steps"] = deck.dt, deck.steps
        try:
            z, below = self.simulate(deck, workdir / "log.lammps")
        except Exception as err:  # noqa: BLE001 - a LAMMPS error is a failed row
            where = f"LAMMPS {row['engine_version']}"
            return failed(f"{where}: {' '.join(str(err).split())} (deck {deck.path})")
        row["wall_time_s"] = time.perf_counter() - start
        return self.measure(row, scene, deck, z, below)

    def simulate(self, deck: Deck, log: Path) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the deck in this process; the recorded top heights (and the bead's below)."""
        lmp = None
        try:
            lmp = open_deck(deck, log)
            lmp.command(deck.run)
            z = recorded(lmp, "zrecord", deck.steps + 1)
            below = recorded(lmp, "zbelow", deck.steps + 1) if deck.below_id else None
        except Exception as err:
            raise RuntimeError(_error_line(err, log)) from None
        finally:
            if lmp is not None:
                lmp.close()
        return z, below

    def measure(self, row, scene: Scene, deck: Deck, z, below) -> Outcome:
        """Measure the recorded heights as the native engine is measured."""
        why = trouble(z, below, scene, deck.dt)
        if why:
            return self.failed(row, f"LAMMPS: {why} (deck {deck.path})")
        return measure_heights(row, scene, deck.dt, deck.first_measured, z, below)
