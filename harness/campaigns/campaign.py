"""Campaign files: a base scene, sweep axes over any scene key, the engines; the cases."""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from beadcol.harness import engines as registry
from beadcol.harness.engines.tolerance import RELATIONS
from beadcol.harness.progress import bars_allowed
from beadcol.harness.scene import (
    ALTERNATIVES,
    InputError,
    apply_setting,
    read_toml,
    scene_from_dict,
)
from beadcol.harness.shipped import locate

KINDS = ("response", "onset")
SECTIONS = {"campaign", "set", "axis", "only", "onset", "verdict"}
CAMPAIGN_KEYS = {"name", "description", "scene", "engines", "kind", "max_cases"}
AXIS_KEYS = {"key", "values", "start", "stop", "num", "spacing"}
ONSET_KEYS = {"tolerance"}
VERDICT_KEYS = {"gating"}
MAX_CASES = 10_000  # larger grids are refused unless campaign.max_cases allows them
MIN_ONSET_TOLERANCE = 1e-15  # ~5 doubles' spacing (2.2e-16 relative): the narrowest bracket
NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,99}$")  # a campaign name is a folder name


@dataclass(frozen=True)
class CaseSpec:
    """One case: what a worker needs to run it (plain data, picklable)."""

    key: str  # identity in the results store
    label: str  # the sweep coordinates, e.g. "drive.Omega=0.5 column.b=0.03"
    engine: str
    scene: dict  # the scene as nested dicts, validated
    source: str
    onset_tolerance: float | None = None  # onset cases: relative bracket width on Gamma


@dataclass
class Campaign:
    """A parsed and validated campaign."""

    name: str
    kind: str
    engines: list[str]
    axes: list[tuple[str, list]]
    cases: list[CaseSpec] = field(default_factory=list)
    source: str = ""
    text: str = ""
    gating: tuple[str, ...] = RELATIONS  # the classes of comparison that gate the verdict


def _fail(source: str, where: str, what: str):
    raise InputError(f"{source}: {where}: {what}")


def _axis_values(source: str, i: int, axis: dict) -> tuple[str, list]:
    where = f"axis[{i}]"
    if not isinstance(axis, dict):
        _fail(source, where, "must be a table")
    unknown = set(axis) - AXIS_KEYS
    if unknown:
        _fail(source, f"{where}.{sorted(unknown)[0]}", "unknown key")
    key = axis.get("key")
    if not isinstance(key, str) or "." not in key:
        _fail(source, f"{where}.key", "must be a dotted scene key such as drive.Omega")
    if "values" in axis:
        if {"start", "stop", "num", "spacing"} & set(axis):
            _fail(source, f"{where}.values", "give values or start/stop/num/spacing, not both")
        values = axis["values"]
        if not isinstance(values, list) or not values:
            _fail(source, f"{where}.values", "must be a non-empty list")
        for j, value in enumerate(values):
            if _member(value, values[:j]):
                _fail(source, f"{where}.values", f"{value!r} is given twice")
        return key, values
    for name in ("start", "stop", "num"):
        if name not in axis:
            _fail(source, f"{where}.{name}", "missing (give values or start, stop, num)")
    start, stop, num = axis["start"], axis["stop"], axis["num"]
    if any(isinstance(x, bool) or not isinstance(x, int | float) for x in (start, stop)) or (
        isinstance(num, bool) or not isinstance(num, int)
    ):
        _fail(source, where, "start, stop must be numbers and num an integer")
    spacing = axis.get("spacing", "linear")
    if num < 1 or spacing not in ("linear", "log") or (spacing == "log" and min(start, stop) <= 0):
        _fail(source, where, "num >= 1; spacing 'linear' or 'log' (log needs positive bounds)")
    if num > MAX_CASES:
        _fail(source, f"{where}.num", f"at most {MAX_CASES} values on one axis, got {num}")
    if num > 1 and start == stop:
        _fail(source, where, f"start = stop gives {num} equal values")
    with np.errstate(all="ignore"):
        grid = np.geomspace(start, stop, num) if spacing == "log" else np.linspace(start, stop, num)
    if not np.all(np.isfinite(grid)):
        _fail(source, where, "start and stop overflow between them: give a finite range")
    values = [float(x) for x in grid]
    if len(set(values)) < len(values):
        _fail(source, where, f"start, stop and num give repeated values ({start!r} to {stop!r})")
    return key, values


