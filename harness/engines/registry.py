"""The engine registry: built-in engines, plug-ins from entry points, classes from Python."""

from __future__ import annotations

import importlib
import math
import os
import re
from functools import cache
from importlib import metadata
from pathlib import Path
from typing import Any

from beadcol.harness.engines.base import MODELS, Engine
from beadcol.harness.engines.process import one_line
from beadcol.harness.reader import InputError, read_toml
from beadcol.harness.scene import OptionSection

ENTRY_POINT_GROUP = "beadcol.engines"
# The built-in engines, as "module:class" (imported when first asked for).
BUILTIN = {
    "native": "beadcol.harness.engines.native:NativeEngine",
    "native-secant": "beadcol.harness.engines.native:NativeSecant",
    "native-euler": "beadcol.harness.engines.native:NativeEuler",
    "native-ahead": "beadcol.harness.engines.native:NativeAhead",
    "native-predictor": "beadcol.harness.engines.native:NativePredictor",
    "native-richardson": "beadcol.harness.engines.native:NativeRichardson",
    "lammps": "beadcol.harness.engines.lammps.engine:LammpsEngine",
    "kratos": "beadcol.harness.engines.kratos.engine:KratosEngine",
    "liggghts": "beadcol.harness.engines.liggghts.engine:LiggghtsEngine",
    "linear": "beadcol.harness.engines.references:LinearEngine",
    "bessel": "beadcol.harness.engines.references:BesselEngine",
    "yade": "beadcol.harness.engines.yade.engine:YadeEngine",
    "esys": "beadcol.harness.engines.esys.engine:EsysEngine",
}
_registered: dict[str, type[Engine]] = {}


def _load(target: str, where: str) -> type[Engine]:
    module, _, attr = target.partition(":")
    try:
        cls = getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as err:
        raise InputError(f"{where}: cannot load engine {target!r}: {err}") from None
    why = _not_an_engine(cls)
    if why:
        raise InputError(f"{where}: {target!r}: {why}")
    return cls


def _not_an_engine(cls) -> str:
    """Why cls cannot be an engine ('' when it can)."""
    if not (isinstance(cls, type) and issubclass(cls, Engine)):
        return "not a subclass of beadcol.harness.engines.Engine"
    if not cls.name:
        return "has no name"
    if cls.model not in MODELS:
        return f"model {cls.model!r} is not one of {', '.join(MODELS)}"
    return ""


@cache
def _plugins() -> dict[str, str]:
    """Entry points of other packages: engine name -> "module:class"."""
    return {ep.name: ep.value for ep in metadata.entry_points(group=ENTRY_POINT_GROUP)}


ENGINES_FILE = "BEADCOL_ENGINES"  # environment variable: the engines file (named commands)


# The kinds of engine an engines file names: kind -> "module:class" whose ``configure(name,
# table, where)`` returns the engine of one ``[engine.NAME]`` table (imported when named).
KINDS = {
    "lammps-executable": "beadcol.harness.engines.lammps.executable:LammpsExecutable",
    "command": "beadcol.harness.engines.command.engine:CommandEngine",
}
ENGINE_NAME = re.compile(r"[A-Za-z][A-Za-z0-9_-]*")
MAX_TIMEOUT_S = 1e7  # s: a time limit beyond this is a mistake (inf, a typo)


@cache
def _configured(path: str) -> dict[str, type[Engine]]:
    """Return the engines file's engines, by name.

    InputError naming the file and key for a table that is not an engine of a known kind,
    and for a name taken by a built-in or a plug-in (the command would never be reached: the
    other would run in its place).
    """
    found = read_engines_file(path) if path else {}
    for name in found:
        if name in BUILTIN:
            raise InputError(f"{path}: engine.{name}: name taken by the built-in engine "
                             f"{name!r}; give this command another name")  # fmt: skip
        if name in _plugins():
            raise InputError(f"{path}: engine.{name}: name taken by the plug-in engine {name!r} "
                             f"({_plugins()[name]}); give this command another name")  # fmt: skip
    return found


def read_engines_file(path: str | Path) -> dict[str, type[Engine]]:
    """Read an engines file: name -> engine class, each by its kind's ``configure``."""
    source = str(path)
    data = read_toml(path)
    table = data.get("engine")
    if set(data) - {"engine"} or not isinstance(table, dict):
        raise InputError(f"{source}: must hold [engine.NAME] tables only")
    out = {}
    for name, spec in table.items():
        where = f"{source}: engine.{name}"
        if not ENGINE_NAME.fullmatch(name):
            raise InputError(f"{where}: a name of letters, digits, '_' and '-'")
        if not isinstance(spec, dict):
            raise InputError(f"{where}: must be a table")
        kind = spec.get("kind")
        if not isinstance(kind, str) or kind not in KINDS:
            known = " or ".join(repr(k) for k in KINDS)
            raise InputError(f"{where}.kind: must be {known}, got {kind!r}")
        cls: Any = _load(KINDS[kind], where)  # each kind's class has ``configure``
        out[name] = cls.configure(name, spec, where)
    return out


