"""The speed study (beadcol.harness.studies.speed), quick: files, columns, sane numbers, memory.

Timings are for the benchmark, not for tests: only positivity and finiteness are asserted.
"""

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

import beadcol.harness.engines.lammps.engine as lammps_engine
import beadcol.harness.engines.lammps.library as lammps_library
from beadcol.harness import engines
from beadcol.harness.engines.lammps import timing
from beadcol.harness.studies import STUDIES
from beadcol.harness.studies.speed import setup as speed
from beadcol.harness.studies.speed.timing import measure, timed


def study() -> speed.SpeedStudy:
    """The speed study of its shipped settings."""
    return speed.load_study(STUDIES["speed"].settings())


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    try:
        lammps_library.check_lammps()
    except lammps_library.LammpsUnavailable as err:
        pytest.skip(str(err))
    out = tmp_path_factory.mktemp("speed")
    return out, STUDIES["speed"].run(out, quick=True, progress=False).tables


def test_files_exist(quick):
    out, frames = quick
    for name in ("speed.csv", "memory.csv", "linear_cost.csv", "lammps_breakdown.csv",
                 "speed.png", "memory.png", "speed_summary.md"):  # fmt: skip
        assert (out / name).is_file(), name
        assert (out / name).stat().st_size > 0, name
    assert set(frames) >= {"speed", "memory", "linear_cost"}
    assert "What bounds LAMMPS" in frames["speed"].attrs["summary"]


def test_speed_table(quick):
    out, _ = quick
    df = pd.read_csv(out / "speed.csv")
    required = [
        "n_beads", "damping", "steps", "dt", "native_seconds", "lammps_seconds",
        "native_ns_per_bead_step", "lammps_ns_per_bead_step", "ratio_lammps_over_native",
        "lammps_norecord_seconds", "pair_fraction", "neigh_fraction", "comm_fraction",
        "modify_fraction", "other_fraction",
    ]  # fmt: skip
    assert not set(required) - set(df.columns)
    assert sorted(set(df["n_beads"])) == study().sizes(quick=True)
    assert set(df["damping"]) == {"none", "viscoelastic"}
    timings = [c for c in df.columns if c.endswith(("_seconds", "_ns_per_bead_step"))]
    timings += ["ratio_lammps_over_native", "dt", "steps"]
    values = df[[c for c in timings if c != "lammps_setup_seconds"]].to_numpy(float)
    assert np.all(np.isfinite(values))
    assert np.all(values > 0)
    fractions = df[[f"{s.lower()}_fraction" for s in timing.SECTIONS]].to_numpy(float)
    assert np.all(fractions >= 0)
    assert np.all(np.abs(fractions.sum(axis=1) - 1) < 0.01)
    # the same scene on both engines: same trajectory to round-off of the absolute heights
    assert np.all(np.abs(df["top_z_difference_lammps_m"]) < 1e-8)
    if "top_z_difference_liggghts_m" in df:  # LIGGGHTS prints 15 digits of displacements
        assert np.all(np.abs(df["top_z_difference_liggghts_m"]) < 1e-8)


def test_native_memory_does_not_grow(quick):
    out, _ = quick
    mem = pd.read_csv(out / "memory.csv")
    assert {"engine", "steps", "peak_increase_mib"} <= set(mem.columns)
    assert {"native", "lammps"} <= set(mem["engine"])
    assert np.all(np.isfinite(mem["peak_increase_mib"]))
    native = mem[mem["engine"] == "native"].set_index("steps")["peak_increase_mib"]
    assert {10_000, 100_000} <= set(native.index)
    assert native[100_000] < native[10_000] + 5.0
    assert native.max() < 5.0


def test_linear_cost(quick):
    out, _ = quick
    lin = pd.read_csv(out / "linear_cost.csv")
    row = lin[(lin["n_beads"] == 10_000) & (lin["n_frequencies"] == 1000)]
    assert len(row) == 1
    assert math.isfinite(row["seconds"].iloc[0])
    assert row["seconds"].iloc[0] > 0


