"""The fuzz suite's value and scene strategies (hypothesis), and what a scene must refuse."""

from __future__ import annotations

import copy
import datetime
import math
import shutil
import tempfile
from pathlib import Path

from conftest import to_toml
from fuzz_judge import BASES, COST_KEYS, FAST_ENGINES, FORMS, KEYS, _float, _read_rows, invoke
from hypothesis import strategies as st

# --- generators: values ---------------------------------------------------------------------

HOSTILE = [
    0, -1, 1, 2, 0.3, -0.0, 1e-300, 5e-324, 1e300, -1e300, 1e17, 2**63 - 1, -(2**63),
    math.nan, math.inf, -math.inf, "nan", "inf", "1.0", "", "abc", "auto", "hann", "bead",
    True, False, [], [1.0], {}, {"x": 1}, datetime.date(2000, 1, 1),
    datetime.datetime(2000, 1, 1, 12, 0), datetime.time(12, 0),
]  # fmt: skip
TEXT = st.text(st.characters(blacklist_categories=("Cs",)), max_size=6)
# n_beads gets only values that are cheap at any outcome (no accepted 1e8-bead column)
N_BEADS = st.sampled_from([-1, 0, 1, 2, 3, 4, 2.0, 1e300, 10**15, 2**63 - 1, True, "3", []])
VALUES = st.one_of(
    st.sampled_from(HOSTILE),
    st.sampled_from(HOSTILE),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(2**63), 2**63 - 1),
    TEXT,
)


def rare(draw, percent: int) -> bool:
    """True in about ``percent`` % of the examples (hypothesis favours small integers)."""
    return draw(st.integers(0, 99)) >= 100 - percent


def value_for(key: str):
    return N_BEADS if key == "column.n_beads" else VALUES


def costly(key: str, value, base=None) -> bool:
    """A value that could make an accepted scene slow to integrate (then: fast engines only)."""
    if key not in COST_KEYS or isinstance(value, bool) or not isinstance(value, int | float):
        return False
    if key == "column.n_beads":
        return not 1 <= value <= 6
    if key in ("run.periods", "run.transient_periods", "drive.ramp_periods"):
        return not value <= 10  # short runs stay short whatever the value
    if isinstance(base, int | float) and not isinstance(base, bool) and base > 0:
        return not (0.25 * base <= value <= 4 * base)
    return True


CHOICES = {
    "drive.kind": ["bead", "wall"], "column.length_convention": ["paper", "surface"],
    "measure.window": ["hann", "rectangular"], "run.dt": ["auto"],
    "lammps.pair_style": ["granular", "gran/hertz/history"],
    "column.clip_attractive": [False, True], "measure.response": [True, False],
    "measure.separation": [True, False], "measure.trajectory": [False, True],
    # what a user may well type, hostile-but-fair: short windows, phases beyond 2 pi
    "run.periods": [0.3, 0.5, 1, 2.5, 1e-12], "run.transient_periods": [0, 0.5, 1, 2],
    "drive.ramp_periods": [0, 0.5, 1], "drive.phase": [0.5, -2.0, 7.0, 100.0, 1e6, 1e17],
    "column.n_beads": [1, 2, 3, 5],
}  # fmt: skip


def fair_value(key: str, current):
    """A value a user could mean: a choice of the key, or the current number scaled a little."""
    if key in CHOICES:
        return st.sampled_from(CHOICES[key])
    if isinstance(current, int | float) and not isinstance(current, bool) and current > 0:
        return st.sampled_from([0.5, 0.8, 1.25, 2.0]).map(lambda f: current * f)
    section, _, name = key.partition(".")
    if name in PLAUSIBLE:
        return st.just(PLAUSIBLE[name])
    return value_for(key)


def any_value(draw, key: str, current):
    """Half the time a fair value, half the time a hostile one."""
    return draw(fair_value(key, current) if draw(st.booleans()) else value_for(key))


def shrunk(name: str, n_beads: int, transient: int, periods) -> dict:
    """A shipped scene with a few beads and periods: valid and a few ms to run."""
    scene = copy.deepcopy(BASES[name])
    scene["column"]["n_beads"] = n_beads
    run = scene.setdefault("run", {})
    run["transient_periods"], run["periods"] = transient, periods
    drive = scene["drive"]
    if "ramp_periods" in drive:
        drive["ramp_periods"] = min(drive["ramp_periods"], transient)
    return scene


