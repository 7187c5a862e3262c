"""Input files of the external codes: numbers with every digit, templates with ``?flag`` lines.

Only numbers the harness computed and enumerated choices reach an input file; no text of a
scene file is ever pasted into one.
"""

from __future__ import annotations

import math
import re
from pathlib import Path

PLACEHOLDER = re.compile(r"\{\{(\w+)\}\}")
# a folder an input file may name: codes that read paths unquoted (LAMMPS, LIGGGHTS) get no others
SAFE_PATH = re.compile(r"^[A-Za-z0-9_./+-]+$")


def number(x: float) -> str:
    """Return a float for a deck, with every digit (ValueError when it is not finite)."""
    if not math.isfinite(x):
        raise ValueError(f"non-finite number {x!r} for an input file")
    return repr(float(x))


def fill(template: Path, flags: dict, values: dict) -> str:
    """Return a template's text: ``?flag`` lines kept when their flags hold, placeholders set.

    ``?a&!b line`` is kept when flag a is true and b false; ``{{name}}`` takes values[name].
    """
    out = []
    for line in template.read_text().splitlines():
        if line.startswith("?"):
            cond, _, line = line[1:].partition(" ")
            if not all(not flags[f[1:]] if f[0] == "!" else flags[f] for f in cond.split("&")):
                continue
        out.append(PLACEHOLDER.sub(lambda m: values[m.group(1)], line))
    return "\n".join(out) + "\n"