def test_parse_log_breakdown():
    text = """Loop time of 0.108031 on 1 procs for 200 steps with 10001 atoms

MPI task timing breakdown:
Section |  min time  |  avg time  |  max time  |%varavg| %total
---------------------------------------------------------------
Pair    | 0.084508   | 0.084508   | 0.084508   |   0.0 | 78.23
Neigh   | 0          | 0          | 0          |   0.0 |  0.00
Comm    | 1.9148e-05 | 1.9148e-05 | 1.9148e-05 |   0.0 |  0.02
Output  | 4.6489e-05 | 4.6489e-05 | 4.6489e-05 |   0.0 |  0.04
Modify  | 0.020682   | 0.020682   | 0.020682   |   0.0 | 19.14
Other   |            | 0.002776   |            |       |  2.57

Nghost:              0 ave           0 max           0 min
Neighbor list builds = 0
"""
    info = timing.parse_log(text)
    assert info["loop_seconds"] == pytest.approx(0.108031)
    assert info["pair_fraction"] == pytest.approx(0.084508 / 0.108031)  # printed: 78.23 %
    assert info["other_seconds"] == pytest.approx(0.002776)
    assert info["neighbor_builds"] == 0
    assert info["ghosts"] == 0
    with pytest.raises(ValueError, match="breakdown"):
        timing.parse_log(text.split("MPI task")[0])
    two = timing.parse_log(text + text.replace("builds = 0", "builds = 3"))  # a ramp's two runs
    assert two["loop_seconds"] == pytest.approx(2 * 0.108031)
    assert two["pair_seconds"] == pytest.approx(2 * 0.084508)
    assert two["pair_fraction"] == pytest.approx(info["pair_fraction"])
    assert two["neighbor_builds"] == 3
    unsaid = timing.parse_log(text + text.replace("Neighbor list builds = 0\n", ""))
    assert unsaid["neighbor_builds"] == -1  # not 0: one run does not say
    with pytest.raises(ValueError, match="breakdown"):  # a run without its summary
        timing.parse_log(text.split("MPI task")[0] + text)


def test_study_data_names_the_engines():
    """The study's engines and their roles come from its data file, their timing functions from
    the engines (``Engine.time_run``)."""
    study = speed.load_study(STUDIES["speed"].settings())
    assert study.reference == "native"
    assert study.externals == ("lammps", "liggghts")
    assert not engines.get(study.reference).external
    assert study.timers["lammps"] is lammps_engine.LammpsEngine.time_run  # the engine's own
    assert set(study.timers) == {"native", "lammps", "liggghts", "yade", "kratos", "esys"}
    assert {v.name for v in study.variants_of("lammps", every_size=True)} == {"norecord", "classic"}
    assert {v.name for v in study.variants_of("lammps")} == {"norecord", "classic", "nodrive"}


def test_paper_scene_scaled_to_n_beads():
    study = speed.load_study(STUDIES["speed"].settings())
    scene = speed.speed_scene(study, 1000, "viscoelastic", 100)
    paper = speed.speed_scene(study, 100, "viscoelastic", 100)
    assert scene.column.n_beads == 1000
    assert scene.column.length == pytest.approx(10 * paper.column.length, rel=1e-12)
    assert scene.column.radius == pytest.approx(paper.column.radius, rel=1e-12)  # same beads
    assert scene.column.kappa == pytest.approx(10 * paper.column.kappa, rel=1e-12)
    assert scene.column.b == pytest.approx(paper.column.b, rel=1e-12)
    assert speed.speed_scene(study, 1000, "none", 100).column.b == 0


def test_an_engine_without_a_timing_function_is_timed_through_run_engine(tmp_path):
    study = speed.load_study(STUDIES["speed"].settings())
    generic = replace(study, timers={})
    scene = speed.speed_scene(study, 10, "none", 200)
    result = timed(generic, "native", scene, tmp_path, quick=True)
    assert result["steps"] == 200
    assert result["seconds"] > 0
    assert math.isnan(result["z_top"])  # no trajectory recorded
    # the native timing function integrates the same steps
    assert measure(study, "native", scene, tmp_path)["steps"] == 200


def test_codes_table_times_every_code_on_one_scene(quick):
    """Every installed code on the restitution wall scene (esys, which has no Hertzian wall,
    on its own: the paper's column on a driven bead): the same steps per N, the same dt on
    the shared scene, a positive cost, and native the cheapest per bead-step."""
    _, frames = quick
    codes = frames["codes"]
    installed = {e for e in ("native", "lammps", "liggghts", "yade", "kratos", "esys")
                 if not engines.get(e).unavailable()}  # fmt: skip
    assert set(codes.engine) == installed
    assert set(codes[codes.engine == "esys"].scene) <= {"paper"}
    assert set(codes[codes.engine != "esys"].scene) == {"glass_restitution"}
    for _, group in codes.groupby("n_beads"):
        assert group.steps.nunique() == 1
        assert group[group.scene == "glass_restitution"].dt.nunique() == 1
        assert np.all(group.ns_per_bead_step > 0)
        native = group[group.engine == "native"].ns_per_bead_step.iloc[0]
        assert native == group.ns_per_bead_step.min()


@pytest.mark.code("esys")
def test_esys_times_its_own_step_loop(tmp_path):
    """ESyS' ``time_run``: its script's timing of the step loop (s), within the whole run's."""
    scene = speed.speed_scene(study(), 10, "none", 200)  # Hertz, undamped, a driven bead
    result = measure(study(), "esys", scene, tmp_path)
    native = measure(study(), "native", scene, tmp_path)
    assert (result["steps"], result["dt"]) == (200, native["dt"])
    assert 0 < result["seconds"] < result["compare"]["process"]
