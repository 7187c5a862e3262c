"""Helpers the tests of several folders share: the command as a subprocess, processes, images."""

import subprocess
import sys
import time
from pathlib import Path

from matplotlib.image import imread

REPO = Path(__file__).resolve().parents[1]


def beadcol(*args, timeout: float = 120) -> subprocess.CompletedProcess:
    """``beadcol ARGS`` as a subprocess of this interpreter, in the repository."""
    return subprocess.run([sys.executable, "-m", "beadcol", *map(str, args)], cwd=REPO,
                          capture_output=True, text=True, timeout=timeout)  # fmt: skip


def children(pid: int) -> set[int]:
    """Every living descendant of a process (from /proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if fields[0] != "Z":
                parents[int(entry.name)] = int(fields[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, ppid in parents.items() if ppid in frontier} - found
        found |= frontier
    return found


def workers(pid: int) -> list[int]:
    """The worker processes (multiprocessing spawn) of a sweep."""
    out = []
    for child in children(pid):
        try:
            if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                out.append(child)
        except OSError:
            continue
    return sorted(out)


def alive(pids: set[int]) -> set[int]:
    """The processes of pids that still run (zombies count as ended)."""
    out = set()
    for pid in pids:
        try:
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if state != "Z":
            out.add(pid)
    return out


def wait_gone(pids: set[int], seconds: float = 15) -> set[int]:
    deadline = time.monotonic() + seconds
    while alive(pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    return alive(pids)


def assert_image(path, min_height=300, min_width=500):
    """A real PNG of at least that size (pixels), not blank (tests of every figure use it)."""
    assert path.is_file(), path
    assert path.stat().st_size > 20_000, (path, path.stat().st_size)
    image = imread(path)
    assert image.ndim == 3, path
    assert image.shape[2] in (3, 4), path
    assert image.shape[0] >= min_height, (path, image.shape)
    assert image.shape[1] >= min_width, (path, image.shape)
    assert image[..., :3].std() > 0.01, f"{path} is blank"
