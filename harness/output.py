"""Tables on disk: text and CSV written atomically (never half a file)."""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

from beadcol.harness.reader import InputError


class OutputError(InputError):
    """An output path that cannot be written; str() is the one-line message."""


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write text to path through a temporary file in the same folder and a rename.

    An OSError (a full disk, a folder that takes no files) names path, the file meant,
    not the temporary file; the temporary file is removed.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise _naming(err, path) from None
    try:
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError):
            raise _naming(err, path) from err
        raise


def _naming(err: OSError, path: Path) -> OSError:
    """Return the same error (its errno, so its class) naming path."""
    return OSError(err.errno, err.strerror or str(err), str(path))


def write_table(path: str | Path, frame: pd.DataFrame) -> None:
    """CSV, atomically; floats in the shortest form that reads back exactly, NaN empty.

    Python's repr of each float (``1e-06``, ``0.1``), not ``"%.17g"``
    (``9.9999999999999995e-07``): the same bits back from ``pandas.read_csv``.
    """
    atomic_write_text(path, frame.to_csv(index=False, float_format=_shortest))


def _shortest(value) -> str:
    return repr(float(value))  # float(): numpy 2 spells its own scalars np.float64(...)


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


def probe_file(path: str | Path, flag: str) -> None:
    """Make sure path can be written (as ``atomic_write_text`` writes it), before any work.

    Its folder as ``probe_folder`` probes it, then a temporary file made and removed there
    (``os.access`` says yes to root in ``/proc``); an existing path that is not a regular
    file (a device, a FIFO: a rename would replace it) is refused. Raises a one-line
    ``OutputError`` naming the flag and path.
    """
    path = Path(path)
    probe_folder(path.parent, flag)
    try:
        mode = os.lstat(path).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise OutputError(f"{flag}: {path}: cannot write it: {os.strerror(err.errno)}") from None
    if mode is not None and not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
        what = "a folder" if stat.S_ISDIR(mode) else "not a regular file (a device, FIFO or socket)"
        raise OutputError(f"{flag}: {path} is {what}; give a file name")
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".probe")
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        why = os.strerror(err.errno) if err.errno else str(err)
        raise OutputError(f"{flag}: {path}: cannot make a file in {path.parent}: {why}") from None


def _read_only(folder: Path) -> bool:
    return bool(os.statvfs(folder).f_flag & os.ST_RDONLY)
