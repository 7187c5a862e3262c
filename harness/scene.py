"""Scene files (TOML): loading, ``--set`` overrides, validation and resolution to SI numbers.

Every error is a :class:`reader.InputError` whose text is one line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from beadcol.harness.contact import CONTACT_KEYS, contact_column, contact_key
from beadcol.harness.reader import InputError, Reader, parse_override, read_toml
from beadcol.reference_solver import params
from beadcol.reference_solver.params import Column, Drive
from beadcol.reference_solver.response import WINDOWS
from beadcol.reference_solver.solver import Run, UnstableStep, time_step

DEFAULT_GRAVITY = 9.81

# section -> allowed keys; forms of one quantity are listed in ALTERNATIVES
KEYS = {
    "column": {
        "n_beads", "radius", "density", "mu", "alpha", "length", "kappa", "b", "beta",
        "gravity", "clip_attractive", "length_convention",
    },
    "drive": {"kind", "amplitude", "Gamma", "omega", "Omega", "frequency", "phase", "ramp_periods"},
    "run": {"transient_periods", "periods", "dt", "tolerance", "steady"},
    "measure": {"response", "separation", "trajectory", "window"},
    "contact": CONTACT_KEYS,
}  # fmt: skip
REQUIRED_SECTIONS = ("column", "drive")
# forms of one quantity: a scene gives exactly one of each group
ALTERNATIVES = (("omega", "Omega", "frequency"), ("amplitude", "Gamma"), ("b", "beta"))
MAX_STEPS = 1e11
MAX_BEADS = 1_000_000
MIN_AMPLITUDE = 1e-200  # in bead radii: smaller drives underflow in the response


@dataclass(frozen=True)
class OptionSection:
    """An engine's own section of a scene file: its keys, their defaults and choices.

    A key listed in ``choices`` takes one of those values; any other key takes a value of
    its default's type. The section's values enter the scene id when the scene gives the
    section, or always when ``in_scene_id`` (so that ids do not depend on which engines
    are installed, only built-in sections are hashed when absent).
    """

    section: str
    defaults: Mapping[str, Any]
    choices: Mapping[str, tuple] = field(default_factory=dict)
    in_scene_id: bool = False

    def resolve(self, given: Mapping[str, Any]) -> dict[str, Any]:
        """Return the section's values: defaults, then what the scene gives."""
        return {**self.defaults, **given}


@dataclass(frozen=True)
class Scene:
    """A resolved scene: what every engine takes.

    ``options``: the engines' own sections, section name -> key -> value.
    """

    column: Column
    drive: Drive
    run: Run
    options: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    source: str = ""

    def resolved(self) -> dict:
        """Flat dict of the SI numbers and choices that define the scene (hashed for its id)."""
        out = {f"column.{k}": v for k, v in asdict(self.column).items()
               if not (k == "law" and v is None)}  # the paper's law: ids as before  # fmt: skip
        out.update({f"drive.{k}": v for k, v in asdict(self.drive).items()})
        out.update(
            {
                f"run.{k}": v
                for k, v in asdict(self.run).items()
                if not (k == "steady" and v is None)
            }
        )  # automatic: ids as before
        for section, values in self.options.items():
            out.update({f"{section}.{k}": v for k, v in values.items()})
        return out

    @property
    def scene_id(self) -> str:
        """Stable 16-hex-digit hash of the resolved scene."""
        text = json.dumps(self.resolved(), sort_keys=True, default=repr)
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    @property
    def Omega(self) -> float:
        """Dimensionless drive frequency omega T."""
        return self.drive.omega * self.column.time_scale

    @property
    def Gamma(self) -> float:
        """Peak drive acceleration over g."""
        return self.drive.Gamma(self.column.gravity)


