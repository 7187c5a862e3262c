"""LAMMPS (from PyPI) against the native solver: single contacts, trajectories, response."""

import math
import re
import shutil

import numpy as np
import pytest

import beadcol.harness.engines.lammps.engine as lammps_engine
import beadcol.harness.engines.lammps.library as lammps_library
from beadcol.harness.engines import run_engine, scene_from_dict
from beadcol.harness.engines.lammps import inputs as decks
from beadcol.harness.engines.lammps import timing
from beadcol.reference_solver import driver, kernels
from beadcol.reference_solver.solver import schedule


def scene(kind="bead", pair_style="granular", n_beads=10, b=0.0, clip=False, periods=(2, 10),
          measure=None, **drive):  # fmt: skip
    """Paper-like continuum scene (L = N/2 m), short run (measure: default the trajectory)."""
    column = {"n_beads": n_beads, "length": 50.0 * n_beads / 100, "kappa": 2000.0, "b": b,
              "density": 2500.0, "clip_attractive": clip}  # fmt: skip
    drive = {"kind": kind, "Omega": 1.0} | drive
    if "Gamma" not in drive:
        drive["amplitude"] = 1e-4
    return scene_from_dict({
        "column": column, "drive": drive,
        "run": {"transient_periods": periods[0], "periods": periods[1], "steady": False},
        "measure": measure or {"trajectory": True}, "lammps": {"pair_style": pair_style},
    })  # fmt: skip


def lammps_contact_force(sc, workdir, overlap, approach_speed):
    """LAMMPS' normal force (N) on the top bead of a one-bead deck at overlap and speed."""
    deck = decks.render(sc, workdir)
    lmp = lammps_library.open_deck(deck, workdir / "log.lammps")
    try:
        r = sc.column.radius
        wall = sc.drive.kind == "wall"
        z_below = sc.drive.amplitude  # driver (bead or wall plane) at t = 0
        top = 1 if wall else 2
        z_top = z_below + (r if wall else 2 * r) - overlap
        lmp.command(f"set atom {top} z {z_top!r}")
        lmp.command("velocity all set 0.0 0.0 0.0 units box")
        lmp.command(f"set atom {top} vz {-approach_speed!r}")
        lmp.command("run 0")
        ids = lmp.numpy.extract_atom("id")
        f = lmp.numpy.extract_atom("f")
        fz = {int(i): float(f[k, 2]) for k, i in enumerate(ids[: lmp.get_natoms()])}
        return fz[top] + sc.column.mass * sc.column.gravity  # remove gravity
    finally:
        lmp.close()


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("pair_style", ["granular", "gran/hertz/history"])
@pytest.mark.parametrize("clip", [False, True])
@pytest.mark.parametrize("approach_speed", [0.3, -2.0])
def test_single_contact_force_equals_native_law(tmp_path, kind, pair_style, clip, approach_speed):
    sc = scene(kind, pair_style, n_beads=1, b=0.3, clip=clip)
    col = sc.column
    overlap = 0.01 * col.radius
    c = col.contact_prefactors(kind)[0]
    m = col.mass
    native = m * kernels.viscoelastic_force(
        overlap, approach_speed, c * col.mu / m, c * col.alpha / m, 0.0 if clip else -math.inf
    )
    force = lammps_contact_force(sc, tmp_path, overlap, approach_speed)
    elastic = c * col.mu * overlap**1.5
    if native == 0.0:  # clipped: LAMMPS must give exactly no force
        assert clip
        assert abs(force) <= 1e-12 * elastic
    else:
        assert force == pytest.approx(native, rel=1e-12)
    if approach_speed < 0 and not clip:
        assert native < 0  # the case is attractive, so clipping is exercised


CASES = [(k, p, b, c) for k in ("bead", "wall") for p in ("granular", "gran/hertz/history")
         for b, c in ((0.0, False), (0.03, False), (0.03, True))]  # fmt: skip


