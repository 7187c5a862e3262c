"""A campaign's results folder: verified case files, one writer at a time, provenance.

``DIR/cases/KEY.json`` holds the row of one finished case and its digest, written
atomically; a file that is not plainly the result of its key (a regular file; its key,
case, engine and scene id, every column of the right type, the digest of its content) is
set aside into ``DIR/rejected/`` and its case runs again. The digest catches accidents (a
truncated or damaged file, a stray edit), not a person who recomputes it: ``beadcol check
--rerun`` reruns cases to catch that. A folder holding a symbolic link, or something other
than a file where the store reads one, is refused before anything is written (``safe``).
``DIR/.beadcol.lock`` is an advisory lock (``flock``) held by the one process writing the
folder, released when it exits or dies.
``DIR/versions.json`` holds the versions that made the cases; resuming under others is
refused unless asked for.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import socket
import stat
import sys
import time
from pathlib import Path

from beadcol.harness import engines
from beadcol.harness.campaigns.campaign import Campaign, CaseSpec
from beadcol.harness.engines.base import check_row, package_versions
from beadcol.harness.output import atomic_write_text
from beadcol.harness.reader import InputError

LOCK_NAME = ".beadcol.lock"
# Files and folders a campaign folder may hold besides its cases.
CAMPAIGN_FILES = {"campaign.toml", "versions.json", "cases", "runs", "rejected", LOCK_NAME}
FOLDERS = ("cases", "runs", "rejected")  # the store's own folders
# The files of a campaign folder that beadcol reads (sweep, check, report): regular files only.
READ_FILES = ("campaign.toml", "versions.json", "results.csv", "agreement.csv", LOCK_NAME)
KINDS = {stat.S_IFIFO: "a FIFO", stat.S_IFSOCK: "a socket", stat.S_IFCHR: "a character device",
         stat.S_IFBLK: "a block device", stat.S_IFDIR: "a folder",
         stat.S_IFLNK: "a symbolic link"}  # fmt: skip


class NotRegular(OSError):
    """A path where a regular file is due holds something else (str(): what it is)."""


def kind_of(mode: int) -> str:
    """Return what a file of this st_mode is, in words ('a FIFO', 'a regular file')."""
    return KINDS.get(stat.S_IFMT(mode), "a regular file" if stat.S_ISREG(mode) else "not a file")


def read_regular(path: str | Path) -> bytes:
    """Return the bytes of a regular file; NotRegular for anything else, never opened to read.

    Checked with ``lstat`` before it is opened, then opened without following a link and
    without blocking (a FIFO put in its place since returns at once) and checked again with
    ``fstat`` on what was opened: no race between the check and the read.
    """
    mode = os.lstat(path).st_mode
    if not stat.S_ISREG(mode):
        raise NotRegular(0, kind_of(mode), str(path))
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY)
    except OSError as err:  # replaced since: a link (ELOOP), a socket (ENXIO)
        if err.errno in (errno.ELOOP, errno.ENXIO):
            raise NotRegular(err.errno, kind_of(os.lstat(path).st_mode), str(path)) from None
        raise
    try:
        mode = os.fstat(fd).st_mode
        if not stat.S_ISREG(mode):
            raise NotRegular(0, kind_of(mode), str(path))
        os.set_blocking(fd, True)
        with os.fdopen(fd, "rb", closefd=False) as handle:
            return handle.read()
    finally:
        os.close(fd)


def safe(root: str | Path, again: str = "give another folder") -> None:
    """Refuse a results folder beadcol could be led out of, or hang on (InputError, one line).

    Refused: any symbolic link among the folder's entries, in ``cases/`` and ``rejected/``,
    or anywhere under ``runs/`` (the folder itself may be one); ``cases``, ``runs`` or
    ``rejected`` that is not a folder; one of ``READ_FILES`` that is not a regular file. The
    store never makes a link: one is always someone else's, and where it leads (outside the
    folder, or to another case file inside it) changes what beadcol reads and writes.
    """
    root = Path(root)
    if not root.is_dir():
        return
    for entry in _entries(root):
        name = os.path.relpath(entry.path, root)
        if entry.is_symlink():
            target = os.readlink(entry.path)
            raise InputError(f"{root}: {name} is a symbolic link (to {target}); a results "
                             "folder holds none: replace it by what it points to, or "
                             f"{again}")  # fmt: skip
        if name in FOLDERS and not entry.is_dir(follow_symlinks=False):
            what = kind_of(entry.stat(follow_symlinks=False).st_mode)
            raise InputError(f"{root}: {name} is {what}, not a folder; remove it, or {again}")
        if name in READ_FILES and not entry.is_file(follow_symlinks=False):
            what = kind_of(entry.stat(follow_symlinks=False).st_mode)
            raise InputError(f"{root}: {name} is {what}, not a regular file; remove it, or "
                             f"{again}")  # fmt: skip


def _entries(root: Path):
    """Yield the folder's own entries, then every entry of its cases/, rejected/, runs/ trees."""
    with os.scandir(root) as top:
        entries = list(top)
    yield from entries
    stack = [e.path for e in entries if e.name in FOLDERS and e.is_dir(follow_symlinks=False)]
    while stack:
        with os.scandir(stack.pop()) as inside:
            for entry in inside:
                yield entry
                if entry.is_dir(follow_symlinks=False):
                    stack.append(entry.path)