def apply_setting(data: dict, key: str, value, source: str, replace_forms: bool = False,
                  sections: Sequence[OptionSection] = ()):  # fmt: skip
    """Set the dotted key of a scene dict (after checking it is a scene key).

    replace_forms: drop the other forms of the same quantity (a campaign axis over Gamma
    replaces the base scene's amplitude). sections: the engines' option sections.
    """
    section, _, name = key.partition(".")
    options = {s.section: set(s.defaults) for s in sections}
    if name not in KEYS.get(section, options.get(section, set())):
        raise InputError(f"{source}: {key}: unknown key", key)
    table = data.setdefault(section, {})
    if not isinstance(table, dict):
        raise InputError(f"{source}: [{section}] is not a table", key)
    if replace_forms:
        for forms in ALTERNATIVES:
            if name in forms:
                for other in forms:
                    table.pop(other, None)
    table[name] = value


def load_scene(
    path: str | Path, overrides: Sequence[str] = (), sections: Sequence[OptionSection] = (),
    source: str | None = None,
) -> Scene:  # fmt: skip
    """Read, override and validate a scene file (source: its name in rows and messages).

    An override of one form of a quantity replaces the file's other forms (``--set
    drive.Gamma=0.5`` on a scene that gives ``amplitude``), as a campaign's ``[set]`` does;
    two overrides of one quantity in different forms are refused.
    """
    source = str(path) if source is None else source
    data = read_toml(path, source)
    given: dict[str, str] = {}
    for text in overrides:
        section, key, value = parse_override(text)
        dotted = f"{section}.{key}"
        for other in _other_forms(section, key):
            if other in given:
                raise InputError(f"--set {text}: {dotted}: given with --set {given[other]} "
                                 "(two forms of one quantity)", dotted)  # fmt: skip
        apply_setting(data, dotted, value, f"--set {text}", replace_forms=True,
                      sections=sections)  # fmt: skip
        given[dotted] = text
    try:
        return scene_from_dict(data, source, sections)
    except InputError as err:
        if err.key in given:  # the bad value came from the command line
            message = str(err).replace(f"{source}: ", f"--set {given[err.key]}: ", 1)
            raise InputError(message, err.key) from None
        raise


def _other_forms(section: str, name: str) -> list[str]:
    """Return the dotted keys of the other forms of the quantity section.name (none: [])."""
    for forms in ALTERNATIVES:
        if name in forms:
            return [f"{section}.{other}" for other in forms if other != name]
    return []