@st.composite
def small_scene(draw) -> tuple[str, dict]:
    name = draw(st.sampled_from(sorted(BASES)))
    scene = shrunk(
        name,
        draw(st.integers(1, 4)),
        draw(st.sampled_from([0, 1, 2])),
        draw(st.sampled_from([1, 2, 3, 1.5])),
    )
    return name, scene


def _other_form(section: str, key: str) -> str | None:
    for forms in FORMS:
        if key in forms and section in ("drive", "column"):
            return forms[(forms.index(key) + 1) % len(forms)]
    return None


PLAUSIBLE = {"Gamma": 0.5, "amplitude": 1e-5, "omega": 10.0, "Omega": 1.0, "frequency": 2.0,
             "b": 0.03, "beta": 10.0}  # fmt: skip


# how a scene file gets changed: mostly one value, now and then its structure
SCENE_OPS = ["set"] * 8 + ["drop"] * 2 + ["drop_section", "unknown_key", "unknown_section",
                                         "not_a_table", "both_forms", "phase"]  # fmt: skip


@st.composite
def mutated_scene(draw):
    """(scene dict, notes): a shrunk shipped scene after 0 to 4 mutations."""
    name, scene = draw(small_scene())
    notes = {"base": name, "costly": False, "touched": set()}
    for _ in range(draw(st.sampled_from([0, 1, 1, 1, 2, 2, 3, 4]))):
        op = draw(st.sampled_from(SCENE_OPS))
        sections = [s for s in scene if isinstance(scene[s], dict)] or ["column"]
        if op == "set":
            section = draw(st.sampled_from(sorted(KEYS)))
            key = draw(st.sampled_from(KEYS[section]))
            table = scene.setdefault(section, {})
            if not isinstance(table, dict):
                continue
            base = table.get(key)
            value = any_value(draw, f"{section}.{key}", base)
            if draw(st.booleans()):  # replace the other forms, as a user editing the file
                for forms in FORMS:
                    if key in forms and section in ("drive", "column"):
                        for other in forms:
                            table.pop(other, None)
            notes["costly"] |= costly(f"{section}.{key}", value, base)
            notes["touched"].add(f"{section}.{key}")
            table[key] = value
        elif op == "phase" and isinstance(scene.get("drive"), dict):
            scene["drive"]["phase"] = draw(st.sampled_from(CHOICES["drive.phase"]))
            notes["touched"].add("drive.phase")
        elif op == "drop":
            section = draw(st.sampled_from(sections))
            if isinstance(scene.get(section), dict) and scene[section]:
                key = draw(st.sampled_from(sorted(scene[section])))
                del scene[section][key]
                notes["touched"].add(f"{section}.{key}")
                # the default of a dropped run length can be long (a glass column's 40
                # periods at 100 Hz: millions of LAMMPS steps), slow but no hang
                notes["costly"] |= f"{section}.{key}" in COST_KEYS
        elif op == "drop_section":
            section = draw(st.sampled_from(sections))
            scene.pop(section, None)
            notes["touched"].add("section")
            notes["costly"] |= section in ("run", "drive")
        elif op == "unknown_key":
            section = draw(st.sampled_from(sections))
            if isinstance(scene.get(section), dict):
                key = draw(
                    st.sampled_from(
                        ["colour", "Omega ", "NBEADS", "n-beads", "a\nb", "é", "x.y", ""]
                    )
                    | TEXT
                )
                if key not in KEYS.get(section, []):
                    scene[section][key] = draw(VALUES)
                    notes["touched"].add("unknown")
        elif op == "unknown_section":
            section = draw(st.sampled_from(["columns", "Drive", "sec\ntwo", "", "run "]) | TEXT)
            if section not in KEYS and section not in scene:
                scene[section] = {"x": 1}
                notes["touched"].add("unknown")
        elif op == "not_a_table":
            section = draw(st.sampled_from(sorted(KEYS)))
            scene[section] = draw(st.sampled_from([5, "column", [1, 2], [{"n_beads": 3}], True]))
            notes["touched"].add("section")
        elif op == "both_forms":
            section = draw(st.sampled_from(["drive", "column"]))
            table = scene.get(section)
            if isinstance(table, dict):
                present = [k for forms in FORMS for k in forms if k in table]
                if present:
                    other = _other_form(section, draw(st.sampled_from(present)))
                    if other and other not in table:
                        table[other] = PLAUSIBLE[other]
                        notes["touched"].add(f"{section}.{other}")
    notes["costly"] |= long_trajectory(scene)
    return scene, notes


