"""LAMMPS as an engine: coefficients, decks (the shipped scripts), in-process runs, extraction.

Only numbers the harness computed and enumerated choices reach a deck; no text of a scene
file is ever pasted into LAMMPS input.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from beadcol.harness.engines.base import Row
from beadcol.harness.engines.external import ExternalCode, reason
from beadcol.harness.engines.lammps import timing
from beadcol.harness.engines.lammps.collision import lammps_impact
from beadcol.harness.engines.lammps.inputs import (
    PAIR_STYLES,
    Deck,
    check,
    render,
)
from beadcol.harness.engines.lammps.library import (
    LammpsUnavailable,
    check_lammps,
    deck_heights,
    error_line,
    lammps_info,
    open_deck,
    run_deck,
)
from beadcol.harness.scene import OptionSection, Scene


class LammpsEngine(ExternalCode):
    """LAMMPS' GRANULAR package through its Python module, in the harness' process.

    The deck is a shipped LAMMPS script, copied into the run's folder, run with the scene's
    variables (``inputs.render``); the top bead's z is recorded every step the measurement uses
    and measured by the same code as the native engine. ``lammps_command`` is the shell
    command that runs it by hand.
    """

    name = "lammps"
    description = "LAMMPS (GRANULAR package) through its Python module"
    scheme = "velocity-verlet-lammps"
    options = OptionSection("lammps", {"pair_style": PAIR_STYLES[0]},
                            {"pair_style": PAIR_STYLES}, in_scene_id=True)  # fmt: skip
    columns = ("lammps_version", "pair_style", "lammps_command")

    inputs_name = "deck"
    label = "LAMMPS"
    record = "memory"  # how the deck records the top bead (see inputs.render)

    time_run = staticmethod(timing.time_run)  # the speed study: LAMMPS' run command timed
    impact = staticmethod(lammps_impact)  # the collision study: one impact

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
        """Render the scene's deck and data file (``inputs.render``)."""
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
    def lacks(cls, scene: Scene) -> str:
        """Why LAMMPS cannot express the scene: a law the pair style lacks, a ramped wall."""
        return reason(check, scene)

    def simulate(self, deck: Deck) -> tuple[np.ndarray, np.ndarray | None]:
        """Run the deck in this process; the recorded top heights (and the bead's below)."""
        log = deck.path.parent / "log.lammps"
        lmp = None
        try:
            lmp = open_deck(deck, log)
            run_deck(lmp, deck)
            z, below = deck_heights(lmp, deck)
        except Exception as err:
            raise RuntimeError(error_line(err, log)) from None
        finally:
            if lmp is not None:
                lmp.close()
        return z, below