def scene_from_dict(data: dict, source: str = "<scene>",
                    sections: Sequence[OptionSection] = ()) -> Scene:  # fmt: skip
    """Validate a scene given as nested dicts (the parsed TOML).

    sections: the option sections of the engines (``beadcol.harness.engines.option_sections()``).
    """
    by_name = {s.section: s for s in sections}
    for section in data:
        if section not in KEYS and section not in by_name:
            allowed = ", ".join([*KEYS, *by_name])
            raise InputError(f"{source}: [{section}]: unknown section (allowed: {allowed})")
    for section in REQUIRED_SECTIONS:
        if section not in data:
            raise InputError(f"{source}: [{section}]: missing section")
    col = Reader(source, "column", data["column"], KEYS["column"])
    drv = Reader(source, "drive", data["drive"], KEYS["drive"])
    run = Reader(source, "run", data.get("run", {}), KEYS["run"])
    mea = Reader(source, "measure", data.get("measure", {}), KEYS["measure"])

    contact = None
    if "contact" in data:
        contact = Reader(source, "contact", data["contact"], KEYS["contact"])
    stiffness = next((k for k in ("kappa", "mu") if col.has(k)), "mu")
    if contact is not None:
        column = _in_range(contact, contact_key(contact), lambda: _column(col, contact))
    else:
        column = _in_range(col, stiffness, lambda: _column(col))
    law_reader, law_key = (contact, contact_key(contact)) if contact else (col, stiffness)
    _in_range(law_reader, law_key, lambda: (column.time_scale, column.mass * column.gravity))
    frequency = drv.one_of(("omega", "Omega", "frequency"))
    drive = _in_range(drv, frequency, lambda: _drive(drv, column))
    _in_range(drv, frequency, lambda: (drive.omega, drive.period, drive.omega**2))
    _in_range(drv, drv.one_of(("amplitude", "Gamma")),
              lambda: (drive.amplitude, drive.Gamma(column.gravity)))  # fmt: skip
    xi = column.rest_overlaps(drive.kind)  # with a wall drive, contact 0 is the wall's
    wall = drive.kind == "wall"
    if wall and xi[0] >= column.radius:  # named at the wall's own key, when it has one
        wall_key = next((k for k in ("wall_k_n", "wall_young", "wall_poisson")
                         if contact is not None and contact.has(k)), law_key)  # fmt: skip
        law_reader.fail(wall_key, f"too soft: the wall's rest overlap {xi[0]:.6g} m is not "
                        f"below the bead radius {column.radius:.6g} m")  # fmt: skip
    bottom = xi[1:] if wall else xi  # the pairs; the lowest carries the most
    if bottom.size and bottom[0] >= column.radius:
        law_reader.fail(law_key, f"too soft: the bottom rest overlap {bottom[0]:.6g} m is not "
                        f"below the bead radius {column.radius:.6g} m")  # fmt: skip
    transient = run.number("transient_periods", 20.0, nonnegative=True)
    periods = run.number("periods", 20.0, positive=True)
    if mea.boolean("response", True) and not (periods >= 1 and periods.is_integer()):
        run.fail("periods", f"must be a whole number of drive periods (at least 1) when the "
                 f"response is measured, got {periods!r}")  # fmt: skip
    if drive.ramp_periods > transient:
        drv.fail("ramp_periods", f"must not exceed run.transient_periods = {transient:g}")
    dt = run.table.get("dt", "auto")
    if dt == "auto":
        dt = None
    elif isinstance(dt, str):
        run.fail("dt", f'must be "auto" or a number of seconds, got {dt!r}')
    else:
        dt = run.number("dt", positive=True)
    tolerance = None
    if "tolerance" in run.table:
        tolerance = run.number("tolerance", positive=True)
        if not tolerance < 1:
            run.fail("tolerance", f"must be a relative error below 1, got {tolerance!r}")
        if dt is not None:
            run.fail("tolerance", 'chooses the step: give dt = "auto" with it')
    steady = None  # automatic: run.tolerance, else reference_solver.accuracy.STEADY
    if run.table.get("steady") is False:
        steady = math.inf  # off: measured after the scene's transient, whatever it is
    elif "steady" in run.table:
        steady = run.number("steady", positive=True)
        if not steady < 1:
            run.fail("steady", f"must be a relative change below 1 (or false), got {steady!r}")
    measure = Run(
        transient_periods=transient,
        periods=periods,
        dt=dt,
        tolerance=tolerance,
        steady=steady,
        window=mea.choice("window", WINDOWS, "hann"),
        response=mea.boolean("response", True),
        separation=mea.boolean("separation", True),
        trajectory=mea.boolean("trajectory", False),
    )
    if dt is not None and dt >= drive.period:
        run.fail("dt", f"{dt:.6g} s is not shorter than the drive period {drive.period:.6g} s")
    try:
        step = _step(column, drive, measure)
    except UnstableStep as err:
        run.fail("dt", str(err))
    if not step > 0:  # blame the damping when the column without it has a step
        undamped = column.law is None and column.alpha > 0 and _step(
            dataclasses.replace(column, alpha=0.0), drive, measure) > 0  # fmt: skip
        keys = ("b", "beta", "alpha") if undamped else ("kappa", "mu", "density", "gravity")
        key = next((k for k in keys if col.has(k)), "density")
        col.fail(key, "out of range: the time step derived from the column overflows or "
                 "vanishes (stiffness, damping, density and gravity together)")  # fmt: skip
    steps = (transient + periods) * drive.period / step
    if not steps < MAX_STEPS:
        run.fail("periods", f"the run would take about {steps:.3g} steps (at most {MAX_STEPS:.0e})")
    options = {}
    for spec in sections:
        if spec.section in data or spec.in_scene_id:
            options[spec.section] = _options(source, spec, data.get(spec.section, {}))
    return Scene(column, drive, measure, options, source)


def _step(column: Column, drive: Drive, run: Run) -> float:
    """Return the time step (s), or NaN when a derived number overflows or vanishes."""
    try:
        with np.errstate(all="ignore"):
            step = time_step(column, drive, run)[0]
    except (ArithmeticError, ValueError) as err:
        if isinstance(err, UnstableStep):
            raise
        return math.nan
    return step if math.isfinite(step) else math.nan


