"""The stability suite (beadcol.harness.studies.stability) in quick mode: a row for every scene and
engine, ok rows pass their accuracy check, and the behaviour measured for each hard scene.

The suite runs once per module, as ``beadcol bench --quick --only stability`` from an empty
folder (about 10 s: native with its dt/2 reruns on one thread, LAMMPS where it fits the
quick budget on the other); its scenes are package data. Tolerances are stated beside each
assertion; the numbers in the comments are those measured in the quick mode.
"""

import math
import shutil
import subprocess
import sys
from dataclasses import replace
from importlib import resources
from pathlib import Path

import pandas as pd
import pytest

import beadcol.harness.engines.lammps.library as lammps_library
from beadcol.harness import engines
from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.reader import InputError
from beadcol.harness.studies import STUDIES
from beadcol.harness.studies.stability import judge, runner
from beadcol.harness.studies.stability import scenes as stability
from beadcol.reference_solver.solver import STEP_FRACTION

STATUSES = {"ok", "failed", "refused", "skipped"}


def _lammps_missing() -> str:
    try:
        lammps_library.check_lammps()
    except (lammps_library.LammpsUnavailable, OSError) as err:
        return str(err)
    return ""


def _beadcol() -> list[str]:
    found = shutil.which("beadcol", path=str(Path(sys.executable).parent))
    return [found] if found else [sys.executable, "-m", "beadcol"]


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """``beadcol bench --quick --only stability --out out`` run from an empty folder."""
    cwd = tmp_path_factory.mktemp("empty")
    done = subprocess.run(
        [*_beadcol(), "bench", "--quick", "--only", "stability", "--out", "out"],
        cwd=cwd, capture_output=True, text=True, timeout=600, check=False,
    )  # fmt: skip
    return cwd, done


@pytest.fixture(scope="module")
def suite(bench):
    cwd, done = bench
    assert done.returncode == 0, done.stderr[-2000:]
    out = cwd / "out"
    return out, pd.read_csv(out / "stability.csv")


@pytest.fixture(scope="module")
def scenes():
    return stability.load_suite(STUDIES["stability"].settings()).scenes


@pytest.fixture(scope="module")
def table(suite):
    return suite[1].set_index(["scene", "engine"])


def row(table, scene, engine="native"):
    return table.loc[(scene, engine)]


def lammps_row(table, scene):
    r = row(table, scene, "lammps")
    if r["status"] == "skipped" and _lammps_missing():
        pytest.skip(f"LAMMPS unavailable: {_lammps_missing()}")
    return r


# --- the suite's definition ----------------------------------------------------------------


def test_bench_runs_from_an_empty_folder(bench, scenes):
    """The suite's data is package data: the command needs no file of the working folder."""
    cwd, done = bench
    assert done.returncode == 0, done.stderr[-2000:]
    assert "wrote the studies into out" in done.stdout + done.stderr
    assert [p.name for p in cwd.iterdir()] == ["out"]
    frame = pd.read_csv(cwd / "out" / "stability.csv")
    assert len(frame) == sum(len(sc.engines) for sc in scenes)


def test_scene_files_are_all_read_and_valid(scenes):
    folder = resources.files("beadcol.harness") / "data" / "studies" / "stability"
    shipped = sorted(p.name for p in folder.iterdir() if p.name.endswith(".toml"))
    assert len(shipped) == 21
    assert [Path(sc.source).name for sc in scenes] == shipped  # every file, in name order
    refused = set()
    for sc in scenes:
        for quick in (False, True):
            data = sc.data(quick)
            if data is None:
                assert quick, sc.name
                continue
            try:
                scene_from_dict(data, sc.name)
            except InputError:
                refused.add(sc.name)
    # the scenes the scene validation refuses on purpose (their rows say why)
    assert refused == {"large column, damped", "strong drive on the paper column",
                       "overdamped, undamped step rule"}  # fmt: skip


