"""One impact on LAMMPS (the collision study): a bead on the still wall, or two beads.

The LAMMPS script (``beadcol/lammps_inputs/collision.lmp``) takes the coefficients of the
native law (``granular.coefficients``) under ``pair_style granular``; z, v_z and f_z of the beads
are recorded every step and measured as the native impact is
(``beadcol.reference_solver.collision``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from beadcol.harness.engines.lammps.inputs import (
    Deck,
    coefficients,
    copy_script,
    executed,
    law_words,
    script_variables,
    write_record,
)
from beadcol.harness.engines.lammps.library import check_lammps, new_instance, recorded
from beadcol.harness.engines.template import number
from beadcol.reference_solver.collision import Impact, elastic_contact_time
from beadcol.reference_solver.params import Column


def lammps_impact(column: Column, setup: str, speed: float, workdir: Path,
                  steps_per_contact: int = 400) -> Impact:  # fmt: skip
    """Run one impact at speed (m/s) on LAMMPS; LammpsUnavailable when it cannot run.

    The script ``collision.lmp`` runs with its variables; ``in.lmp`` in workdir records the
    commands it executes and the command line running it by hand (``Deck.command``).
    """
    check_lammps()
    law = column.contact_law
    dt = elastic_contact_time(column, setup, speed) / steps_per_contact
    steps = 3 * steps_per_contact
    r = column.radius
    kind = "wall" if setup == "wall" else "bead"
    coef = coefficients(column, kind)
    name = "wall" if setup == "wall" else "pair"
    values = {
        "pair": "1" if setup == "pair" else "0", "speed": number(speed),
        "side": number(4 * r), "top": number(40 * r),
        "z1_start": number(r if setup == "wall" else 10 * r), "z2_start": number(12 * r),
        "diameter": number(2 * r), "density": number(column.density),
        "k": number(coef[f"k_{name}"]), "gamma": number(coef[f"gamma_{name}"]),
        "limit_damping": "limit_damping" if (law.damped and column.clip_attractive) else "",
        "half": number(0.5 * speed), "skin": number(0.5 * r), "dt": number(dt),
        "steps": str(steps),
    } | law_words(law, "granular")  # fmt: skip
    script = copy_script("collision.lmp", workdir)
    variables = script_variables(script, values)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    commands, _ = executed(script.read_text(), variables)
    deck = Deck(commands, "", workdir / "in.lmp", workdir / "in.lmp", steps, 0, dt, 0,
                script=script, variables=variables)  # fmt: skip
    write_record(deck, f"one impact at {number(speed)} m/s, {setup}, no gravity")
    lmp = new_instance(workdir / "log.lammps", variables)
    try:
        lmp.file(str(script))
        z1, v1, f1 = (recorded(lmp, n, steps + 1) for n in ("zs1", "vs1", "fs1"))
        if setup == "pair":
            z2, v2 = (recorded(lmp, n, steps + 1) for n in ("zs2", "vs2"))
    finally:
        lmp.close()
    if setup == "wall":
        overlap, closing, force = r - z1, -v1, f1
    else:
        overlap, closing, force = 2 * r - (z2 - z1), v1 - v2, -f1
    opened = np.flatnonzero(overlap[1:] <= 0.0)
    if not opened.size:
        raise RuntimeError("the beads did not separate in LAMMPS' run")
    n = int(opened[0]) + 1
    x0, x1 = overlap[n - 1], overlap[n]
    return Impact(restitution=-closing[n] / speed, contact_time=(n - 1 + x0 / (x0 - x1)) * dt,
                  max_overlap=float(np.max(overlap[: n + 1])),
                  max_force=float(np.max(np.abs(force[: n + 1]))), steps=n)  # fmt: skip