def _form(key: str) -> tuple[str, tuple[str, ...]] | None:
    """Return (section, forms) of a quantity that has several forms, else None."""
    section, _, name = key.partition(".")
    for forms in ALTERNATIVES:
        if name in forms:
            return section, forms
    return None


def _one_form_each(source: str, where: str, keys: list[str]) -> None:
    """Refuse two keys that set one quantity (one key twice, or two of its forms)."""
    seen: dict = {}
    for key in keys:
        quantity = _form(key) or key
        if quantity in seen:
            other = seen[quantity]
            what = "twice" if other == key else f"with {other} (two forms of one quantity)"
            _fail(source, f"{where} {key}", f"given {what}")
        seen[quantity] = key


def _member(value, values: list) -> bool:
    """Value is in values (numbers compared to 1e-9 relative, so 0.3 matches a grid's 0.3)."""
    number = isinstance(value, float | int) and not isinstance(value, bool)
    return any(
        math.isclose(value, v, rel_tol=1e-9)
        if number and isinstance(v, float | int)
        else value == v
        for v in values
    )


def _digest(data) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True, default=repr).encode()).hexdigest()[:16]


def load_campaign(path: str | Path, engines: list[str] | None = None) -> Campaign:
    """Read and validate a campaign file and every case it defines.

    engines: in place of the file's ``campaign.engines`` (regress --against).
    """
    source = str(path)
    data = read_toml(path)
    for section in data:
        if section not in SECTIONS:
            allowed = ", ".join(sorted(SECTIONS))
            _fail(source, f"[{section}]", f"unknown section (allowed: {allowed})")
    head = data.get("campaign")
    if not isinstance(head, dict):
        _fail(source, "[campaign]", "missing section")
    for key in head:
        if key not in CAMPAIGN_KEYS:
            allowed = ", ".join(sorted(CAMPAIGN_KEYS))
            _fail(source, f"campaign.{key}", f"unknown key (allowed: {allowed})")
    name = head.get("name", Path(path).stem)
    if not isinstance(name, str) or not NAME.match(name):
        _fail(source, "campaign.name", "must be a name of letters, digits, '_', '.', '-' "
              f"(at most 100, starting with a letter or digit), got {name!r}")  # fmt: skip
    kind = head.get("kind", "response")
    if kind not in KINDS:
        _fail(source, "campaign.kind", f"must be one of {KINDS}, got {kind!r}")
    engines = _engine_names(source, engines or head.get("engines", registry.names()[:1]))
    for i, engine in enumerate(engines):
        if engine in engines[:i]:
            _fail(source, "campaign.engines", f"{engine!r} is listed twice")
    max_cases = head.get("max_cases", MAX_CASES)
    if isinstance(max_cases, bool) or not isinstance(max_cases, int) or max_cases < 1:
        _fail(source, "campaign.max_cases", f"must be a positive integer, got {max_cases!r}")
    if "scene" not in head:
        _fail(source, "campaign.scene", "missing: the base scene file")
    if not isinstance(head["scene"], str):
        _fail(source, "campaign.scene", "must be the path of a scene file (a string)")
    for section in ("set", "only", "onset", "verdict"):
        if not isinstance(data.get(section, {}), dict):
            _fail(source, f"[{section}]", "must be a table")
    if not isinstance(data.get("axis", []), list):
        _fail(source, "[[axis]]", "must be an array of tables")
    tolerance = _onset_tolerance(source, kind, data.get("onset"))
    gating = _gating(source, data.get("verdict", {}))
    try:
        base_path, base_source = locate("scene", head["scene"], Path(path).parent)
        base = read_toml(base_path, base_source)
    except InputError as err:
        raise InputError(f"{source}: campaign.scene: {err}") from None
    sections = registry.option_sections()
    settings = data.get("set", {})
    _one_form_each(source, "set", list(settings))
    for key, value in settings.items():
        apply_setting(base, key, value, f"{source}: set", replace_forms=True, sections=sections)
    axes = [_axis_values(source, i, a) for i, a in enumerate(data.get("axis", []))]
    _one_form_each(source, "axis", [k for k, _ in axes])
    swept = {_form(k) or k: k for k, _ in axes}
    for key in settings:  # the axis would replace it at every point: silently ignored
        axis = swept.get(_form(key) or key)
        if axis:
            what = "sweeps it" if axis == key else "sweeps another form of it"
            _fail(source, f"set {key}", f"axis {axis} {what}, and would override it at every "
                  "point: drop one of them")  # fmt: skip
    if kind == "onset":
        for key, _ in axes:
            if _form(key) and key.startswith("drive.") and "Gamma" in _form(key)[1]:
                _fail(source, f"axis {key}", "an onset campaign finds the amplitude itself")
    size = math.prod(len(values) for _, values in axes) * len(engines)
    if size > max_cases:
        _fail(source, "[[axis]]", f"the grid has {size} cases, above campaign.max_cases = "
              f"{max_cases}: raise it if that many are meant")  # fmt: skip
    only = _only(source, data.get("only", {}), engines, dict(axes))
    campaign = Campaign(name, kind, engines, axes, source=source, text=_text(path),
                        gating=gating)  # fmt: skip
    keys = [k for k, _ in axes]
    labels: dict[str, str] = {}
    paths = {engine: registry.path_of(engine) for engine in engines}
    points = math.prod(len(values) for _, values in axes)
    bar = _Progress(source, points)
    for point in itertools.product(*(values for _, values in axes)):
        bar.update()
        coords = dict(zip(keys, point, strict=True))
        label = " ".join(f"{k}={v}" for k, v in coords.items()) or "base"
        scene_data = _copy(base)
        for key, value in coords.items():
            apply_setting(scene_data, key, value, f"{source}: axis {key}", replace_forms=True,
                          sections=sections)  # fmt: skip
        try:  # the validation reads scene_data, never changes it: no copy of it
            scene = scene_from_dict(scene_data, base_source, sections)
        except InputError as err:
            bar.close()
            raise InputError(f"{source}: case {label}: {err}") from None
        if kind == "onset":
            resolved = scene.resolved()
            resolved.pop("drive.amplitude")
        else:
            scene_id = scene.scene_id  # a hash of the resolved scene: once per point
        for engine in engines:
            subset = only.get(engine, {})
            if not all(_member(coords[k], v) for k, v in subset.items()):
                continue
            if kind == "onset":
                key = f"onset-{_digest([resolved, engine, tolerance])}-{engine}"
            else:
                key = f"{scene_id}-{engine}"
            if key in labels:
                bar.close()
                _fail(source, f"case {label}", f"is the same {engine} case as {labels[key]}")
            labels[key] = label
            campaign.cases.append(
                CaseSpec(key, label, paths[engine], scene_data, base_source, tolerance)
            )
    bar.close()
    if not campaign.cases:
        _fail(source, "[campaign]", "defines no case")
    return campaign


