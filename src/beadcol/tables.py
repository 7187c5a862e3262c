"""Tables on disk: text and CSV written atomically (never half a file)."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd


class OutputError(ValueError):
    """An output path that cannot be written; str() is the one-line message."""


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write text to path through a temporary file in the same folder and a rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_table(path: str | Path, frame: pd.DataFrame) -> None:
    """CSV with full float precision, atomically."""
    atomic_write_text(path, frame.to_csv(index=False, float_format="%.17g"))


def write_trajectory(path: str | Path, z: np.ndarray, dt: float) -> None:
    """Top bead's height z (m) at t = n dt (s), n = 0..len(z)-1, shortest exact decimals.

    Python's repr, not ``"%.17g"``: it reads back bit for bit and writes twice as fast.
    """
    t = np.arange(z.size) * dt
    rows = "".join(f"{a!r},{b!r}\n" for a, b in zip(t.tolist(), z.tolist(), strict=True))
    if np.isnan(z).any():  # an empty field, as in every other table
        rows = rows.replace(",nan\n", ",\n")
    atomic_write_text(path, "t_s,z_top_m\n" + rows)


def probe_folder(folder: str | Path, flag: str) -> None:
    """Make sure files can be written into folder (created if missing), before any work.

    An existing folder is only asked (``os.access``: a read-only file system says no even
    to root), so that a refused command leaves it as it was. Raises a one-line
    ``OutputError`` naming the flag and the folder when it cannot be written.
    """
    folder = Path(folder)
    try:
        if folder.is_dir():
            if not os.access(folder, os.W_OK | os.X_OK):
                raise OSError(30 if _read_only(folder) else 13, "", str(folder))
            return
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        why = os.strerror(err.errno) if err.errno else str(err)
        raise OutputError(f"{flag}: {folder}: cannot write there: {why}") from None


def _read_only(folder: Path) -> bool:
    return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
