"""One protocol for every study of ``beadcol bench``: a name, settings, ``run``, an outcome.

A study is a module with ``KEYS``, the declaration of its data file
``data/studies/NAME.toml`` (``Key`` rows), and ``run(settings, out, quick, **options)``,
which writes its tables and figures into ``out`` and returns an ``Outcome``. ``Study`` (the
registry's entry, ``beadcol.harness.studies.STUDIES``) reads and checks the settings with
``validate`` and calls ``run``; the module is imported only then.

``validate`` checks a data file as the scene loader checks a scene (``reader.Reader``):
every key declared, of its kind, one line ``file: field: message`` (a ``InputError``, exit 2)
naming the first wrong one.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NoReturn

from beadcol.harness.reader import InputError, Reader


class _Required:
    def __repr__(self) -> str:
        return "REQUIRED"


REQUIRED: Any = _Required()  # a Key's default: the file must give the key


@dataclass(frozen=True)
class Key:
    """One key of a study's data file.

    ``kind``: number, integer, string, boolean, list (of ``item`` values), table (any table:
    dotted scene keys, a [contact] table), or a tuple of Keys: a table of those keys.
    ``each``: "name" for a table of such values by name (``[timing.NAME]``), "item" for an
    array of them (``[[variant]]``). ``default``: REQUIRED, or the value when the key is not
    given (filled in; None: the key stays out). ``choices``: the values allowed;
    ``check(value)``: '' or what is wrong.
    """

    name: str
    kind: str | tuple[Key, ...] = "number"
    default: Any = REQUIRED
    item: str = ""
    each: str = ""
    choices: tuple = ()
    check: Callable[[Any], str] | None = None


class _Table(Reader):
    """The scene loader's reader of one table, its fields named by their dotted path."""

    def fail(self, key: str, what: str) -> NoReturn:
        name = ".".join(p for p in (self.section, key) if p) or "(top level)"
        raise InputError(f"{self.source}: {name}: {what}", name)


def validate(table, keys: tuple[Key, ...], source: str, section: str = "") -> dict:
    """Check a study's table against its declared keys; return it with the defaults filled.

    The values are returned as given (an integer stays an integer). InputError
    ``source: section.key: message`` for an unknown key, a missing one or a wrong value.
    """
    reader = _Table(source, section, table, {k.name for k in keys})
    out = dict(table)
    for key in keys:
        if key.name not in table:
            if key.default is REQUIRED:
                reader.fail(key.name, "missing")
            if key.default is not None:  # None: optional, left out
                out[key.name] = _copy(key.default)
            continue
        out[key.name] = _value(reader, key, table[key.name])
    return out


def _copy(default):
    return type(default)(default) if isinstance(default, dict | list) else default


def _value(reader: _Table, key: Key, value):
    """Check one given value (or each of a table or array of them)."""
    path = ".".join(p for p in (reader.section, key.name) if p)
    if key.each == "name":
        if not isinstance(value, dict):
            reader.fail(key.name, "must be a table")
        return {name: _one(reader.source, f"{path}.{name}", key, v) for name, v in value.items()}
    if key.each == "item":
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            reader.fail(key.name, f"must be an array of tables ([[{path}]])")
        return [_one(reader.source, f"{path}[{i + 1}]", key, v) for i, v in enumerate(value)]
    return _one(reader.source, path, key, value)


def _one(source: str, path: str, key: Key, value):
    """Check a single value of the key's kind, at the dotted ``path``."""
    section, _, name = path.rpartition(".")
    reader = _Table(source, section, {name: value}, {name})
    if isinstance(key.kind, tuple):
        if not isinstance(value, dict):
            reader.fail(name, "must be a table")
        value = validate(value, key.kind, source, path)
    else:
        _kind(reader, name, key.kind, value)
    if key.kind == "list":
        if not value and key.default is REQUIRED:
            reader.fail(name, "must not be empty")
        if key.item:
            for i, item in enumerate(value):
                _kind(_Table(source, path, {str(i + 1): item}, {str(i + 1)}), str(i + 1),
                      key.item, item)  # fmt: skip
    if key.choices and value not in key.choices:
        reader.fail(name, f"must be one of {', '.join(map(repr, key.choices))}, got {value!r}")
    problem = key.check(value) if key.check else ""
    if problem:
        reader.fail(name, problem)
    return value


def _kind(reader: _Table, name: str, kind: str, value) -> None:
    if kind == "number":
        reader.number(name)
    elif kind == "integer":
        reader.integer(name, minimum=0)
    elif kind == "boolean":
        reader.boolean(name, None)
    elif kind == "string" and not (isinstance(value, str) and value):
        reader.fail(name, f"must be a non-empty string, got {value!r}")
    elif kind == "list" and not isinstance(value, list):
        reader.fail(name, f"must be a list, got {value!r}")
    elif kind == "table" and not isinstance(value, dict):
        reader.fail(name, "must be a table")


def modes(item: str) -> tuple[Key, ...]:
    """Return the keys ``full`` and ``quick``: a list of ``item`` values per mode."""
    return (Key("full", "list", item=item), Key("quick", "list", item=item))


def positive(value) -> str:
    """'' if every number of value (one or a list) is positive, else the problem."""
    values = value if isinstance(value, list) else [value]
    return "" if all(v > 0 for v in values) else f"must be positive, got {value!r}"


@dataclass(frozen=True)
class Outcome:
    """What a study's run returns: its tables (by file stem), figures and verdict.

    ``summary``: one line, the verdict; ``passed``: whether the study found what it checks.
    """

    tables: dict[str, Any]
    figures: list[Path] = field(default_factory=list)
    summary: str = ""
    passed: bool = True


@dataclass(frozen=True)
class Study:
    """A study of ``beadcol bench``: ``--only NAME`` runs it with its data file's settings.

    ``module``: the module with ``KEYS`` and ``run``; ``seconds``: its wall time (s) on 2
    cores, full and ``--quick``, what ``beadcol bench`` says before it starts.
    """

    name: str
    module: str
    seconds: tuple[float, float]

    def code(self):
        """Import and return the study's module."""
        return importlib.import_module(self.module)

    def settings(self) -> dict:
        """Read ``data/studies/NAME.toml`` and check it against the module's ``KEYS``."""
        from beadcol.harness.studies import files

        path = files.folder() / f"{self.name}.toml"
        return validate(files.read(self.name), self.code().KEYS, files.label(path))

    def run(self, out, quick: bool = False, **options) -> Outcome:
        """Run the study into the folder ``out`` (``--quick``: its quick mode)."""
        return self.code().run(self.settings(), Path(out), quick, **options)
