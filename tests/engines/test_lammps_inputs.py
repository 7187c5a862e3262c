"""The LAMMPS decks are plain LAMMPS input scripts: a row's lammps_command reproduces it by hand.

The hand run uses the LAMMPS executable of the PyPI wheel (``lmp`` beside this Python), the
same build as the Python module, so its heights, and R^-1, are the row's to the bit.
"""

import re
import shlex
import shutil
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

import beadcol.harness.engines.lammps.library as lammps_library
from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.engines.external import measure_heights
from beadcol.harness.engines.lammps import inputs as decks
from beadcol.harness.engines.lammps.executable import read_heights

SCRIPTS = sorted(p.name for p in resources.files("beadcol.lammps_inputs").iterdir()
                 if p.name.endswith(".lmp"))  # fmt: skip
WHEEL_LMP = shutil.which("lmp", path=str(Path(sys.executable).parent))


def scene(kind="bead", n_beads=100, b=0.03, pair_style="granular", **drive):
    """A short paper scene (L = N/2 m, A0 = 0.1 mm, Omega = 1): R^-1 and the separation."""
    return scene_from_dict({
        "column": {"n_beads": n_beads, "length": 50.0 * n_beads / 100, "kappa": 2000.0,
                   "b": b, "density": 2500.0},
        "drive": {"kind": kind, "amplitude": 1e-4, "Omega": 1.0} | drive,
        "run": {"transient_periods": 1, "periods": 2, "steady": False},
        "lammps": {"pair_style": pair_style},
    })  # fmt: skip


def variables_of(command: list[str]) -> dict[str, str]:
    """The ``-var NAME VALUE`` pairs of a LAMMPS command line."""
    return {command[i + 1]: command[i + 2] for i, word in enumerate(command) if word == "-var"}


@pytest.mark.parametrize("name", SCRIPTS)
def test_every_script_is_plain_lammps(name):
    """No placeholder or flag line of the old templates; every $ a ${name} substitution."""
    text = (resources.files("beadcol.lammps_inputs") / name).read_text()
    assert "{{" not in text
    assert "}}" not in text
    assert not [ln for ln in text.splitlines() if ln.lstrip().startswith("?")]
    commands = decks.script_lines(text)
    assert all(re.fullmatch(r"[a-z_]+", ln.split()[0]) for ln in commands)
    assert "$" not in "".join(decks.VARIABLE.sub("", ln) for ln in commands)
    # a -var name the script defines again (another style) would stop LAMMPS: only stage,
    # an index variable with a default
    defined = set(re.findall(r"(?:^|\")variable\s+(\w+)", "\n".join(commands), re.M))
    assert defined & set(decks.VARIABLE.findall(text)) == {"stage"} & defined
    assert text.startswith("# beadcol: ")
    assert f"lmp -in {name} -var" in text  # how to run it by hand


@pytest.mark.skipif(WHEEL_LMP is None, reason="no lmp beside this Python (the PyPI lammps wheel)")
def test_lammps_command_reproduces_the_row(tmp_path):
    """The row's lammps_command, run by hand with the wheel's lmp in the row's folder,
    writes heights (top.txt) whose R^-1, measured by the engine's code, is the row's."""
    sc = scene()
    row, _ = run_engine("lammps", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    command = shlex.split(row["lammps_command"])
    assert command[:3] == ["lmp", "-in", "bead_column.lmp"]
    folder = tmp_path / f"lammps_{sc.scene_id}"
    shipped = Path(str(resources.files("beadcol.lammps_inputs"))) / "bead_column.lmp"
    assert (folder / command[2]).read_bytes() == shipped.read_bytes()  # the shipped script
    record = folder / "top.txt"
    assert not record.exists()  # the module kept the heights in memory
    done = subprocess.run([WHEEL_LMP, *command[1:]], cwd=folder, capture_output=True,
                          text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
    var = variables_of(command)
    first, steps = int(var["first_recorded"]), int(var["steps"])
    assert steps == row["steps"]
    z, below = read_heights(record, steps, first, var["below"] == "1")
    hand = measure_heights(dict(row), sc, row["dt"], first, z, below).row
    rr = row["reciprocal_response"]
    assert abs(hand["reciprocal_response"] / rr - 1) <= 1e-12
    assert hand["response_phase"] == pytest.approx(row["response_phase"], rel=1e-12, abs=1e-15)
    assert hand["separated"] == row["separated"]


CASES = [("bead", "granular", 0.03, {}), ("bead", "granular", 0.0, {"ramp_periods": 1}),
         ("bead", "gran/hertz/history", 0.03, {"ramp_periods": 1}),
         ("wall", "granular", 0.03, {}), ("wall", "gran/hertz/history", 0.0, {})]  # fmt: skip


@pytest.mark.parametrize(("kind", "pair_style", "b", "drive"), CASES)
def test_record_is_what_lammps_executes(tmp_path, kind, pair_style, b, drive):
    """in.lmp (the deck's setup and run) lists the commands LAMMPS executes: each is in the
    log LAMMPS echoes, and the fixes LAMMPS defined are the record's."""
    sc = scene(kind, n_beads=3, b=b, pair_style=pair_style, **drive)
    deck = decks.render(sc, tmp_path / "deck")
    log = tmp_path / "log.lammps"
    lmp = lammps_library.open_deck(deck, log)
    try:
        fixes = {f for f in lmp.available_ids("fix") if not f.startswith("NEIGH_HISTORY")}
        lammps_library.run_deck(lmp, deck)
    finally:
        lmp.close()
    echoed = {" ".join(ln.split()) for ln in log.read_text().splitlines()}
    commands = [ln for ln in (deck.setup + deck.run).splitlines() if not ln.startswith("#")]
    assert [ln for ln in commands if " ".join(ln.split()) not in echoed] == []
    assert fixes == set(re.findall(r"^fix\s+(\S+)\s", deck.setup, re.M))
    assert "if" not in {ln.split()[0] for ln in commands}
