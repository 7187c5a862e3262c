"""The input file of a command engine: ``protocol``'s ``input.json`` writer, re-exported.

The writer and the record reader live in ``harness/engines/protocol.py``, shared with the
``esys`` engine (no engine imports another's).
"""

from beadcol.harness.engines.protocol import (
    FORMAT,
    FORMAT_VERSION,
    INPUT,
    OUTPUT,
    Inputs,
    scene_input,
    write_inputs,
)

__all__ = ["FORMAT", "FORMAT_VERSION", "INPUT", "OUTPUT", "Inputs", "scene_input", "write_inputs"]