def test_a_bad_scene_file_names_the_file_and_the_key(tmp_path):
    good = stability.scene_files()[0].read_text()
    for extra, key in (('quantity = "sometimes"\n', "quantity"), ('colour = "red"\n', "colour"),
                       ('engines = ["native", "linear"]\n', "engines"),
                       ('derive = "by magic"\n', "derive")):  # fmt: skip
        text = "\n".join(ln for ln in good.splitlines() if not ln.startswith(key)) + "\n"
        path = tmp_path / f"bad_{key}.toml"
        path.write_text(extra + text)
        with pytest.raises(InputError, match=f"bad_{key}.toml: {key}"):
            stability.read_scene(path)
    path = tmp_path / "bad_set.toml"
    path.write_text(good + '\n[set]\n"column.colour" = 1\n')
    with pytest.raises(InputError, match="column.colour"):
        stability.read_scene(path)


def test_suite_definition(scenes):
    names = [sc.name for sc in scenes]
    assert len(names) == len(set(names))
    for sc in scenes:
        assert set(sc.engines) <= set(engines.names()), sc.name
        assert not engines.get(sc.checked).external
        assert all(engines.get(e).external for e in sc.compared)
        assert sc.tests
        assert sc.quantity in stability.QUANTITIES
        assert sc.data(quick=False) is not None
        if sc.quick is None:
            assert sc.data(quick=True) is None, sc.name
            assert sc.full_only, sc.name
    # the brief's scenes are all there
    for name in ("stiff contacts", "single bead", "two beads", "large column, undamped",
                 "strong drive, Gamma = 3", "strong drive, Gamma = 10", "overdamped contacts",
                 "attractive forces, clipped", "attractive forces, unclipped",
                 "vanishing amplitude", "resonance, undamped", "resonance, damped",
                 "low frequency", "very low frequency"):  # fmt: skip
        assert name in names


def test_full_mode_sizes(scenes):
    full = {sc.name: sc.data(quick=False) for sc in scenes}
    assert full["large column, undamped"]["column"]["n_beads"] == 100_000
    assert full["very low frequency"]["drive"]["Omega"] == 0.01
    assert full["low frequency"]["drive"]["Omega"] == 0.1
    assert full["stiff contacts"]["column"]["kappa"] == 2.0e9
    assert full["vanishing amplitude"]["drive"]["amplitude"] == 1e-12
    assert full["vanishing amplitude"]["column"]["length"] == 50.0
    assert full["overdamped contacts"]["column"]["b"] == 30.0


def test_resonance_scenes_drive_at_the_first_eigenfrequency(scenes):
    for sc in scenes:
        if sc.name.startswith("resonance"):
            for quick in (True, False):
                data = sc.data(quick)
                omega1 = stability.first_eigen_Omega(data)
                assert data["drive"]["Omega"] == pytest.approx(omega1, rel=1e-12)
                assert 1.7 < omega1 < 1.79  # N = 10: 1.714, N = 100: 1.7796


def test_estimate_is_first_order_richardson():
    coarse = {"reciprocal_response": 1.0, "response_spread": 1e-4, "separation_time": 0.5,
              "dt": 1e-3}  # fmt: skip
    fine = {"reciprocal_response": 1.0 + 1e-4, "response_spread": 0.0, "separation_time": 0.5}
    est = judge.estimate("steady", coarse, fine, period=2.0)
    assert est["err_step"] == pytest.approx(2e-4)
    assert est["err_window"] == pytest.approx(1e-4)
    assert est["estimated_error"] == pytest.approx(3e-4)
    assert judge.estimate("transient", coarse, fine, 2.0)["estimated_error"] == (
        pytest.approx(2e-4)
    )
    sep = judge.estimate("separation", coarse, fine, 2.0)
    assert sep["err_separation"] == pytest.approx(1e-3 / 2.0)  # detection resolution dt
    fine_apart = fine | {"separation_time": math.nan}  # only one of the runs separates
    assert judge.estimate("separation", coarse, fine_apart, 2.0)["estimated_error"] == (math.inf)


# --- the table -------------------------------------------------------------------------------


def test_every_scene_has_a_row_per_engine(suite, scenes):
    _, frame = suite
    for sc in scenes:
        for engine in sc.engines:
            rows = frame[(frame.scene == sc.name) & (frame.engine == engine)]
            assert len(rows) == 1, (sc.name, engine)
    assert len(frame) == sum(len(sc.engines) for sc in scenes)
    assert set(frame.status) <= STATUSES
    assert frame.verdict.str.len().min() > 0
    assert frame.message.notna().all()
    for column in ("dt", "steps", "reciprocal_response", "estimated_error", "err_step",
                   "err_window", "reference_value", "reference_error", "separated",
                   "wall_time_s", "verdict"):  # fmt: skip
        assert column in frame.columns