class FolderLock:
    """An exclusive advisory lock on a folder, released when its holder exits or dies.

    The lock is ``flock`` on the folder itself; ``DIR/.beadcol.lock`` names the holder while
    it holds it.
    """

    def __init__(self, folder: str | Path, what: str):
        self.folder = Path(folder)
        self.path = self.folder / LOCK_NAME
        self.what = what
        self.fd: int | None = None

    def __enter__(self) -> FolderLock:
        fd = os.open(self.folder, os.O_RDONLY | os.O_DIRECTORY)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            try:
                holder = self.path.read_text().strip()
            except OSError:
                holder = ""
            raise InputError(
                f"{self.folder}: in use by {holder or 'another process'}; wait for it or give "
                "another folder"
            ) from None
        self.fd = fd
        stamp = time.strftime("%Y-%m-%d %H:%M:%S")
        who = f"{self.what} (pid {os.getpid()} on {socket.gethostname()}, since {stamp})"
        atomic_write_text(self.path, who)
        return self

    def __exit__(self, *exc) -> None:
        if self.fd is not None:
            self.path.unlink(missing_ok=True)
            os.close(self.fd)  # closing the folder releases the lock
            self.fd = None


def _plain(x):
    return x.item() if hasattr(x, "item") else str(x)


class Store:
    """The case files of a campaign folder, each verified before it is trusted."""

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.cases = self.root / "cases"
        self.rejected = self.root / "rejected"

    def check(self, campaign: Campaign) -> None:
        """Refuse a folder of another campaign, of files that are not a campaign's, or unsafe."""
        safe(self.root, "give another --out")
        recorded = self.root / "campaign.toml"
        if self.root.is_dir() and not recorded.exists():
            foreign = sorted(p.name for p in self.root.iterdir() if p.name not in CAMPAIGN_FILES)
            if foreign:
                raise InputError(
                    f"{self.root}: holds files that are not a campaign's ({', '.join(foreign[:3])}"
                    f"{', ...' if len(foreign) > 3 else ''}); give a new or empty folder"
                )
        if recorded.exists() and _read(recorded) != campaign.text:
            raise InputError(
                f"{self.root}: holds the results of another campaign (its campaign.toml "
                "differs); give another --out"
            )

    def prepare(self, campaign: Campaign, new_versions: bool = False) -> None:
        """Record the campaign and versions (the folder checked again, under its lock)."""
        self.check(campaign)
        recorded = self.root / "campaign.toml"
        self.cases.mkdir(parents=True, exist_ok=True)
        if not recorded.exists():
            atomic_write_text(recorded, campaign.text)
        self._record_versions(campaign, new_versions)

    def _record_versions(self, campaign: Campaign, new_versions: bool) -> None:
        path = self.root / "versions.json"
        now = versions(sorted({c.engine for c in campaign.cases}))
        if not path.exists():
            atomic_write_text(path, json.dumps(now, indent=2) + "\n")
            return
        made = read_versions(path)
        sets = [made] + made.get("later", [])
        if any(_same(s, now) for s in sets):
            return
        if not new_versions:
            first = next((k for k in now if sets[-1].get(k) != now[k]), "versions")
            raise InputError(
                f"{self.root}: its cases were made with {first} {sets[-1].get(first, '-')}, "
                f"this is {now.get(first)}; give --new-versions to add rows made with these "
                "versions, or another --out"
            )
        made.setdefault("later", []).append(now)
        atomic_write_text(path, json.dumps(made, indent=2) + "\n")

    def load(self, cases: list[CaseSpec], say=None) -> dict[str, dict]:
        """Return the finished cases by key; set aside a file that is not its case's result."""
        say = say or (lambda text: print(text, file=sys.stderr))
        expected = {c.key: c for c in cases}
        out = {}
        for path in sorted(self.cases.glob("*.json")):
            why, row = self.verified(path, expected.get(path.stem))
            if why:
                self.set_aside(path, why, say, path.stem in expected)
            else:
                out[path.stem] = row
        return out

    @classmethod
    def verify(cls, path: Path, case: CaseSpec | None) -> str:
        """Return why a case file is not the result of its case ('' when it is)."""
        return cls.verified(path, case)[0]

    @staticmethod
    def verified(path: Path, case: CaseSpec | None) -> tuple[str, dict | None]:
        """Return (why a case file is not its case's result, or '', and its row when it is).

        A path that is not a regular file (a FIFO, a socket, a device, a folder) is never
        opened to read: that is its why.
        """
        try:
            data = read_regular(path)
        except NotRegular as err:
            return f"not a regular file: {err.strerror}", None
        except OSError as err:
            return f"unreadable ({err.strerror or type(err).__name__})", None
        if case is None:
            return "not a case of this campaign", None
        try:
            row = json.loads(data.decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as err:
            return f"unreadable ({type(err).__name__})", None
        why = Store._check(row, case)
        return why, (None if why else row)

    @staticmethod
    def _check(row, case: CaseSpec) -> str:
        """Why a parsed case file is not the result of its case ('' when it is)."""
        why = check_row(row)
        if why:
            return why
        if row.get("digest") != digest(row):
            return "its digest does not match its content (edited or damaged)"
        name = engines.get(case.engine).name
        checks = [("case_key", row.get("case_key"), case.key),
                  ("case", row.get("case"), case.label),
                  ("engine", row["engine"], name)]  # fmt: skip
        if not case.key.startswith("onset-"):
            checks.append(("scene_id", row["scene_id"], case.key.split("-", 1)[0]))  # hex id
        for column, found, wanted in checks:
            if found != wanted:
                return f"its {column} {found!r} is not its case's {wanted!r}"
        return ""

    def set_aside(self, path: Path, why: str, say, rerun: bool = True) -> None:
        """Move a case file that cannot be trusted into ``rejected/``, and say so."""
        self.rejected.mkdir(exist_ok=True)
        target = self.rejected / f"{path.stem}.{time.strftime('%Y%m%dT%H%M%S')}.{os.getpid()}.json"
        os.replace(path, target)
        then = "; its case runs again" if rerun else ""
        say(f"beadcol: set aside {path.relative_to(self.root)} ({why}){then}")

    def put(self, key: str, row: dict) -> dict:
        """Store a finished case's row with its digest, atomically; return what was stored."""
        row = json.loads(json.dumps(row, default=_plain))  # plain JSON values only
        row["digest"] = digest(row)
        atomic_write_text(self.cases / f"{key}.json", json.dumps(row))
        return row


def digest(row: dict) -> str:
    """SHA-256 of a row's content (without its own digest), in canonical JSON."""
    content = {k: v for k, v in row.items() if k != "digest"}
    return hashlib.sha256(json.dumps(content, sort_keys=True).encode()).hexdigest()


def _read(path: Path) -> str:
    try:
        return read_regular(path).decode("utf-8", errors="replace")
    except NotRegular as err:
        raise InputError(f"{path}: {err.strerror}, not a regular file") from None


def read_versions(path: Path) -> dict:
    """Return a ``versions.json``, its shape checked (InputError naming the file and key).

    A JSON object of version texts (``"numpy": "2.4.6"``), and ``later``, a list of such
    objects, when versions were added (``--new-versions``).
    """
    try:
        made = json.loads(_read(path))
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise InputError(f"{path}: not a versions file: {err}") from None
    if not isinstance(made, dict):
        raise InputError(f"{path}: not a versions file: a JSON object of versions is due, "
                         f"got {_kind(made)}")  # fmt: skip
    later = made.get("later", [])
    if not isinstance(later, list):
        raise InputError(f"{path}: later: a list of version sets is due, got {_kind(later)}")
    for where, found in [("", made), *((f"later[{i}]", s) for i, s in enumerate(later))]:
        if not isinstance(found, dict):
            raise InputError(f"{path}: {where}: a JSON object of versions is due, got "
                             f"{_kind(found)}")  # fmt: skip
        for key, value in found.items():
            if not isinstance(value, str) and (key, where) != ("later", ""):
                raise InputError(f"{path}: {where + '.' if where else ''}{key}: a version (a "
                                 f"string) is due, got {_kind(value)}")  # fmt: skip
    return made


def _kind(value) -> str:
    text = json.dumps(value)
    return f"{type(value).__name__} {text if len(text) <= 40 else text[:37] + '...'}"


def _same(a: dict, b: dict) -> bool:
    return {k: v for k, v in a.items() if k != "later"} == b


def versions(used: list[str] = ()) -> dict:
    """Return the versions a result depends on: Python, packages, the engines used."""
    out = json.loads(package_versions())
    for name in used:  # the version (or why not, with the probe's version), the command
        out.update(engines.recorded(name))
    return out
