"""A campaign's results folder: verified case files, one writer at a time, provenance.

``DIR/cases/KEY.json`` holds the row of one finished case and its digest, written
atomically; a file that does not prove to be the result of its key (its key, case, engine and
scene id, every column of the right type, the digest of its content) is set aside into
``DIR/rejected/`` and its case runs again. ``DIR/.beadcol.lock`` is an advisory lock
(``flock``) held by the one process writing the folder, released when it exits or dies.
``DIR/versions.json`` holds the versions that made the cases; resuming under others is
refused unless asked for.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import socket
import sys
import time
from pathlib import Path

from beadcol import engines
from beadcol.campaigns.campaign import Campaign, CaseSpec
from beadcol.engines.base import check_row, package_versions
from beadcol.scene import SceneError
from beadcol.tables import atomic_write_text

LOCK_NAME = ".beadcol.lock"
# Files and folders a campaign folder may hold besides its cases.
CAMPAIGN_FILES = {"campaign.toml", "versions.json", "cases", "runs", "rejected", LOCK_NAME}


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
            raise SceneError(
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
        """Refuse a folder of another campaign, or of files that are not a campaign's."""
        recorded = self.root / "campaign.toml"
        if self.root.is_dir() and not recorded.exists():
            foreign = sorted(p.name for p in self.root.iterdir() if p.name not in CAMPAIGN_FILES)
            if foreign:
                raise SceneError(
                    f"{self.root}: holds files that are not a campaign's ({', '.join(foreign[:3])}"
                    f"{', ...' if len(foreign) > 3 else ''}); give a new or empty folder"
                )
        if recorded.exists() and _read(recorded) != campaign.text:
            raise SceneError(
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
        try:
            made = json.loads(_read(path))
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise SceneError(f"{path}: not a versions file: {err}") from None
        sets = [made] + made.get("later", []) if isinstance(made, dict) else [{}]
        if any(_same(s, now) for s in sets):
            return
        if not new_versions:
            first = next((k for k in now if sets[-1].get(k) != now[k]), "versions")
            raise SceneError(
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
            why = self.verify(path, expected.get(path.stem))
            if why:
                self.set_aside(path, why, say, path.stem in expected)
            else:
                out[path.stem] = json.loads(path.read_bytes().decode("utf-8"))
        return out

    @staticmethod
    def verify(path: Path, case: CaseSpec | None) -> str:
        """Return why a case file is not the result of its case ('' when it is)."""
        if case is None:
            return "not a case of this campaign"
        try:
            row = json.loads(path.read_bytes().decode("utf-8"))
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            return f"unreadable ({type(err).__name__})"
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
            checks.append(("scene_id", row["scene_id"], case.key.rsplit("-", 1)[0]))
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
    return path.read_bytes().decode("utf-8", errors="replace")


def _same(a: dict, b: dict) -> bool:
    return {k: v for k, v in a.items() if k != "later"} == b


def versions(used: list[str] = ()) -> dict:
    """Return the versions a result depends on: Python, packages, the engines used."""
    out = json.loads(package_versions())
    for name in used:
        try:
            cls = engines.get(name)
            why = cls.unavailable()
            out[f"engine {cls.name}"] = f"unavailable: {why}" if why else cls.version()
        except Exception as err:  # noqa: BLE001 - recorded, not fatal
            out[f"engine {name}"] = f"unavailable: {err}"
    return out