def test_ok_rows_pass_their_accuracy_check(suite):
    _, frame = suite
    ok = frame[frame.status == "ok"]
    assert len(ok) >= 10
    assert ok.passes.all()
    assert (ok.estimated_error <= judge.TOLERANCE).all()
    linear = ok[ok.linear_applies == True]  # noqa: E712 - NaN where there is no reference
    assert (linear.reference_error <= judge.TOLERANCE).all()
    assert ok.verdict.str.startswith("passes its accuracy check").all()
    # nothing else says it passes
    assert not frame[frame.status != "ok"].verdict.str.startswith("passes").any()


def test_native_statuses(table):
    expected = {
        "paper": "ok", "stiff contacts": "ok", "single bead": "ok", "two beads": "ok",
        "large column, damped": "refused", "large column, undamped": "skipped",
        "strong drive on the paper column": "refused", "overlap beyond the radius": "failed",
        "strong drive, Gamma = 3": "ok", "strong drive, Gamma = 10": "ok",
        "overdamped contacts": "ok", "overdamped, undamped step rule": "refused",
        "attractive forces, clipped": "ok", "attractive forces, unclipped": "ok",
        "vanishing amplitude": "ok", "small amplitude": "skipped",
        "resonance, undamped": "failed", "resonance, damped": "ok", "low frequency": "ok",
        "very low frequency": "skipped",
    }  # fmt: skip
    for scene, status in expected.items():
        assert row(table, scene)["status"] == status, scene


def test_automatic_step_is_stable(table):
    ran = table.xs("native", level="engine")
    ran = ran[ran.engine_status.notna()]
    assert len(ran) >= 14
    # a tenth of the stability bound, and no run stopped for instability
    assert (ran.dt_auto <= STEP_FRACTION * ran.dt_bound * (1 + 1e-12)).all()
    assert (ran.dt <= ran.dt_auto * (1 + 1e-12)).all()
    for message in ran[ran.engine_status != "ok"].message:
        assert "overlap exceeded the bead radius" in message
    assert not ran.message.str.contains("non-finite|runaway").any()


def test_refusals_name_the_reason(table):
    assert "steps" in row(table, "large column, damped")["message"]
    assert "bead radius" in row(table, "strong drive on the paper column")["message"]
    naive = row(table, "overdamped, undamped step rule")["message"]
    assert "run.dt" in naive
    assert "above the stable bound" in naive
    for scene in ("large column, damped", "strong drive on the paper column"):
        assert row(table, scene, "lammps")["status"] == "refused"  # the same validation
    assert row(table, "large column, undamped")["message"].startswith("skipped: full run only")


# --- the specific expectations -----------------------------------------------------------


def test_stiff_contacts_scale_with_the_hertz_stiffness(table, scenes):
    paper, stiff = row(table, "paper"), row(table, "stiff contacts")
    ratio = stiff["kappa"] / paper["kappa"]
    assert ratio == pytest.approx(1e6)
    assert stiff["A0_over_gamma2"] == pytest.approx(paper["A0_over_gamma2"], rel=1e-12)
    # omega_max ~ sqrt(s), s = 1.5 sqrt(R) mu sqrt(xi) ~ mu^(2/3) for the same column and
    # load: dt ~ kappa^(-1/3) = s^(-1/2), 100 times smaller (not 1e3 = kappa^(-1/2))
    assert paper["dt_auto"] / stiff["dt_auto"] == pytest.approx(ratio ** (1 / 3), rel=1e-9)
    scenes = {
        name: scene_from_dict(sc.data(quick=True))
        for sc in scenes
        for name in ("paper", "stiff contacts")
        if sc.name == name
    }
    s_paper = scenes["paper"].column.rest_stiffness("bead")[0][0]
    s_stiff = scenes["stiff contacts"].column.rest_stiffness("bead")[0][0]
    assert paper["dt_auto"] / stiff["dt_auto"] == pytest.approx(
        (s_stiff / s_paper) ** 0.5, rel=1e-9
    )
    # in continuum units it is the paper's scene: same dt / T, same R^-1 (measured: 2e-15)
    assert paper["dt_auto"] / paper["time_scale_s"] == pytest.approx(
        stiff["dt_auto"] / stiff["time_scale_s"], rel=1e-9
    )
    assert stiff["reciprocal_response"] == pytest.approx(paper["reciprocal_response"], rel=1e-9)
    assert stiff["status"] == paper["status"] == "ok"