PROGRESS_AFTER_S = 2.0  # a grid still being built after this long says so


class _Progress:
    """How far the grid's expansion is: a progress bar, or (no bars) one line, once slow.

    Each point's scene is validated (a few ms), so 100,000 points take minutes; a grid
    built within ``PROGRESS_AFTER_S`` shows nothing.
    """

    def __init__(self, source: str, points: int):
        from tqdm import tqdm

        self.source, self.points, self.done, self.said = source, points, 0, False
        self.start = time.perf_counter()
        self.bar = tqdm(total=points, unit="point", desc=f"{Path(source).name}: grid",
                        delay=PROGRESS_AFTER_S, disable=not bars_allowed(), file=sys.stderr,
                        leave=False)  # fmt: skip

    def update(self) -> None:
        self.done += 1
        self.bar.update()
        if self.said or not self.bar.disable:
            return
        elapsed = time.perf_counter() - self.start
        if elapsed >= PROGRESS_AFTER_S:
            self.said = True
            left = elapsed / self.done * (self.points - self.done)
            print(f"beadcol: {self.source}: building and validating {self.points} grid points "
                  f"({self.done} in {elapsed:.0f} s, about {left:.0f} s to go)",
                  file=sys.stderr, flush=True)  # fmt: skip

    def close(self) -> None:
        self.bar.close()


