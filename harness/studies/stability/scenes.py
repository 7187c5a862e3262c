"""The stability suite's scenes: one file each in ``data/studies/stability/``, checked.

``SCENE_KEYS`` declares a scene file, ``KEYS`` the suite's settings
(``data/studies/stability.toml``: per engine its label, positions, columns and run-time
estimate; the budget of each mode). ``load_suite(settings)`` reads every scene file.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from beadcol.harness.engines import scene_from_dict
from beadcol.harness.engines.tolerance import relation
from beadcol.harness.reader import InputError, read_toml
from beadcol.harness.scene import Scene
from beadcol.harness.studies import files
from beadcol.harness.studies.study import Key, positive, validate
from beadcol.reference_solver import linear
from beadcol.reference_solver.solver import schedule, time_step

QUANTITIES = ("steady", "transient", "separation")
POSITIONS = ("absolute", "displacements")
MODES = ("quick", "full")


def _variant(base: dict, settings: dict | None = None) -> dict:
    """Copy a scene dict and apply dotted-key settings (a form replaces its alternatives)."""
    return files.with_settings(base, settings, "stability suite")


def first_eigen_Omega(data: dict) -> float:
    """Dimensionless first eigenfrequency Omega_1 = omega_1 T of the scene's column."""
    scene = scene_from_dict(data, "stability suite")
    col = scene.column
    return float(linear.eigenfrequencies(col, scene.drive.kind, 1)[0] * col.time_scale)


def _at_resonance(data: dict) -> dict:
    """Drive the scene at the first eigenfrequency of its column."""
    return _variant(data, {"drive.Omega": first_eigen_Omega(data)})


def _undamped_step(data: dict) -> dict:
    """Fix run.dt to the automatic step of the same column without damping.

    That is the step a solver that ignores the damping in its step rule would take.
    """
    undamped = scene_from_dict(_variant(data, {"column.b": 0.0}), "stability suite")
    dt = time_step(undamped.column, undamped.drive, undamped.run)[0]
    return _variant(data, {"run.dt": dt})


# a scene file's ``derive``: applied to the scene dict after the mode's settings


DERIVATIONS: dict[str, Callable[[dict], dict]] = {
    "first eigenfrequency": _at_resonance,
    "undamped step": _undamped_step,
}

SCENE_KEYS = (
    Key("name", "string"), Key("tests", "string"), Key("base", "string"),
    Key("engines", "list", item="string"),
    Key("quantity", "string", "steady", choices=QUANTITIES),
    Key("derive", "string", None, choices=tuple(DERIVATIONS)),
    Key("note", "string", None), Key("full_only", "string", None),
    Key("set", "table", {}), Key("quick", "table", None),
)  # fmt: skip
ENGINE = (Key("label", "string", None), Key("positions", "string", None, choices=POSITIONS),
          Key("columns", "list", None, item="string"),
          Key("step_s", default=None, check=positive),
          Key("bead_step_s", default=None, check=positive))  # fmt: skip
KEYS = (Key("engine", ENGINE, {}, each="name"),
        Key("budget", (Key("quick", check=positive), Key("full", check=positive))))  # fmt: skip


@dataclass(frozen=True)
class SuiteScene:
    """One scene of the suite, as its data file gives it (format: data/studies/stability.toml).

    ``scene`` is the full-run scene dict (the base scene with the file's ``[set]``);
    ``quick`` the quick mode's settings, None when the scene runs only in the full mode
    (``full_only`` says why); ``engines`` the engines in the file's order, of which
    ``checked`` is beadcol's own and ``compared`` the external ones.
    """

    name: str
    tests: str
    scene: dict
    engines: tuple[str, ...]
    checked: str
    quick: dict | None = field(default_factory=dict)
    quantity: str = "steady"
    derive: str = ""
    note: str = ""
    full_only: str = ""
    source: str = ""

    @property
    def compared(self) -> tuple[str, ...]:
        """The external engines, judged against ``checked`` at the same step."""
        return tuple(e for e in self.engines if e != self.checked)

    def data(self, quick: bool) -> dict | None:
        """Return the scene dict of a mode; None when the scene does not run in it.

        The suite judges a run's steadiness itself (its window's halves, ``estimate``): the
        scene's transient is run as given (``run.steady = false`` unless the scene sets it).
        """
        if quick and self.quick is None:
            return None
        data = _variant(self.scene, self.quick if quick else None)
        if "steady" not in data.get("run", {}):
            data = _variant(data, {"run.steady": False})
        return DERIVATIONS[self.derive](data) if self.derive else data