def test_small_columns_pass_at_the_automatic_step(table):
    """N = 1 and 2: the slowest mode is close to the stiffest, and the automatic step also
    resolves it (omega_1 dt <= 0.02). Before that rule the estimated error at the automatic
    step was 1.1e-2 (N = 1) and 1.4e-3 (N = 2): the suite had to halve it 3 times and once."""
    for scene in ("single bead", "two beads"):
        r = row(table, scene)
        assert r["status"] == "ok", scene
        assert r["refinements"] == 0, scene
        assert r["estimated_error"] < 1e-3
        assert r["reference_error"] <= r["estimated_error"]
        lmp = lammps_row(table, scene)
        assert lmp["dt"] == pytest.approx(r["dt_auto"], rel=1e-12)
        assert lmp["status"] == "ok"
        assert lmp["native_difference"] < judge.ROUNDOFF


def test_clipping_changes_the_result_and_both_pass(table):
    clipped = row(table, "attractive forces, clipped")
    unclipped = row(table, "attractive forces, unclipped")
    assert clipped["status"] == unclipped["status"] == "ok"
    assert clipped["dt"] == unclipped["dt"]
    # measured: 1.0701 and 0.99893, 7.1 % apart, 70 times the tolerance (the attractive
    # force holds the column together: the unclipped column moves as the linear one)
    difference = abs(clipped["reciprocal_response"] / unclipped["reciprocal_response"] - 1)
    assert difference > 20 * judge.TOLERANCE
    assert unclipped["reciprocal_response"] == pytest.approx(unclipped["reference_value"], rel=1e-4)
    for scene in ("attractive forces, clipped", "attractive forces, unclipped"):
        lmp = lammps_row(table, scene)
        assert lmp["status"] == "ok"
        assert lmp["native_difference"] < judge.ROUNDOFF


def test_vanishing_amplitude(table):
    native = row(table, "vanishing amplitude")
    assert native["status"] == "ok"
    assert native["linear_applies"]
    # measured 1.5e-4 (5 + 5 periods: window), 2.5e-5 in the full run (round-off, below)
    assert native["reference_error"] <= 3e-4
    lmp = lammps_row(table, "vanishing amplitude")
    # LAMMPS integrates absolute heights: the drive's step (1.6e-16 m) is below the spacing
    # of doubles at 38 m (7.1e-15 m), its motion is lost (R^-1 = 716 instead of 0.626 when
    # it was let through); the engine now says so instead of returning that number
    assert lmp["status"] == "failed"
    assert "lost to round-off" in lmp["message"]


def test_native_keeps_a_vanishing_amplitude(scenes):
    """Native's response at A0 = 1e-12 and 1e-14 m equals its value at 1e-8 m (the same
    linear response) to 1e-10: the kernels compute the force increment over the rest state
    from the overlap change itself (measured 4.6e-12; with forces from total overlaps it was
    2e-5 at 1e-12 m and 5e-3 at 1e-14 m, the rounding of a 0.19 m overlap)."""
    sc = next(s for s in scenes if s.name == "vanishing amplitude")
    data = sc.data(quick=True)
    values = {}
    for amplitude in (1e-8, 1e-12, 1e-14):
        data["drive"]["amplitude"] = amplitude
        values[amplitude] = run_engine("native", scene_from_dict(data))[0]["reciprocal_response"]
    for amplitude in (1e-12, 1e-14):
        assert abs(values[amplitude] / values[1e-8] - 1) < 1e-10


def test_resonance(table):
    undamped, damped = row(table, "resonance, undamped"), row(table, "resonance, damped")
    # undamped: R^-1 measured and finite (0.0159 after 10 + 10 periods, falling as 1/t), but
    # the halves of the window disagree by a third: the check fails honestly
    assert 0 < undamped["reciprocal_response"] < 0.1
    assert undamped["err_window"] > 0.1
    assert undamped["status"] == "failed"
    assert "window spread" in undamped["message"]
    assert "no steady response" in undamped["message"]
    assert undamped["reference_value"] < 1e-9  # the linear response is infinite (a pole)
    # damped (b = 0.03): 0.025927 against the linear 0.025925 (estimated error 6.3e-5)
    assert damped["status"] == "ok"
    assert math.isfinite(damped["reciprocal_response"])
    assert damped["reciprocal_response"] == pytest.approx(damped["reference_value"], rel=1e-3)
    for scene in ("resonance, undamped", "resonance, damped"):
        assert lammps_row(table, scene)["native_difference"] < judge.ROUNDOFF


