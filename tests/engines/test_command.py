"""The engine kind "command": a program in any language, fed input.json, read from output.txt.

The proof is a C program of its own (``column_verlet.c``, the C standard library only):
velocity Verlet in LAMMPS' order with native's arithmetic, declared
``velocity-verlet-lammps``, compiled with gcc into a temporary folder (the module is
skipped with the install command when gcc is missing, and fails so in CI). Goals against
``native``: 1e-12 relative in R^-1 and 1e-9 A0 in the top bead's z(t), on the paper scene
(bead drive, viscoelastic Hertz), a Hooke scene and a wall drive; a 1 % change of k fails
both. Programs that fail (shell scripts) give failed rows saying why; every input file
beadcol writes validates against the JSON Schema.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import jsonschema
import numpy as np
import pytest

from beadcol.harness.engines import load_scene, run_engine, scene_from_dict
from beadcol.harness.engines.protocol import write_inputs
from beadcol.harness.engines.registry import ENGINES_FILE, read_engines_file
from beadcol.harness.engines.schemes import SCHEMES, VERLET
from beadcol.harness.reader import InputError
from beadcol.harness.shipped import shipped_path
from beadcol.reference_solver.response import response_from_samples
from beadcol.reference_solver.solver import schedule

pytestmark = pytest.mark.code("gcc")
SOURCE = Path(__file__).with_name("column_verlet.c")
SCHEMA = Path(__file__).parents[2] / "harness" / "data" / "schemas" / "engine_input.schema.json"
RTOL_R, ATOL_Z = 1e-12, 1e-9  # goals: R^-1 relative, trajectory in units of A0
SHORT = ["run.transient_periods=4", "run.periods=4", "run.steady=false", "measure.trajectory=true"]


@pytest.fixture(scope="module")
def program(tmp_path_factory):
    """column_verlet compiled with gcc (-O2, warnings as errors)."""
    gcc = shutil.which("gcc")
    assert gcc is not None  # the module's mark skips (here) or fails (in CI) without it
    out = tmp_path_factory.mktemp("column_verlet") / "column_verlet"
    subprocess.run([gcc, "-O2", "-std=c99", "-Wall", "-Wextra", "-Werror", "-o", str(out),
                    str(SOURCE), "-lm"], check=True)  # fmt: skip
    return out


def engines(tmp_path, monkeypatch, command, scheme=VERLET, timeout_s=None, name="cv"):
    """Write an engines file naming one command engine and point BEADCOL_ENGINES at it."""
    path = tmp_path / "engines.toml"
    text = f'[engine.{name}]\nkind = "command"\ncommand = {json.dumps([str(c) for c in command])}\n'
    text += f'scheme = "{scheme}"\n' + (f"timeout_s = {timeout_s}\n" if timeout_s else "")
    path.write_text(text)
    monkeypatch.setenv(ENGINES_FILE, str(path))
    return path


def validate(folder: Path) -> int:
    """Validate every input.json under folder against the schema; return how many."""
    schema = json.loads(SCHEMA.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    found = sorted(folder.rglob("input.json"))
    for path in found:
        jsonschema.validate(json.loads(path.read_text()), schema,
                            cls=jsonschema.Draft202012Validator)  # fmt: skip
    return len(found)


def paper(*sets):
    return load_scene(shipped_path("scene", "paper"), [*SHORT, *sets], "paper")


def hooke(**drive):
    """30 beads, Hooke with a mass-velocity dashpot, clipped, wall drive (a phase)."""
    return scene_from_dict({
        "column": {"n_beads": 30, "radius": 1e-3, "density": 2500.0, "clip_attractive": True},
        "contact": {"law": "hooke", "k_n": 1000.0, "wall_k_n": 1500.0,
                    "damping": "mass_velocity", "gamma_n": 300.0},
        "drive": {"kind": "wall", "amplitude": 2e-7, "Omega": 1.3, "phase": 0.7} | drive,
        "run": {"transient_periods": 4, "periods": 4, "steady": False},
        "measure": {"trajectory": True},
    })  # fmt: skip


def bouncing():
    """3 beads on a wall at Gamma = 2: the top contacts open every period."""
    return scene_from_dict({
        "column": {"n_beads": 3, "length": 1.5, "kappa": 2000.0, "b": 0.3, "density": 2500.0,
                   "clip_attractive": True},
        "drive": {"kind": "wall", "Gamma": 2.0, "Omega": 3.0},
        "run": {"transient_periods": 4, "periods": 4, "steady": False},
        "measure": {"trajectory": True},
    })  # fmt: skip


SCENES = {  # name -> scene
    "paper": paper,
    "hooke": hooke,
    "wall": lambda: load_scene(shipped_path("scene", "wall"), SHORT, "wall"),
    "ramp": lambda: load_scene(  # restitution Hertz (q = 1/4), clipped, a ramp, bead drive
        shipped_path("scene", "glass_restitution"),
        [*SHORT, "drive.ramp_periods=2", "drive.Gamma=0.5"],
        "glass_restitution",
    ),
    "bouncing": bouncing,
}


@pytest.mark.parametrize("which", list(SCENES))
def test_c_program_matches_native(tmp_path, monkeypatch, program, which):
    """paper: N = 100, b = 0.03, Omega = 1, bead drive; hooke; wall: the paper's column on a
    wall, b = 0.01; ramp: glass beads, restitution Hertz, clipped, a ramp; bouncing: 3 beads
    whose top contacts open. Measured (gcc 12, -O2): R^-1 within 5e-14 of native's, z(t) within one
    spacing of doubles at the top's height (7e-11 A0 at 38 m)."""
    sc = SCENES[which]()
    engines(tmp_path, monkeypatch, [program])
    row, z = run_engine("cv", sc, tmp_path)
    native, z_native = run_engine("native", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    assert native["status"] == "ok", native["message"]
    assert row["scheme"] == VERLET
    assert row["engine_version"] == "column_verlet 1.0"
    assert row["engine_command"] == str(program)
    assert row["dt"] == native["dt"]
    assert row["steps"] == native["steps"]
    assert row["twin_engine"] == "native"
    assert row["twin_reciprocal_response"] == native["reciprocal_response"]
    a0 = sc.drive.amplitude
    rel = abs(row["reciprocal_response"] / native["reciprocal_response"] - 1)
    dz = float(np.max(np.abs(z - z_native))) / a0
    print(f"{which}: R^-1 {row['reciprocal_response']!r}, relative to native {rel:.2g}; "
          f"z(t) {dz:.2g} A0 over {z.size} steps")  # fmt: skip
    assert rel < RTOL_R
    assert dz < ATOL_Z
    assert abs(row["response_phase"] - native["response_phase"]) < RTOL_R
    assert row["separated"] == native["separated"]
    assert row["separation_time"] == native["separation_time"] or not native["separated"]
    assert native["separated"] == (which == "bouncing")
    assert validate(tmp_path) == 1


def test_the_record_of_heights_limits_small_amplitudes(tmp_path, monkeypatch, program):
    """At A0 = 1e-7 m the program's heights (38 m, spacing eps H = 7e-15 m) carry 7e-8 A0 per
    sample: R^-1 moves from native's (measured on u in the kernel) by about 1e-10, while it is
    native's own trajectory, rounded to heights as the program's, to the last bits: the
    arithmetic agrees, the record's resolution is what falls short of 1e-12 there."""
    sc = paper("drive.amplitude=1e-7", "run.transient_periods=1", "run.periods=2")
    engines(tmp_path, monkeypatch, [program])
    row, z = run_engine("cv", sc, tmp_path)
    native, z_native = run_engine("native", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    dt, _, _, n0, _ = schedule(sc.column, sc.drive, sc.run)
    drv = sc.drive
    u = z_native[n0:] - sc.column.rest_heights(drv.kind)[-1]
    own = response_from_samples(u, n0, dt, drv.omega, drv.phase, drv.amplitude, "hann")[0]
    rel_row = abs(row["reciprocal_response"] / native["reciprocal_response"] - 1)
    rel_own = abs(row["reciprocal_response"] / own - 1)
    eps_h = float(np.spacing(z_native.max())) / drv.amplitude
    print(
        f"A0 = 1e-7: R^-1 {rel_row:.2g} from native's, {rel_own:.2g} from native's heights; "
        f"z(t) {np.max(np.abs(z - z_native)) / drv.amplitude:.2g} A0; eps H / A0 {eps_h:.2g}"
    )
    assert rel_own < 1e-14
    assert 1e-12 < rel_row < eps_h
    assert np.max(np.abs(z - z_native)) <= 2 * eps_h * drv.amplitude


def test_one_percent_in_k_fails_the_comparison(tmp_path, monkeypatch, program):
    """--scale-k 1.01 (k and the rest state it gives): R^-1 and z(t) move far past the goals."""
    sc = paper()
    engines(tmp_path, monkeypatch, [program, "--scale-k", "1.01"])
    row, z = run_engine("cv", sc, tmp_path)
    native, z_native = run_engine("native", sc, tmp_path)
    assert row["status"] == "ok", row["message"]
    rel = abs(row["reciprocal_response"] / native["reciprocal_response"] - 1)
    dz = float(np.max(np.abs(z - z_native))) / sc.drive.amplitude
    print(f"k x 1.01: R^-1 {rel:.2g} relative, z(t) {dz:.2g} A0")
    assert rel > 1e6 * RTOL_R
    assert dz > 1e6 * ATOL_Z


def small(**measure):
    """5 beads of the paper's column, one transient and two measured periods (cheap)."""
    return paper("column.n_beads=5", "run.transient_periods=1", "run.periods=2",
                 *(f"measure.{k}={str(v).lower()}" for k, v in measure.items()))  # fmt: skip


def test_the_record_starts_at_the_measured_window(tmp_path, monkeypatch, program):
    """Without a trajectory the program records from the first measured step on, and both
    heights (the bead below for separation); with nothing but the response only the top's."""
    engines(tmp_path, monkeypatch, [program])
    for measure in ({"trajectory": False}, {"trajectory": False, "separation": False}):
        sc = small(**measure)
        row, z = run_engine("cv", sc, tmp_path)
        native, _ = run_engine("native", sc, tmp_path)
        assert row["status"] == "ok", row["message"]
        assert z is None
        assert abs(row["reciprocal_response"] / native["reciprocal_response"] - 1) < RTOL_R
        folder = tmp_path / f"cv_{sc.scene_id}"
        data = json.loads((folder / "input.json").read_text())
        _, _, _, n0, n_end = schedule(sc.column, sc.drive, sc.run)
        assert data["time"] == {"dt": row["dt"], "steps": n_end, "first_record": n0}
        assert data["record"]["below"] == sc.run.separation
        lines = [ln.split() for ln in (folder / "output.txt").read_text().splitlines()
                 if not ln.startswith("#")]  # fmt: skip
        assert len(lines) == n_end + 1 - n0
        assert int(lines[0][0]) == n0
        assert {len(ln) for ln in lines} == {2 + sc.run.separation}


def script(tmp_path, name, body):
    path = tmp_path / name
    path.write_text("#!/bin/sh\n" + body + "\n")
    path.chmod(0o755)
    return path


FAILING = {  # script body (after the program's run, "$1" input, "$2" output) -> message part
    "garbage": ('printf "# code fake 0\\nhello world\\n" > "$2"', "is not a table of numbers"),
    "nothing": ("echo done", "no record output.txt written"),
    "crash": ('echo "reading $1"; echo "segmentation fault, sort of" >&2; exit 3',
              "exit status 3: reading input.json / segmentation fault, sort of"),
    "signal": ("kill -SEGV $$", "killed by signal 11 (SIGSEGV)"),
    "rows": ('"$PROG" "$1" "$2" && sed -i "\\$d" "$2"', "rows, expected"),
    "columns": ("\"$PROG\" \"$1\" \"$2\" && sed -i '/^[^#]/s/$/ 0.5/' \"$2\"",
                "columns, expected 3 (STEP Z_TOP Z_BELOW)"),
    "nan": ("\"$PROG\" \"$1\" \"$2\" && sed -i '7s/ [^ ]*$/ nan/' \"$2\"",
            "a non-finite number in data row 5 (4 36.451276322619954 nan)"),
    "steps": ("\"$PROG\" \"$1\" \"$2\" && sed -i '9s/^[0-9]* /12345678 /' \"$2\"",
              "data row 7 is step 12345678, expected step 6 (steps 0 to 1554)"),
}  # fmt: skip


@pytest.mark.parametrize("case", list(FAILING))
def test_failing_programs_give_failed_rows(tmp_path, monkeypatch, program, case):
    body, said = FAILING[case]
    path = script(tmp_path, f"{case}.sh", f'PROG="{program}"\n{body}')
    engines(tmp_path, monkeypatch, [path])
    row, z = run_engine("cv", small(), tmp_path)
    print(case, row["message"])
    assert row["status"] == "failed"
    assert z is None
    assert row["message"].startswith("cv")
    assert said in row["message"]
    assert "(input " in row["message"]  # the input file's path, to rerun it by hand
    assert row["engine_command"] == str(path)


def test_a_hanging_program_is_ended_at_its_time_limit(tmp_path, monkeypatch, program):
    """The script's sleep is in its process group: ended with it, the row failed at once."""
    path = script(tmp_path, "hang.sh", 'echo "working on $1"\nsleep 300')
    engines(tmp_path, monkeypatch, [path], timeout_s=1.5)
    row, _ = run_engine("cv", small(), tmp_path)
    assert row["status"] == "failed"
    assert "timed out after 1.5 s; its last output: working on input.json" in row["message"]
    assert row["wall_time_s"] < 20


def test_a_missing_program_is_unavailable(tmp_path, monkeypatch):
    engines(tmp_path, monkeypatch, [tmp_path / "no-such-program"])
    row, _ = run_engine("cv", small(), tmp_path)
    assert row["status"] == "failed"
    assert row["message"] == f"cv unavailable: {tmp_path / 'no-such-program'}: command not found (or not executable)"  # fmt: skip  # noqa: E501


def table(tmp_path, body):
    path = tmp_path / "bad.toml"
    path.write_text('[engine.cv]\nkind = "command"\n' + body)
    return path


BAD_TABLES = {  # body -> message after "FILE: engine.cv"
    'command = ["x"]\nscheme = "velocity-verlet-lammps"\nflags = 1\n':
        ".flags: unknown key (allowed keys are command, kind, scheme, timeout_s)",
    'command = ["x"]\n': ".scheme: missing: the scheme the code runs, one of "
                         + ", ".join(SCHEMES),
    'command = ["x"]\nscheme = "leapfrog"\n':
        ".scheme: 'leapfrog' is not a scheme beadcol knows (" + ", ".join(SCHEMES) + ")",
    'command = "x"\nscheme = "velocity-verlet-lammps"\n':
        ".command: must be a non-empty list of non-empty strings",
    'command = ["x"]\nscheme = "velocity-verlet-lammps"\ntimeout_s = 0\n':
        ".timeout_s: must be a finite number of seconds above 0 and at most 1e+07, got 0",
}  # fmt: skip


@pytest.mark.parametrize("body", list(BAD_TABLES))
def test_bad_tables_are_input_errors(tmp_path, body):
    path = table(tmp_path, body)
    with pytest.raises(InputError) as err:
        read_engines_file(path)
    assert str(err.value) == f"{path}: engine.cv{BAD_TABLES[body]}"


def test_the_cli_knows_it(tmp_path, cli, program):
    path = tmp_path / "engines.toml"
    path.write_text(f'[engine.cv]\nkind = "command"\ncommand = ["{program}"]\n'
                    'scheme = "velocity-verlet-lammps"\n')  # fmt: skip
    code, out, _ = cli("--engines", path, "info")
    assert f"command: {program}" in out
    assert f"runs: {program} input.json output.txt" in out
    bad = table(tmp_path, 'command = ["x"]\nscheme = 3\n')
    code, _, err = cli("--engines", bad, "info")
    assert code == 2
    assert f"{bad}: engine.cv.scheme: 3 is not a scheme beadcol knows" in err


def test_every_input_file_validates(tmp_path):
    """Bead and wall, Hertz and Hooke, ramp or not, damped or not, clipped or not, each
    damping exponent; the numbers are beadcol's to the last bit."""
    hertz = {"law": "hertz", "young": 1e7, "poisson": 0.3}
    laws = [hertz, hertz | {"damping": "viscoelastic", "gamma_n": 1e3},
            hertz | {"damping": "tsuji", "restitution": 0.5},
            {"law": "hooke", "k_n": 1000.0}, {"law": "hooke", "k_n": 1e3, "damping": "velocity",
                                              "eta_n": 2e-3}]  # fmt: skip
    count = 0
    for law in laws:
        for kind in ("bead", "wall"):
            for ramp in (0.0, 1.5):
                for clip in (True, False):
                    sc = scene_from_dict({
                        "column": {"n_beads": 4, "radius": 1e-3, "density": 2500.0,
                                   "clip_attractive": clip},
                        "contact": law,
                        "drive": {"kind": kind, "amplitude": 1e-7, "frequency": 100.0,
                                  "phase": 0.3, "ramp_periods": ramp},
                        "run": {"transient_periods": 2, "periods": 2},
                    })  # fmt: skip
                    inputs = write_inputs(sc, tmp_path / f"case{count}", VERLET)
                    data = json.loads(inputs.path.read_text())
                    col, drv = sc.column, sc.drive
                    k, c = col.contact_coefficients(kind)
                    assert data["contact"]["driver"]["k"] == k[0]
                    assert data["contact"]["pair"]["c"] == (c[-1] if col.contact_law.damped
                                                            else 0.0)  # fmt: skip
                    assert data["rest"]["overlaps"] == col.rest_overlaps(kind).tolist()
                    assert data["rest"]["heights"] == col.rest_heights(kind).tolist()
                    assert data["drive"]["ramp_time"] == drv.ramp_periods * drv.period
                    assert data["time"]["dt"] == schedule(col, drv, sc.run)[0]
                    count += 1
    for which in SCENES:  # the scenes of the comparison above, and the shipped ones
        write_inputs(SCENES[which](), tmp_path / which, VERLET)
    for name in ("glass", "glass_restitution", "stiff_column"):
        write_inputs(load_scene(shipped_path("scene", name), (), name), tmp_path / name, VERLET)
    assert validate(tmp_path) == count + len(SCENES) + 3 == 48
