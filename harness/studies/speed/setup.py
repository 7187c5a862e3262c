"""The speed study's settings (``data/studies/speed.toml``) and its scenes.

``KEYS`` declares the data file; ``load_study(settings)`` checks what the keys cannot say
alone (the engines' roles, the variants, the damping labels) and returns a ``SpeedStudy``.
The scenes are the base scene scaled to N beads, run for an exact number of steps.
"""

from __future__ import annotations

import dataclasses
import sys
from collections.abc import Callable
from dataclasses import dataclass

from beadcol.harness.engines import get, scene_from_dict
from beadcol.harness.reader import InputError
from beadcol.harness.scene import Scene
from beadcol.harness.studies import files
from beadcol.harness.studies.study import Key, modes, positive
from beadcol.reference_solver.solver import schedule

SOURCE = "studies/speed.toml"
STEPS = (Key("bead_steps", check=positive), Key("min", "integer"), Key("max", "integer"))
BY_MODE = (Key("full", STEPS), Key("quick", STEPS))
TIMING = (
    Key("label", "string", None),
    Key("run", "string", None),
    Key("best_of", "integer", None),
    Key("full_best_of", "integer", None),
    Key("full_best_of_max_beads", "integer", None),
    Key("min_seconds", default=None),
)
VARIANT = (
    Key("engine", "string"),
    Key("name", "string"),
    Key("label", "string", None),
    Key("options", "table", {}),
    Key("set", "table", {}),
    Key("compare", "boolean", False),
    Key("memory", "boolean", False),
    Key("smallest_only", "boolean", False),
)
KEYS = (
    Key("engines", "list", item="string"), Key("ratio_goal", default=None, check=positive),
    Key("goal_from_beads", "integer", None),
    Key("scene", (Key("base", "string"), Key("scale_with_beads", "list", [], item="string"),
                  Key("set", "table", {}))),
    Key("damping", "table", each="name"), Key("sizes", modes("integer")),
    Key("steps", BY_MODE), Key("timing", TIMING, {}, each="name"),
    Key("variant", VARIANT, [], each="item"),
    Key("memory", (Key("n_beads", "integer"), Key("damping", "string"),
                   Key("steps", "list", item="integer"),
                   Key("quick_external_steps", "list", item="integer"))),
    Key("codes", (Key("engines", "list", item="string"), Key("base", "string"),
                  Key("set", "table", {}), Key("sizes", modes("integer")),
                  Key("steps", BY_MODE),
                  Key("own", (Key("base", "string"), Key("set", "table", {})), {},
                      each="name"))),
    Key("linear_cost", (Key("sizes", "list", item="integer"),
                        Key("quick_sizes", "list", item="integer"),
                        Key("frequencies", "integer"), Key("Omega", "list", item="number"),
                        Key("damping", "string"), Key("best_of", "integer"))),
)  # fmt: skip


@dataclass(frozen=True)
class Variant:
    """A further timed run of an engine: options of its timing function, scene settings."""

    engine: str
    name: str
    label: str
    options: dict
    settings: dict
    compare: bool = False  # also a ratio to the reference engine
    memory: bool = False  # also in the memory table
    smallest_only: bool = False  # only at the smallest N


@dataclass(frozen=True)
class SpeedStudy:
    """The speed study as its settings give it, checked.

    ``timers``: engine -> its ``Engine.time_run`` (an engine without one is timed through
    ``run_engine``).
    """

    data: dict
    reference: str
    externals: tuple[str, ...]
    timers: dict[str, Callable[..., dict]]
    variants: tuple[Variant, ...]

    @property
    def engines(self) -> tuple[str, ...]:
        """Return the reference engine, then the external ones."""
        return (self.reference, *self.externals)

    def timing(self, engine: str) -> dict:
        """Return the engine's ``[timing]`` table ({} when it has none)."""
        return self.data.get("timing", {}).get(engine, {})

    def label(self, engine: str) -> str:
        """Return the engine's name in the summary and figures."""
        return self.timing(engine).get("label", engine)

    def run_name(self, engine: str) -> str:
        """Return the name of the engine's own run in its breakdown table."""
        return self.timing(engine).get("run", "engine")

    def variants_of(self, engine: str, every_size: bool = False) -> list[Variant]:
        """Return the engine's variants (every_size: those run at every N only)."""
        return [
            v for v in self.variants if v.engine == engine and not (every_size and v.smallest_only)
        ]

    def sizes(self, quick: bool) -> list[int]:
        """Return the numbers of beads of a mode."""
        return list(self.data["sizes"]["quick" if quick else "full"])

    @property
    def dampings(self) -> dict[str, dict]:
        """Return damping label -> scene settings."""
        return self.data["damping"]