def test_strong_drive(table):
    for scene in ("strong drive, Gamma = 3", "strong drive, Gamma = 10"):
        r = row(table, scene)
        assert r["status"] == "ok", scene
        assert r["separated"], scene
        assert math.isfinite(r["separation_time"])
        # the automatic step is cut for the impacts: 0.17 (Gamma = 3) and 0.11 (Gamma = 10)
        # of the step without drive
        assert r["dt_auto"] < 0.2 * r["dt_rest"]
        # the dt/2 rerun agrees on the first separation time (to its detection resolution
        # dt) and on the response over the first periods
        assert r["err_separation"] <= judge.TOLERANCE
        assert r["err_step"] <= judge.TOLERANCE
        lmp = lammps_row(table, scene)
        assert lmp["status"] == "ok"
        assert lmp["separation_time"] == pytest.approx(r["separation_time"], abs=r["dt"])
    g3, g10 = row(table, "strong drive, Gamma = 3"), row(table, "strong drive, Gamma = 10")
    assert g10["dt_auto"] < g3["dt_auto"]


def test_overlap_beyond_the_radius(table):
    native = row(table, "overlap beyond the radius")
    assert native["status"] == "failed"
    assert "overlap exceeded the bead radius" in native["message"]
    lmp = lammps_row(table, "overlap beyond the radius")
    # LAMMPS has no such check: it returns a number (R^-1 = 1.81) from the same state
    assert lmp["engine_status"] == "ok"
    assert math.isfinite(lmp["reciprocal_response"])
    assert lmp["status"] == "failed"
    assert lmp["verdict"].startswith("less accurate than native")


def test_overdamped_step_is_set_by_the_damping(table):
    r = row(table, "overdamped contacts")
    assert r["status"] == "ok"
    assert r["reciprocal_response"] == pytest.approx(r["reference_value"], rel=1e-4)
    # the undamped rule's step (0.00182 s) is refused: the damped bound is 4.0e-5 s
    naive = row(table, "overdamped, undamped step rule")["message"]
    assert "4.01023e-05 s" in naive


def test_low_frequency(table):
    r = row(table, "low frequency")
    assert r["status"] == "ok"
    assert r["steps"] > 1e6
    assert r["reciprocal_response"] == pytest.approx(r["reference_value"], rel=1e-6)
    skipped = row(table, "low frequency", "lammps")
    assert skipped["status"] == "skipped"
    if not _lammps_missing():
        assert "budget" in skipped["message"]  # 1.1e6 steps of 101 atoms: about 11 s


# --- no scene without a row ----------------------------------------------------------------


def _one_scene(name):
    suite = stability.load_suite(STUDIES["stability"].settings())
    return replace(suite, scenes=[sc for sc in suite.scenes if sc.name == name])


def _run(out, suite):
    """Run these scenes of the suite in the quick mode: its table."""
    return STUDIES["stability"].run(out, True, progress=False, suite=suite).tables["stability"]


def test_without_lammps_the_lammps_rows_are_skipped(tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "unavailable", lambda engine, label: "no LAMMPS here")
    one = _one_scene("two beads")
    frame = _run(tmp_path, one).set_index("engine")
    assert frame.loc["native", "status"] == "ok"
    assert frame.loc["lammps", "status"] == "skipped"
    assert frame.loc["lammps", "message"] == "skipped: no LAMMPS here"


def test_an_internal_error_is_a_failed_row(tmp_path, monkeypatch):
    def broken(*args):
        raise RuntimeError("boom")

    monkeypatch.setattr(runner, "unavailable", lambda engine, label: "no LAMMPS here")
    monkeypatch.setattr(runner, "checked_row", broken)
    one = _one_scene("single bead")
    frame = _run(tmp_path, one).set_index("engine")
    assert frame.loc["native", "status"] == "failed"
    assert "internal error of the suite: RuntimeError: boom" in frame.loc["native", "message"]
    assert len(pd.read_csv(tmp_path / "stability.csv")) == 2