@pytest.mark.parametrize("b", [0.0, 0.03])
def test_ramped_bead_drive_trajectories_agree(tmp_path, b):
    """The smooth amplitude ramp of the driven bead, written as LAMMPS variables."""
    sc = scene("bead", n_beads=10, b=b, periods=(4, 4), ramp_periods=3)
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude


@pytest.mark.parametrize(("kind", "pair_style", "b", "clip"), CASES)
def test_trajectories_agree_to_round_off(tmp_path, kind, pair_style, b, clip):
    """Same scene and dt: native and LAMMPS top bead z(t) within 1e-6 A0 over 12 periods."""
    sc = scene(kind, pair_style, n_beads=10, b=b, clip=clip)
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert native["dt"] == lmp["dt"]
    assert native["steps"] == lmp["steps"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude
    assert lmp["reciprocal_response"] == pytest.approx(native["reciprocal_response"], rel=1e-8)
    assert (tmp_path / f"lammps_{sc.scene_id}" / "in.lmp").exists()
    assert (tmp_path / f"lammps_{sc.scene_id}" / "log.lammps").exists()


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("clip", [False, True])
def test_bouncing_column_trajectories_agree(tmp_path, kind, clip):
    """Gamma = 2: the top contacts open and close, damping is clipped or not."""
    sc = scene(kind, n_beads=3, b=0.3, clip=clip, periods=(1, 4), Gamma=2.0, Omega=3.0)
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert native["separated"]
    assert lmp["separated"]
    assert lmp["separation_time"] == native["separation_time"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude


def test_paper_scene_response_agrees_to_1e_6(tmp_path):
    """N = 100, A0 = 0.1 mm, b = 0.03, Omega = 1 (a short window: same samples on both)."""
    sc = scene_from_dict({
        "column": {"n_beads": 100, "length": 50.0, "kappa": 2000.0, "b": 0.03, "density": 2500.0},
        "drive": {"kind": "bead", "amplitude": 1e-4, "Omega": 1.0},
        "run": {"transient_periods": 1, "periods": 2, "steady": False},
    })  # fmt: skip
    native, _ = run_engine("native", sc, tmp_path)
    lmp, _ = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert lmp["lammps_version"] == lmp["engine_version"] == lammps_library.check_lammps()
    assert abs(lmp["reciprocal_response"] / native["reciprocal_response"] - 1) < 1e-6
    assert abs(lmp["response_phase"] - native["response_phase"]) < 1e-6


def test_lammps_error_is_a_failed_row_and_the_next_case_runs(tmp_path, monkeypatch):
    broken = tmp_path / "templates"
    shutil.copytree(decks.TEMPLATES, broken)
    deck = broken / "bead_column.lmp"
    deck.write_text(deck.read_text().replace("pair_style      granular", "pair_style      nosuch"))
    monkeypatch.setattr(decks, "TEMPLATES", broken)
    bad, _ = run_engine("lammps", scene(n_beads=2), tmp_path / "bad")
    assert bad["status"] == "failed"
    assert "ERROR" in bad["message"]
    assert "nosuch" in bad["message"]
    assert "in.lmp" in bad["message"]
    monkeypatch.undo()
    good, _ = run_engine("lammps", scene(n_beads=2), tmp_path / "good")
    assert good["status"] == "ok", good["message"]


def test_unsafe_work_folder_and_wall_ramp_are_failed_rows(tmp_path):
    row, _ = run_engine("lammps", scene(n_beads=2), tmp_path / "a folder; shell rm")
    assert row["status"] == "failed"
    assert "characters" in row["message"]
    sc = scene("wall", n_beads=2, periods=(2, 2), ramp_periods=1)
    row, _ = run_engine("lammps", sc, tmp_path)
    assert row["status"] == "failed"
    assert "ramp" in row["message"]


def agree(sc, tmp_path):
    """Run native and LAMMPS; assert round-off agreement (1e-6 A0, 1e-9 in R^-1)."""
    native, z_native = run_engine("native", sc, tmp_path)
    lmp, z_lammps = run_engine("lammps", sc, tmp_path)
    assert lmp["status"] == "ok", lmp["message"]
    assert native["steps"] == lmp["steps"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-6 * sc.drive.amplitude
    assert abs(lmp["reciprocal_response"] / native["reciprocal_response"] - 1) < 1e-9
    return lmp


def phase_steps_scene(steps, **kw):
    """The scene at the phase of a whole number of steps past the cosine's quarter period."""
    sc = scene("bead", **kw)
    dt = schedule(sc.column, sc.drive, sc.run)[0]
    shifted = scene("bead", phase=steps * sc.drive.omega * dt, **kw)
    assert schedule(shifted.column, shifted.drive, shifted.run)[0] == dt
    return shifted


# (Omega, phase): a quarter period of whole steps (716 and 896 steps per period at Omega = 1),
# a phase of 5 steps, half steps (478 and 598 steps at Omega = 1.5), a phase of no whole step
DRIVES = [(1.0, 0.0), (1.0, 5), (1.5, 0.0), (1.0, 1.0)]


@pytest.mark.parametrize(("omega", "phase"), DRIVES)
@pytest.mark.parametrize("pair_style", ["granular", "gran/hertz/history"])
@pytest.mark.parametrize("b", [0.0, 0.03])
def test_unramped_bead_drive_evaluates_no_formula(tmp_path, omega, phase, pair_style, b):
    """The driven bead follows an atom turned by fix move rotate at any phase: no formula of
    time is evaluated, and LAMMPS = native."""
    kw = {"n_beads": 10, "b": b, "pair_style": pair_style, "Omega": omega}
    sc = phase_steps_scene(phase, **kw) if isinstance(phase, int) else scene(phase=phase, **kw)
    deck = decks.render(sc, tmp_path / "deck")
    text = deck.path.read_text()
    assert "variable        dz" not in text
    assert "variable        vz" not in text
    assert "time" not in "".join(ln for ln in text.splitlines() if ln.startswith("variable"))
    data = deck.data_path.read_text().splitlines()
    assert deck.drive == "follow"
    assert "fix             drive_phase phase move rotate" in text
    assert "set             atom" not in text  # the driven bead stays at A cos(phase)
    z_start = 1e-4 * math.cos(sc.drive.phase)
    assert f"variable        zdrive equal z[12]-({z_start!r})\n" in text
    assert data[2] == "12 atoms"  # 11 beads and the phase atom
    x, y, z = map(float, data[-1].split()[-3:])
    assert y == 4 * sc.column.radius  # beyond the pair cutoff 2.2 R
    assert (x, z) == (1e-4 * math.sin(sc.drive.phase), z_start)
    assert ("velocity        driven set" in text) == (b > 0)
    agree(sc, tmp_path)


def test_exact_period_gives_omega_to_fix_move():
    for omega in (1.0, 0.707641285619235, 4.2, 123.456):
        period = decks.exact_period(omega, 2 * math.pi / omega)
        assert period == pytest.approx(2 * math.pi / omega, rel=1e-15)
        assert 2 * math.pi / period == omega


# (b, phase, ramp periods): undamped and damped, a phase, a ramp shorter than one step
RAMPS = [(0.0, 0.0, 3), (0.03, 0.0, 3), (0.03, 1.0, 2.5), (0.03, 0.0, 1e-4)]


@pytest.mark.parametrize(("b", "phase", "ramp_periods"), RAMPS)
def test_ramped_bead_drive_is_the_native_drive_then_follows(tmp_path, b, phase, ramp_periods):
    """A ramp shorter than the run: its formula up to the last step before t_ramp, the native
    solver's drive (driver.drive_at) to round-off; then the phase atom's, in a second run
    with no set-up between them (one would put the top bead 1.8e-6 A0 off), and LAMMPS =
    native over the whole run to 1e-9 A0 (measured 2e-10)."""
    sc = scene("bead", b=b, periods=(4, 4), ramp_periods=ramp_periods, phase=phase)
    deck = decks.render(sc, tmp_path / "deck")
    text = deck.path.read_text()
    dt, t_ramp = deck.dt, ramp_periods * sc.drive.period
    n = decks.ramp_end(t_ramp, dt)
    assert n * dt < t_ramp <= (n + 1) * dt or (n == 0 and t_ramp <= dt)
    assert deck.drive == "ramp"
    assert "ternary" not in text  # the formula holds for every step it is evaluated at
    assert "v_s" not in text  # a v_ reference to a variable rounds it to 15 digits
    assert [ln for ln in deck.run.splitlines() if not ln.startswith("#")] == [
        f"run             {n} stop {deck.steps}", "variable        dz equal z[12]",
        *(["variable        vz equal vz[12]"] if b else []),
        f"run             {deck.steps - n} pre no stop {deck.steps}",
    ]  # fmt: skip
    assert "fix             drive_phase phase move rotate" in text
    assert deck.data_path.read_text().splitlines()[2] == "12 atoms"
    drv = sc.drive
    lmp = lammps_library.open_deck(deck, tmp_path / "log.lammps")
    try:  # the driven bead's height and velocity at every step
        lmp.commands_string(
            "variable zd equal z[1]\nvariable vd equal vz[1]\nfix driven all vector 1 v_zd v_vd\n"
            "variable zds vector f_driven[1]\nvariable vds vector f_driven[2]"
        )
        lmp.commands_string(deck.run)
        z, v = (lammps_library.recorded(lmp, name, deck.steps + 1) for name in ("zds", "vds"))
    finally:
        lmp.close()
    steps = np.arange(deck.steps + 1)
    want = np.array([driver.drive_at(k * dt, drv.amplitude, drv.omega, drv.phase, t_ramp)[:2]
                     for k in steps])  # fmt: skip
    # round-off: of the ramp's polynomial (measured 18 ulps of A; the native solver contracts
    # it to FMAs) and of the phase atom's turn; at phase 0 the atom's height is the bit's
    speed = drv.amplitude * drv.omega
    assert np.max(np.abs(z - want[:, 0])) <= 1e-14 * drv.amplitude
    if phase == 0.0:
        assert np.array_equal(z[n + 1 :], want[n + 1 :, 0])
    if b:
        assert np.max(np.abs(v - want[:, 1])) <= 1e-14 * speed
    _, z_native = run_engine("native", sc, tmp_path)
    lmp_row, z_lammps = run_engine("lammps", sc, tmp_path)
    assert lmp_row["status"] == "ok", lmp_row["message"]
    assert np.max(np.abs(z_native - z_lammps)) < 1e-9 * drv.amplitude


def test_ramped_deck_is_timed_over_both_runs(tmp_path):
    """The speed study's timing of a ramped deck: both runs' loop times and sections."""
    sc = scene("bead", b=0.03, periods=(2, 2), ramp_periods=1)
    timed = timing.time_run(sc, tmp_path)
    info = timed["breakdown"]
    log = (tmp_path / "log.lammps").read_text()
    loops = re.findall(r"^Loop time of (\S+) on 1 procs for (\d+) steps", log, re.M)
    assert len(loops) == 2
    assert sum(int(k) for _, k in loops) == timed["steps"]
    assert info["loop_seconds"] == pytest.approx(sum(float(t) for t, _ in loops))
    sections = sum(info[f"{s.lower()}_seconds"] for s in timing.SECTIONS)
    assert sections == pytest.approx(info["loop_seconds"], rel=0.02)
    assert sum(info[f"{s.lower()}_fraction"] for s in timing.SECTIONS) == pytest.approx(1, rel=0.02)


def test_longest_ramp_ends_before_the_last_step():
    """The ramp lasts the transient at most (a scene check): the follow run has steps."""
    for periods in ((2, 2), (3, 1), (1, 1)):
        for omega in (1.0, 0.37, 2.9):
            sc = scene("bead", b=0.03, periods=periods, ramp_periods=periods[0], Omega=omega)
            dt, _, _, n_trans, _ = schedule(sc.column, sc.drive, sc.run)
            assert decks.ramp_end(periods[0] * sc.drive.period, dt) <= n_trans


@pytest.mark.parametrize("kind", ["bead", "wall"])
def test_neighbour_list_is_built_once_and_keeps_recontacts(tmp_path, kind):
    """neigh_modify once: the set-up list holds every adjacent pair; the bouncing column's top
    contacts open and close with it (LAMMPS = native), and it is never rebuilt."""
    sc = scene(kind, n_beads=3, b=0.3, periods=(1, 4), Gamma=2.0, Omega=3.0)
    lmp = agree(sc, tmp_path)
    assert lmp["separated"]
    folder = tmp_path / f"lammps_{sc.scene_id}"
    text = (folder / "in.lmp").read_text()
    assert "neigh_modify    once yes" in text
    assert "fix             integrate free nve\n" in text
    # no pe or pressure compute that per-step fixes schedule: no energy and virial tallies
    assert "uncompute       thermo_pe\nuncompute       thermo_press\n" in text
    assert timing.parse_log((folder / "log.lammps").read_text())["neighbor_builds"] == 0
    if kind == "wall":
        assert "group           bottom id 1" in text
        assert "fix             wall bottom wall/gran" in text


@pytest.mark.parametrize("kind", ["bead", "wall"])
@pytest.mark.parametrize("pair_style", ["granular", "gran/hertz/history"])
def test_heights_recorded_over_the_window_only(tmp_path, kind, pair_style):
    """Without a trajectory the deck records from the first measured step on (fix ave/time
    start, in the same run): the heights there, R^-1 and the separation are those of the
    deck recording every step, bit for bit; earlier samples repeat the first recorded one."""
    kw = {"n_beads": 3, "b": 0.3, "pair_style": pair_style, "periods": (1, 4), "Gamma": 2.0,
          "Omega": 3.0}  # fmt: skip
    full = scene(kind, **kw)
    window = scene(kind, measure={"trajectory": False}, **kw)
    engine = lammps_engine.LammpsEngine()
    deck_full = engine.write(full, tmp_path / "full")
    deck = engine.write(window, tmp_path / "window")
    n0 = deck.first_measured
    assert deck_full.first_recorded == 0
    assert deck.first_recorded == n0 > 0
    text = deck.path.read_text()
    assert f"ave/time 1 1 1 v_ztop v_zlow start {n0}\n" in text
    assert "fix             record all vector 1 f_record_window[1] f_record_window[2]" in text
    z_full, below_full = engine.simulate(deck_full)
    z, below = engine.simulate(deck)
    assert np.array_equal(z[n0:], z_full[n0:])
    assert np.array_equal(below[n0:], below_full[n0:])
    assert np.all(z[:n0] == z[n0])
    assert np.all(below[:n0] == below[n0])
    row_full, _ = run_engine("lammps", full, tmp_path)
    row, trajectory = run_engine("lammps", window, tmp_path)
    assert trajectory is None
    assert row["separated"]
    for key in ("reciprocal_response", "response_phase", "separation_time"):
        assert row[key] == row_full[key], key


def test_nothing_measured_records_nothing(tmp_path):
    """No response, separation or trajectory (the speed study's scenes): no recording fix;
    the engine checks the final heights."""
    measure = {"response": False, "separation": False, "trajectory": False}
    sc = scene("bead", b=0.03, measure=measure)
    engine = lammps_engine.LammpsEngine()
    deck = engine.write(sc, tmp_path / "deck")
    assert deck.first_recorded == deck.steps
    assert "fix             record" not in deck.setup
    z, below = engine.simulate(deck)
    assert below is None
    _, z_full = run_engine("lammps", scene("bead", b=0.03), tmp_path)
    assert np.all(z == z_full[-1])
    row, _ = run_engine("lammps", sc, tmp_path)
    assert row["status"] == "ok", row["message"]


def test_removing_a_fix_removes_the_ones_serving_it():
    setup = ("fix             drive_phase phase move rotate 0 1 0 0 1 0 1.0 units box\n"
             "fix             drive driven move variable NULL NULL v_zdrive NULL NULL NULL\n"
             "fix             record_window all ave/time 1 1 1 v_ztop start 10\n"
             "fix             record all vector 1 f_record_window\n")  # fmt: skip
    assert timing.fixes_to_remove(setup, ["record", "record_below"]) == ["record", "record_window"]
    assert timing.fixes_to_remove(setup, ["drive"]) == ["drive", "drive_phase"]
    assert timing.fixes_to_remove(setup, ["grav"]) == []


FLIGHT = ["column.n_beads=2", "drive.Omega=1.0", "drive.ramp_periods=2",
          "run.transient_periods=4", "run.periods=5", "measure.trajectory=true"]  # fmt: skip


def test_a_flying_top_bead_meets_lammps_within_the_round_off_of_its_flight(tmp_path):
    """The stiff column cut to 2 beads at Omega = 1: its top bead flies (separated).

    In flight each step's rounding of the heights (LAMMPS holds absolute heights, native
    displacements) adds up, a random walk: the top bead's z of the two codes, 1.1e-10 A0 apart
    in the first period (held in contact), end up to 1.2e-7 A0 apart; R^-1 3.7e-9 apart over
    21,460 steps (the transient doubled to 32 periods), 12 times the bound column's
    tolerance 10 eps H / A_N = 3.0e-10 and 0.08 of sqrt(steps) times that (4.4e-8). A native
    column damped 1 % more (b x 1.01; kappa x 1.01 only rescales time at a given Omega) is
    3.5e-3 off, 8e4 times the tolerance. ``-rP`` prints the measured figures.
    """
    from beadcol.harness.engines import load_scene
    from beadcol.harness.engines.tolerance import ROUNDOFF_SAFETY, per_sample, roundoff
    from beadcol.harness.shipped import shipped_path

    stiff = shipped_path("scene", "stiff_column")
    sc = load_scene(stiff, FLIGHT, "stiff_column")
    native, z_native = run_engine("native", sc, tmp_path)
    code, z_code = run_engine("lammps", sc, tmp_path)
    assert native["separated"] is True
    assert code["separated"] is True
    rtol, _, what = roundoff(native, code)
    assert "sqrt(steps)" in what
    diff = abs(native["reciprocal_response"] / code["reciprocal_response"] - 1)
    bound = ROUNDOFF_SAFETY * max(per_sample(native), per_sample(code))
    dz = np.abs(np.asarray(z_native) - np.asarray(z_code)) / sc.drive.amplitude
    periods = native["transient_periods"] + native["periods"]  # the run as the rows ran it
    first = dz[: int(len(dz) // periods)]  # the first period
    damped = load_scene(stiff, [*FLIGHT, f"column.b={1.01 * 0.03!r}"], "stiff_column")
    changed, _ = run_engine("native", damped, tmp_path)
    moved = abs(changed["reciprocal_response"] / code["reciprocal_response"] - 1)
    print(f"R^-1 {diff:.2g} apart, {diff / bound:.3g} x the bound tolerance {bound:.2g}, "
          f"{diff / rtol:.2g} x the flight's {rtol:.2g}; z {first.max():.2g} A0 apart in the "
          f"first period, {dz.max():.2g} A0 at most; b x 1.01: {moved:.2g}")  # fmt: skip
    assert diff <= rtol, (diff, rtol)
    assert diff > 3 * bound  # the bound column's tolerance would fail it
    assert dz.max() > 10 * first.max()  # the gap grows in flight
    assert moved > 10 * rtol
