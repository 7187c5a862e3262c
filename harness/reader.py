"""Reading input files: TOML, typed keys, and errors that name the file and the key.

Every bad input (a scene, campaign, study or engines file, an engine's name, a results
folder) is an :class:`InputError` whose text is one line naming the file and the key: the
command line prints it and exits with status 2.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import NoReturn

MAX_FILE_BYTES = 1_000_000


class InputError(ValueError):
    """Bad input of any kind; str() is the one-line message for the user, key the dotted key."""

    def __init__(self, message: str, key: str = ""):
        super().__init__(message)
        self.key = key


class Reader:
    """Typed access to one section with errors that name file and key."""

    def __init__(self, source: str, section: str, table, keys):
        self.source, self.section = source, section
        if not isinstance(table, dict):
            self.fail("", "must be a table")
        self.table = table
        for key in table:
            if key not in keys:
                self.fail(key, f"unknown key (allowed: {', '.join(sorted(keys))})")

    def fail(self, key: str, what: str) -> NoReturn:
        """Raise the error of a key ('': the section): file, dotted key, what is wrong."""
        name = f"{self.section}.{key}" if key else f"[{self.section}]"
        raise InputError(f"{self.source}: {name}: {what}", name)

    def has(self, key: str) -> bool:
        """Whether the section gives the key."""
        return key in self.table

    def one_of(self, keys: tuple[str, ...]) -> str:
        """Return the one key of ``keys`` the section gives (several or none: an error)."""
        present = [k for k in keys if k in self.table]
        if len(present) > 1:
            found = ", ".join(present)
            self.fail(present[1], f"give only one of {', '.join(keys)} (found {found})")
        if not present:
            self.fail(keys[0], f"missing: give one of {', '.join(keys)}")
        return present[0]

    def number(self, key, default=None, *, positive=False, nonnegative=False, required=True):
        """Return a finite number (a float); default when absent (missing: an error if required)."""
        if key not in self.table:
            if default is None and required:
                self.fail(key, "missing")
            return default
        value = self.table[key]
        if isinstance(value, bool) or not isinstance(value, int | float):
            self.fail(key, f"must be a number, got {value!r}")
        try:
            value = float(value)
        except OverflowError:
            self.fail(key, "out of range")
        if not math.isfinite(value):
            self.fail(key, f"must be finite, got {value!r}")
        if positive and not value > 0:
            self.fail(key, f"must be positive, got {value!r}")
        if nonnegative and value < 0:
            self.fail(key, f"must not be negative, got {value!r}")
        return value

    def integer(self, key, *, minimum=1, maximum=None):
        """Return an integer within [minimum, maximum] (missing: an error)."""
        if key not in self.table:
            self.fail(key, "missing")
        value = self.table[key]
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f"must be an integer, got {value!r}")
        if value < minimum:
            self.fail(key, f"must be at least {minimum}, got {value!r}")
        if maximum is not None and value > maximum:
            self.fail(key, f"must be at most {maximum}, got {value!r}")
        return value

    def boolean(self, key, default):
        """Return true or false (default when absent)."""
        value = self.table.get(key, default)
        if not isinstance(value, bool):
            self.fail(key, f"must be true or false, got {value!r}")
        return value

    def choice(self, key, choices, default=None):
        """Return one of choices (default when absent; missing without one: an error)."""
        if key not in self.table and default is None:
            self.fail(key, f"missing: one of {', '.join(map(repr, choices))}")
        value = self.table.get(key, default)
        if value not in choices:
            self.fail(key, f"must be one of {', '.join(map(repr, choices))}, got {value!r}")
        return value


def parse_override(text: str, source: str = "--set") -> tuple[str, str, object]:
    """``section.key=value`` -> (section, key, value); value is TOML, a bare word a string."""
    path, sep, raw = text.partition("=")
    section, dot, key = path.strip().partition(".")
    if not sep or not dot or not section or not key:
        raise InputError(f"{source}: {text!r}: expected section.key=value")
    raw = raw.strip()
    if any(c in text for c in "\n\r\x00"):
        raise InputError(f"{source}: {text!r}: must be one line")
    try:
        parsed = tomllib.loads(f"v = {raw}")
    except tomllib.TOMLDecodeError:
        parsed = {"v": raw}
    if list(parsed) != ["v"]:
        raise InputError(f"{source}: {text!r}: holds more than one TOML value")
    return section, key.strip(), parsed["v"]


def read_toml(path: str | Path, source: str | None = None) -> dict:
    """Read a TOML file as nested dicts; InputError (naming the file) when it cannot."""
    source = str(path) if source is None else source
    if "\x00" in str(path):
        raise InputError(f"{source!r}: not a file name (a NUL byte)")
    path = Path(path)
    try:
        if path.exists() and not path.is_file():  # a folder, a FIFO, a device: never read
            raise InputError(f"{source}: not a regular file")
        if path.exists() and path.stat().st_size > MAX_FILE_BYTES:
            raise InputError(f"{source}: larger than {MAX_FILE_BYTES} bytes: not a scene file")
        return tomllib.loads(path.read_bytes().decode("utf-8"))
    except InputError:
        raise
    except FileNotFoundError:
        raise InputError(f"{source}: no such file") from None
    except OSError as err:
        raise InputError(f"{source}: cannot read: {err.strerror}") from None
    except UnicodeDecodeError:
        raise InputError(f"{source}: not UTF-8 text") from None
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{source}: not valid TOML: {err}") from None
