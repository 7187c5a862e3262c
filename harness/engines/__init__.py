"""Engines: the contract (``base``), the registry, and the scenes they take.

An engine turns one resolved scene into one result row (``Engine.run``). This package is
the one door to them: ``run_engine(name_or_class, scene)``, ``get``, ``names``,
``register``, and ``load_scene`` / ``scene_from_dict``, which know the engines' own scene
sections.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path

from beadcol.harness import scene as _scene
from beadcol.harness.engines.base import COLUMNS, MODELS, Engine, Outcome, Row, base_row, rows_frame
from beadcol.harness.engines.registry import (
    get,
    names,
    option_sections,
    path_of,
    recorded,
    register,
)
from beadcol.harness.progress import bars_allowed
from beadcol.harness.scene import Scene

__all__ = [
    "COLUMNS", "MODELS", "Engine", "Outcome", "Row", "base_row", "get", "load_scene", "names",
    "option_sections", "path_of", "recorded", "register", "rows_frame", "run_engine",
    "scene_from_dict",
]  # fmt: skip


def load_scene(path, overrides: Sequence[str] = (), source: str | None = None) -> Scene:
    """Read, override and validate a scene file, engine sections included."""
    return _scene.load_scene(path, overrides, option_sections(), source)


def scene_from_dict(data: dict, source: str = "<scene>") -> Scene:
    """Validate a scene given as nested dicts, engine sections included."""
    return _scene.scene_from_dict(data, source, option_sections())


def run_engine(
    engine: str | type[Engine], scene: Scene, workdir: Path | str | None = None,
    progress: bool = False,
) -> Outcome:  # fmt: skip
    """Run one engine on one scene; any failure is a failed row, never a missing one."""
    start = time.perf_counter()
    try:
        cls = get(engine)
        instance = cls()
    except Exception as err:  # noqa: BLE001 - every failure must become a row
        row = base_row(scene, str(getattr(engine, "name", engine)))
        row["status"], row["message"] = "failed", f"{type(err).__name__}: {err}"
        return Outcome(row, None)
    try:
        why = cls.unavailable()
        if why:
            return instance.failed(instance.row(scene), f"{cls.name} unavailable: {why}")
        row, trajectory = instance.run(scene, Path(workdir or "."), progress and bars_allowed())
    except Exception as err:  # noqa: BLE001 - every failure must become a row
        row = instance.row(scene)
        row.update(status="failed", message=f"{type(err).__name__}: {err}",
                   wall_time_s=time.perf_counter() - start)  # fmt: skip
        return Outcome(row, None)
    rinv = row.get("reciprocal_response")
    measured = scene.run.response or not cls.time_domain
    finite = isinstance(rinv, float | int) and 0 < rinv < math.inf
    if row["status"] != "failed" and measured and not finite:
        return instance.failed(row, f"{cls.name} gave R^-1 = {rinv!r}, not finite and positive")
    return Outcome(row, trajectory)