def command_of(spec: dict, where: str) -> tuple[str, ...]:
    """Return an engines file table's ``command``: a non-empty list of non-empty strings."""
    command = spec.get("command")
    if not (isinstance(command, list) and command and all(isinstance(c, str) and c
                                                           and "\x00" not in c
                                                           for c in command)):  # fmt: skip
        raise InputError(f"{where}.command: must be a non-empty list of non-empty strings")
    return tuple(command)


def timeout_of(spec: dict, where: str, default: float = 3600.0) -> float:
    """Return an engines file table's ``timeout_s``: seconds in (0, MAX_TIMEOUT_S]."""
    timeout = spec.get("timeout_s", default)
    if (isinstance(timeout, bool) or not isinstance(timeout, int | float)
            or not math.isfinite(timeout) or not 0 < timeout <= MAX_TIMEOUT_S):  # fmt: skip
        got = one_line(repr(timeout), 60)
        raise InputError(f"{where}.timeout_s: must be a finite number of seconds above 0 "
                         f"and at most {MAX_TIMEOUT_S:g}, got {got}")  # fmt: skip
    return float(timeout)


def configured() -> dict[str, type[Engine]]:
    """Return the engines named in the engines file (``BEADCOL_ENGINES``), by name."""
    return _configured(os.environ.get(ENGINES_FILE, ""))


def names() -> list[str]:
    """Every engine name: built-ins, plug-ins, the engines file's, classes from Python."""
    out = list(BUILTIN)
    out += [n for n in _plugins() if n not in out]
    out += [n for n in configured() if n not in out]
    return out + [n for n in _registered if n not in out]


def register(cls: type[Engine]) -> type[Engine]:
    """Make an Engine subclass known by its name (usable as a class decorator)."""
    why = _not_an_engine(cls)
    if why:
        raise TypeError(f"{cls!r}: {why}")
    taken = BUILTIN.get(cls.name) or _plugins().get(cls.name)
    if taken and taken != f"{cls.__module__}:{cls.__qualname__}":
        raise TypeError(f"{cls!r}: the name {cls.name!r} is taken by {taken}")
    _registered[cls.name] = cls
    return cls


@cache
def _by_name(name: str) -> type[Engine]:
    if name in _registered:
        return _registered[name]
    if name in BUILTIN:
        return _load(BUILTIN[name], "engine")
    if name in _plugins():
        return _load(_plugins()[name], f"entry point {ENTRY_POINT_GROUP}")
    if ":" in name:  # "module:class" of an engine a worker process has not registered
        return register(_load(name, "engine"))
    raise InputError(f"--engine: unknown engine {name!r} (known: {', '.join(names())})")


def get(engine: str | type[Engine]) -> type[Engine]:
    """Return the engine class of a name, a "module:class" path, or a class."""
    if isinstance(engine, type):
        return register(engine)
    if engine in _registered:
        return _registered[engine]
    named = configured()  # not cached by name: another engines file may name it otherwise
    if engine in named:
        return named[engine]
    return _by_name(engine)


def recorded(engine: str) -> dict[str, str]:
    """Return what ``versions.json`` records of an engine, as {key: text}.

    ``engine NAME``: its version, or ``unavailable: WHY`` (with the version its probe found,
    when it found one), from one probe; ``engine NAME command``: the command line it runs,
    its programs resolved to absolute paths (engines that run one: ``commands``).
    """
    try:
        cls = get(engine)
        probed = getattr(cls, "probed", None)
        version, why = probed() if probed else (cls.version(), cls.unavailable())
        command = cls.command_text() if hasattr(cls, "command_text") else ""
    except Exception as err:  # noqa: BLE001 - recorded, not fatal
        return {f"engine {engine}": f"unavailable: {err}"}
    text = version
    if why:
        found = f" (its probe found version {version})" if version and version not in why else ""
        text = f"unavailable: {why}{found}"
    out = {f"engine {cls.name}": text}
    if command:
        out[f"engine {cls.name} command"] = command
    return out


def path_of(engine: str | type[Engine]) -> str:
    """Return what a fresh process needs to find the engine: its name, or "module:class"."""
    cls = get(engine)
    if cls.name in BUILTIN or cls.name in _plugins() or cls.name in configured():
        return cls.name
    return f"{cls.__module__}:{cls.__qualname__}"


def option_sections() -> list[OptionSection]:
    """List the scene sections of every engine that has one (engines that fail to load: none)."""
    out = []
    for name in names():
        try:
            cls = get(name)
        except InputError:
            continue
        if cls.options is not None:
            out.append(cls.options)
    return out