@dataclass(frozen=True)
class Suite:
    """The scenes, and per engine its label, positions, own columns and run-time estimate."""

    scenes: list[SuiteScene]
    engines: dict[str, dict]
    budget: dict[str, float]

    def label(self, engine: str) -> str:
        """Return the engine's name in messages."""
        return self.engines.get(engine, {}).get("label", engine)

    def positions(self, engine: str) -> str:
        """Return what the engine integrates: "absolute" heights, "displacements", or ''."""
        return self.engines.get(engine, {}).get("positions", "")

    @property
    def columns(self) -> tuple[str, ...]:
        """The engines' own result columns copied into every row."""
        out = [c for e in self.engines.values() for c in e.get("columns", ())]
        return tuple(dict.fromkeys(out))

    def estimate(self, engine: str, scene: Scene) -> tuple[float, int]:
        """Estimated run time (s; NaN without an estimate) and steps at the automatic step."""
        steps = schedule(scene.column, scene.drive, scene.run)[4]
        cost = self.engines.get(engine, {})
        if "step_s" not in cost:
            return math.nan, steps
        return steps * (cost["step_s"] + cost["bead_step_s"] * (scene.column.n_beads + 1)), steps


def _declared(cls) -> dict:
    return {"model": cls.model, "scheme": cls.scheme}


def read_scene(path: Path) -> SuiteScene:
    """One scene file of the suite, checked (InputError naming the file and the key)."""
    source = files.label(path)
    table = validate(read_toml(path, source), SCENE_KEYS, source)
    classes = files.engine_classes(table["engines"], source)
    checked = files.reference_engine(classes, source)
    for engine, cls in classes.items():
        if relation(_declared(cls), _declared(classes[checked])) != "round-off":
            raise InputError(
                f"{source}: engines: {engine} is judged against {checked} at the same step, so "
                "it must declare the same model and scheme"
            )
    full_only = table.get("full_only", "")
    if full_only and "quick" in table:
        raise InputError(f"{source}: quick: a full_only scene has no quick settings")
    base = files.base_scene(table["base"], source)
    scene = files.with_settings(base, files.settings(table["set"], f"{source}: set"),
                                f"{source}: set")  # fmt: skip
    quick = None if full_only else files.settings(table.get("quick", {}), f"{source}: quick")
    files.with_settings(scene, quick, f"{source}: quick")  # its keys are scene keys
    return SuiteScene(
        table["name"], table["tests"], scene, tuple(classes), checked, quick, table["quantity"],
        table.get("derive", ""), table.get("note", ""), full_only, source,
    )  # fmt: skip


def scene_files() -> list[Path]:
    """List the suite's scene files, in the order the suite runs them (their names)."""
    return sorted((files.folder() / "stability").glob("*.toml"))


def load_suite(settings: dict) -> Suite:
    """Read every scene file of the suite; ``settings``: the suite's (``KEYS`` checked)."""
    source = "studies/stability.toml"
    engines = settings["engine"]
    for engine, table in engines.items():
        if ("step_s" in table) != ("bead_step_s" in table):
            raise InputError(f"{source}: engine.{engine}: give both step_s and bead_step_s")
    budget = settings["budget"]
    paths = scene_files()
    if not paths:
        raise InputError("studies/stability: no scene files")
    scenes = [read_scene(path) for path in paths]
    seen: dict[str, str] = {}
    for sc in scenes:
        if sc.name in seen:
            raise InputError(f"{sc.source}: name: {sc.name!r} is also the name in {seen[sc.name]}")
        seen[sc.name] = sc.source
    return Suite(scenes, engines, {mode: float(budget[mode]) for mode in MODES})