def load_study(data: dict) -> SpeedStudy:
    """Check the settings (``KEYS`` checked) beyond their keys; return the study."""
    classes = files.engine_classes(data["engines"], SOURCE)
    reference = files.reference_engine(classes, SOURCE)
    codes = files.engine_classes(data["codes"]["engines"], f"{SOURCE}: codes")
    for engine in data["timing"]:
        if engine not in classes and engine not in codes:
            raise InputError(f"{SOURCE}: timing.{engine}: not one of the study's engines")
    timers = {e: cls.time_run for e, cls in (classes | codes).items() if cls.time_run}
    variants = []
    for i, table in enumerate(data["variant"]):
        where = f"{SOURCE}: variant[{i + 1}]"
        variant = Variant(
            table["engine"], table["name"], table.get("label", table["name"]),
            dict(table["options"]), files.settings(table["set"], f"{where}: set"),
            table["compare"], table["memory"], table["smallest_only"],
        )  # fmt: skip
        if variant.engine not in classes:
            raise InputError(f"{where}.engine: {variant.engine!r}: not one of the study's engines")
        if variant.options and variant.engine not in timers:
            raise InputError(f"{where}.options: engine {variant.engine} cannot time a run")
        variants.append(variant)
    study = SpeedStudy(data, reference, tuple(e for e in classes if e != reference), timers,
                       tuple(variants))  # fmt: skip
    files.base_scene(data["scene"]["base"], f"{SOURCE}: scene")
    for label in study.dampings:
        speed_scene(study, min(study.sizes(True)), label, 2)  # the settings are scene keys
    for section in ("memory", "linear_cost"):
        if data[section]["damping"] not in study.dampings:
            raise InputError(f"{SOURCE}: {section}.damping: one of {', '.join(study.dampings)}")
    return study


def available(study: SpeedStudy) -> SpeedStudy:
    """Return the study without the external engines that cannot run here (said, not hidden).

    RuntimeError when the reference engine cannot run.
    """
    why = get(study.reference).unavailable()
    if why:
        raise RuntimeError(f"the speed study needs {study.reference}: {why}")
    missing = {e: get(e).unavailable() for e in study.externals}
    missing = {e: why for e, why in missing.items() if why}
    for engine, why in missing.items():
        print(f"speed study: leaving out {engine}: {why}", file=sys.stderr)
    if not missing:
        return study
    return dataclasses.replace(
        study, externals=tuple(e for e in study.externals if e not in missing),
        variants=tuple(v for v in study.variants if v.engine not in missing),
    )  # fmt: skip


def scene_dict(study: SpeedStudy, n_beads: int, damping: str, settings: dict | None = None) -> dict:
    """Return the base scene scaled to N beads, with the damping's and more settings."""
    spec = study.data["scene"]
    base = files.base_scene(spec["base"], f"{SOURCE}: scene")
    n_base = base["column"]["n_beads"]
    scaled = {}
    for key in spec.get("scale_with_beads", []):
        section, _, name = key.partition(".")
        scaled[key] = base[section][name] * n_beads / n_base
    where = f"{SOURCE}: scene"
    data = files.with_settings(base, files.settings(spec.get("set", {}), where), where)
    data = files.with_settings(data, {"column.n_beads": n_beads} | scaled, where)
    data = files.with_settings(data, study.dampings[damping], f"{SOURCE}: damping.{damping}")
    return files.with_settings(data, settings, where)


def speed_scene(study: SpeedStudy, n_beads: int, damping: str, steps: int, settings=None) -> Scene:
    """Return the scaled scene whose run is exactly ``steps`` steps at the automatic dt."""
    return exact_steps(scene_dict(study, n_beads, damping, settings), steps)


def exact_steps(data: dict, steps: int) -> Scene:
    """Return the scene of a dict whose run is exactly ``steps`` steps at the automatic dt."""
    data["run"]["periods"] = 1
    probe = scene_from_dict(data, "speed")
    per_period = schedule(probe.column, probe.drive, probe.run)[2]
    data["run"]["periods"] = steps / per_period
    scene = scene_from_dict(data, "speed")
    n_end = schedule(scene.column, scene.drive, scene.run)[4]
    if n_end != steps:
        raise RuntimeError(f"scene run has {n_end} steps, wanted {steps}")
    return scene


def steps_for(study: SpeedStudy, n_beads: int, quick: bool, table: dict | None = None) -> int:
    """Return the steps of one timed run: a fixed number of bead-steps, bounded, even.

    table: the modes' settings (the study's ``[steps]`` by default).
    """
    spec = (table or study.data["steps"])["quick" if quick else "full"]
    steps = min(spec["max"], max(spec["min"], spec["bead_steps"] / n_beads))
    return 2 * int(round(steps / 2))