def _options(source: str, spec: OptionSection, table) -> dict[str, Any]:
    """Validate an engine's section against its declaration; fill in the defaults."""
    reader = Reader(source, spec.section, table, set(spec.defaults))
    for key, value in table.items():
        if key in spec.choices:
            reader.choice(key, spec.choices[key])
        elif not _same_type(value, spec.defaults[key]):
            kind = type(spec.defaults[key]).__name__
            reader.fail(key, f"must be of type {kind}, got {value!r}")
    return spec.resolve(table)


def _same_type(value, default) -> bool:
    if isinstance(default, float) and not isinstance(value, bool) and isinstance(value, int):
        return True
    return type(value) is type(default)


def _in_range(reader: Reader, key: str, derive):
    """derive(); its numbers must be finite and non-zero (no overflow, no underflow)."""
    try:
        out = derive()
    except (OverflowError, ZeroDivisionError):
        out = (math.inf,)
    if isinstance(out, tuple) and not all(math.isfinite(x) and x != 0 for x in out):
        reader.fail(key, "out of range: the quantities derived from it overflow or vanish")
    return out


def _column(col: Reader, contact: Reader | None = None) -> Column:
    n = col.integer("n_beads", maximum=MAX_BEADS)
    gravity = col.number("gravity", DEFAULT_GRAVITY, positive=True)
    convention = col.choice("length_convention", params.LENGTH_CONVENTIONS, "paper")
    clip = col.boolean("clip_attractive", False)
    density = col.number("density", positive=True)
    if contact is not None:
        return contact_column(col, contact, n, density, gravity, clip, convention)
    material = [k for k in ("radius", "mu", "alpha") if col.has(k)]
    continuum = [k for k in ("length", "kappa", "b", "beta") if col.has(k)]
    if material and continuum:
        col.fail(continuum[0], f"mixes the material form ({', '.join(material)}) "
                 f"with the continuum form ({', '.join(continuum)}); give one")  # fmt: skip
    if continuum:
        length = col.number("length", positive=True)
        kappa = col.number("kappa", positive=True)
        damping = col.one_of(("b", "beta"))
        value = col.number(damping, nonnegative=True)
        if damping == "b":
            value *= kappa * params.time_scale(length, kappa, gravity)
        beta = value
        radius = params.radius_from_length(n, length, convention)
        mu = params.mu_from_kappa(kappa, density)
        alpha = params.alpha_from_beta(beta, density)
    else:
        if not material:
            col.fail("radius", "missing: give radius, mu, alpha (material form) "
                     "or length, kappa, b or beta (continuum form)")  # fmt: skip
        radius = col.number("radius", positive=True)
        mu = col.number("mu", positive=True)
        alpha = col.number("alpha", nonnegative=True)
    return Column(n, radius, density, mu, alpha, gravity, clip, convention)


def _drive(drv: Reader, column: Column) -> Drive:
    kind = drv.choice("kind", params.DRIVE_KINDS)
    g = column.gravity
    which = drv.one_of(("omega", "Omega", "frequency"))
    value = drv.number(which, positive=True)
    omega = {"omega": value, "Omega": value / column.time_scale, "frequency": 2 * math.pi * value}
    omega = omega[which]
    which = drv.one_of(("amplitude", "Gamma"))
    value = drv.number(which, positive=True)
    amplitude = value if which == "amplitude" else value * g / omega**2
    if amplitude >= column.radius:
        drv.fail(which, f"the amplitude {amplitude:.6g} m is not below the bead radius "
                 f"{column.radius:.6g} m")  # fmt: skip
    if not amplitude >= MIN_AMPLITUDE * column.radius:
        drv.fail(which, f"the amplitude {amplitude:.6g} m is below {MIN_AMPLITUDE:g} bead radii: "
                 "lost to underflow")  # fmt: skip
    phase = drv.number("phase", 0.0)
    if abs(phase) > 2 * math.pi:
        drv.fail("phase", f"must lie within [-2 pi, 2 pi] rad, got {phase!r}")
    ramp = drv.number("ramp_periods", 0.0, nonnegative=True)
    return Drive(kind, amplitude, omega, phase, ramp)