def long_trajectory(scene: dict) -> bool:
    """A trajectory over more than 10 periods: a file of every step, slow to write, not a hang.

    (The glass scene at its default 20 + 20 periods writes 3.9 million samples, 160 MB.)
    """
    measure = scene.get("measure")
    if not isinstance(measure, dict) or measure.get("trajectory") is not True:
        return False
    timing = timing_of(scene)
    return timing is None or sum(timing) > 10


def must_refuse_scene(scene: dict) -> str:
    """Why a scene dict must be refused, for the reasons the checks here are sure of."""
    for section in scene:
        if section not in KEYS:
            return f"unknown section [{section}]"
        if not isinstance(scene[section], dict):
            return f"[{section}] is not a table"
        for key in scene[section]:
            if key not in KEYS[section]:
                return f"unknown key {section}.{key}"
    for section in ("drive", "column"):
        table = scene.get(section, {})
        for forms in FORMS:
            present = [k for k in forms if k in table]
            if len(present) > 1:
                return f"both forms of one quantity ({section}: {', '.join(present)})"
    return ""


def _number(value) -> float | None:
    if isinstance(value, bool) or not isinstance(value, int | float):
        return None
    return float(value) if math.isfinite(value) else None


def timing_of(scene: dict):
    """(transient_periods, periods) when both are plain finite numbers (defaults 20)."""
    run = scene.get("run", {})
    if not isinstance(run, dict):
        return None
    transient = _number(run.get("transient_periods", 20.0))
    periods = _number(run.get("periods", 20.0))
    return None if transient is None or periods is None else (transient, periods)


def engines_for(draw, notes) -> list[str]:
    if notes["costly"]:
        return draw(st.lists(st.sampled_from(FAST_ENGINES), min_size=1, max_size=2, unique=True))
    pool = ["native"] * 4 + ["linear", "bessel"] + (["lammps"] if notes["base"] != "glass" else [])
    return draw(st.lists(st.sampled_from(pool), min_size=1, max_size=3, unique=True))


# --- phase: taken modulo 2 pi ---------------------------------------------------------------


def phase_problem(scene: dict, engines, code, folder_rows) -> str:
    """drive.phase = p and p mod 2 pi must give the same R^-1 (to 1e-4)."""
    phase = _number(scene.get("drive", {}).get("phase"))
    if code != 0 or phase is None or abs(phase) <= 2 * math.pi or "native" not in engines:
        return ""
    native = [r for r in folder_rows if r["engine"] == "native" and r["status"] == "ok"]
    if not native:
        return ""
    reduced = copy.deepcopy(scene)
    reduced["drive"]["phase"] = math.fmod(phase, 2 * math.pi)
    folder = Path(tempfile.mkdtemp(prefix="beadcol_fuzz_phase_"))
    try:
        (folder / "s.toml").write_text(to_toml(reduced))
        code2, _, _ = invoke(["run", "s.toml", "--engine", "native", "--out", "r.csv"], folder)
        if code2 != 0 or not (folder / "r.csv").is_file():
            return ""
        ref = _float(_read_rows(folder / "r.csv")[1][0]["reciprocal_response"])
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    got = _float(native[0]["reciprocal_response"])
    if not math.isclose(got, ref, rel_tol=1e-4):
        return (
            f"SILENTLY WRONG: drive.phase = {phase!r} gives R^-1 = {got:.8g}, its value "
            f"modulo 2 pi ({math.fmod(phase, 2 * math.pi)!r}) gives {ref:.8g}"
        )
    return ""