def _copy(base: dict) -> dict:
    """Return a copy of a scene's sections that ``apply_setting`` may change (scalars shared)."""
    return {
        name: {k: copy.deepcopy(v) if isinstance(v, dict | list) else v for k, v in table.items()}
        if isinstance(table, dict) else copy.deepcopy(table)
        for name, table in base.items()
    }  # fmt: skip


def _text(path) -> str:
    return Path(path).read_bytes().decode("utf-8")  # read_toml has read it already


def _onset_tolerance(source: str, kind: str, table) -> float | None:
    """[onset] tolerance of an onset campaign (an [onset] table elsewhere is an error)."""
    if kind != "onset":
        if table is not None:
            _fail(source, "[onset]", 'only for campaign.kind = "onset"')
        return None
    table = table or {}
    for key in table:
        if key not in ONSET_KEYS:
            _fail(source, f"onset.{key}", f"unknown key (allowed: {', '.join(sorted(ONSET_KEYS))})")
    tolerance = table.get("tolerance", 1e-3)
    if (
        isinstance(tolerance, bool)
        or not isinstance(tolerance, float | int)
        or not (0 < tolerance < 0.5)
    ):
        _fail(source, "onset.tolerance", "must be a number between 0 and 0.5")
    if tolerance < MIN_ONSET_TOLERANCE:
        _fail(source, "onset.tolerance", f"must be at least {MIN_ONSET_TOLERANCE:g}, got "
              f"{tolerance!r}: doubles next to each other differ by 2.2e-16 relative, so no "
              "bracket of Gamma_c is narrower")  # fmt: skip
    return float(tolerance)


def _engine_names(source: str, engines) -> list[str]:
    """campaign.engines: names, or "module:Class" of an engine class (taken by its name)."""
    if isinstance(engines, list):
        for i, engine in enumerate(engines):
            if isinstance(engine, str) and ":" in engine:
                try:
                    engines[i] = registry.get(engine).name
                except InputError as err:
                    _fail(source, "campaign.engines", str(err))
    known = registry.names()
    if (not isinstance(engines, list) or not engines
            or any(not isinstance(e, str) or e not in known for e in engines)):  # fmt: skip
        _fail(source, "campaign.engines",
              f"must be a list of engines from {', '.join(known)}, got {engines!r}")  # fmt: skip
    return engines


def _gating(source: str, table: dict) -> tuple[str, ...]:
    """[verdict] gating: the classes of comparison that gate (default: every class)."""
    for key in table:
        if key not in VERDICT_KEYS:
            _fail(source, f"verdict.{key}", f"unknown key (allowed: {', '.join(VERDICT_KEYS)})")
    gating = table.get("gating", list(RELATIONS))
    if not isinstance(gating, list) or any(g not in RELATIONS for g in gating):
        _fail(source, "verdict.gating", "must be a list of classes from "
              f"{', '.join(map(repr, RELATIONS))}, got {gating!r}")  # fmt: skip
    if len(set(gating)) < len(gating):
        _fail(source, "verdict.gating", "lists a class twice")
    return tuple(gating)


def verdict_gating(path: str | Path) -> tuple[str, ...]:
    """Return the ``[verdict] gating`` of a campaign file alone (its other sections not checked)."""
    data = read_toml(path)
    table = data.get("verdict", {})
    if not isinstance(table, dict):
        _fail(str(path), "[verdict]", "must be a table")
    return _gating(str(path), table)


def _only(source: str, only: dict, engines: list[str], axes: dict) -> dict:
    """[only.ENGINE] subsets: every key an axis, every value a point of that axis."""
    for engine, subset in only.items():
        if engine not in engines or not isinstance(subset, dict):
            _fail(source, f"only.{engine}", "must be a table for one of campaign.engines")
        for key, values in subset.items():
            if key not in axes or not isinstance(values, list) or not values:
                _fail(source, f"only.{engine}.{key}", "must list values of one of the axes")
            for value in values:
                if not _member(value, axes[key]):
                    _fail(source, f"only.{engine}.{key}",
                          f"{value!r} is not a value of the axis {key}")  # fmt: skip
    return only
