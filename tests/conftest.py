"""Scene factories and TOML writing shared by the tests, and the ``code`` marker.

``@pytest.mark.code("yade")`` (or ``pytestmark = pytest.mark.code(...)``): the test needs that
code; without it the test is skipped here with the command that installs it, and fails in CI
(``CI`` set), which requires every code.
"""

import datetime
import json
import math
import os
import re
import shutil

import pytest

from beadcol.reference_solver.params import (
    Column,
    Drive,
    alpha_from_beta,
    mu_from_kappa,
    time_scale,
)

PAPER_KAPPA, PAPER_LENGTH, PAPER_DENSITY = 2000.0, 50.0, 2500.0  # m^2/s^2, m, kg/m^3


def paper_column(n_beads=100, b=0.0, **kw) -> Column:
    """The paper's column (kappa 2000 m^2/s^2, L 50 m) with N beads and damping b."""
    convention = kw.get("length_convention", "paper")
    from beadcol.reference_solver.params import radius_from_length

    T = time_scale(PAPER_LENGTH, PAPER_KAPPA, 9.81)
    return Column(
        n_beads,
        radius_from_length(n_beads, PAPER_LENGTH, convention),
        PAPER_DENSITY,
        mu_from_kappa(PAPER_KAPPA, PAPER_DENSITY),
        alpha_from_beta(b * PAPER_KAPPA * T, PAPER_DENSITY),
        **kw,
    )


def paper_drive(Omega, kind="bead", amplitude=1e-4, **kw) -> Drive:
    """Drive at dimensionless frequency Omega of the paper's column."""
    return Drive(kind, amplitude, Omega / time_scale(PAPER_LENGTH, PAPER_KAPPA, 9.81), **kw)


@pytest.fixture
def column_factory():
    return paper_column


@pytest.fixture
def drive_factory():
    return paper_drive


# The result columns every row has (docs/results.md).
CONTRACT_COLUMNS = [
    "scene_id", "engine", "status", "message", "n_beads", "drive_kind", "amplitude", "omega",
    "Omega", "b", "Gamma", "dt", "steps", "reciprocal_response", "response_phase",
    "response_spread", "separated", "wall_time_s", "engine_version",
]  # fmt: skip

BARE_KEY = re.compile(r"^[A-Za-z0-9_-]+$")


def toml_key(key: str) -> str:
    return key if BARE_KEY.match(key) else json.dumps(key, ensure_ascii=False)


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, datetime.date | datetime.time):
        return value.isoformat()
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"no TOML for {value!r}")


def to_toml(data: dict) -> str:
    """Nested dicts as TOML: scalars first, then one [table] per dict (deeper ones inline)."""
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in data.items() if not _is_table(v)]
    for name, table in data.items():
        if isinstance(table, dict):
            lines += ["", f"[{toml_key(name)}]"]
            lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in table.items()]
        elif _is_table(table):
            for item in table:
                lines += ["", f"[[{toml_key(name)}]]"]
                lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in item.items()]
    return "\n".join(lines) + "\n"


def _is_table(value) -> bool:
    return isinstance(value, dict) or (
        isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)
    )


@pytest.fixture
def cli(monkeypatch, capsys):
    """``beadcol ARGV`` in this process: (exit code, stdout, stderr); an engines file a call
    names does not outlive the test."""
    from beadcol.harness.cli import main
    from beadcol.harness.engines.registry import ENGINES_FILE

    monkeypatch.setenv(ENGINES_FILE, "")

    def call(*argv):
        code = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return code, out, err

    return call


def _executable(name: str):
    return lambda: "" if shutil.which(name) else f"no {name} on the PATH"


def _kratos() -> str:
    from beadcol.harness.engines.kratos.engine import KratosEngine

    return KratosEngine.unavailable()


def _browser() -> str:
    if shutil.which("chromium") is None:
        return "no chromium on the PATH"
    try:
        import playwright.sync_api  # noqa: F401
    except ImportError:
        return "Playwright not installed"
    return ""


# code -> (why it is missing, '' when present; how to install it)
CODES = {
    "lmp": (_executable("lmp"), "apt-get install --no-install-recommends lammps"),
    "mpirun": (_executable("mpirun"), "apt-get install openmpi-bin"),
    "liggghts": (_executable("liggghts"), "apt-get install --no-install-recommends liggghts"),
    "yade": (_executable("yade"), "apt-get install --no-install-recommends yade"),
    "esys": (_executable("esysparticle"), "apt-get install esys-particle"),
    "gcc": (_executable("gcc"), "apt-get install gcc"),
    "kratos": (_kratos, "pip install KratosMultiphysics KratosDEMApplication"),
    "chromium": (_browser, "apt-get install chromium; pip install -e '.[test]'"),
}
_missing: dict[str, str] = {}


def missing(code: str) -> str:
    """Why a code is missing ('' when it is present), asked once per session."""
    if code not in _missing:
        why, how = CODES[code]
        reason = why()
        _missing[code] = f"{reason} ({how})" if reason else ""
    return _missing[code]


def pytest_configure(config):
    config.addinivalue_line("markers", "code(name): needs that code (skipped here, fails in CI)")


def pytest_runtest_setup(item):
    for mark in item.iter_markers("code"):
        for code in mark.args:
            why = missing(code)
            if why and os.environ.get("CI"):
                pytest.fail(f"CI requires {code}: {why}")
            if why:
                pytest.skip(why)
