"""The cross-code work-precision study (beadcol.harness.studies.workprecision) in quick mode.

Native, native-secant, native-ahead and LAMMPS (and LIGGGHTS and ESyS-Particle when
installed; all required in CI) on the study's two scenes (a wall and a driven bead) at
dt_auto and dt_auto / 2. What is asserted:

- the files and the CSV's columns, per scene; ESyS-Particle left out of the wall scene (no
  Hertzian wall) and run on the bead scene;
- the converged reference: Richardson's uncertainty below 1e-8 relative, and the limit of
  native-secant (another wall motion) equal to native's to 1e-9: one limit serves all;
- the error falls with dt at first order (1 +- 0.25): the damping force takes the
  half-step velocities, which lag by dt / 2; the same scene without damping is second
  order (2 +- 0.1), so the first order is the damping's;
- round-off twins (LAMMPS with native; LIGGGHTS with native-secant on the wall, with native on
  the bead; ESyS-Particle with native-ahead) agree to 1e-9 relative in R^-1 and 1e-9 A0 in
  the top bead's trajectory, and a 1 % change of the stiffness or
  of the damping coefficient of native fails that comparison by orders of magnitude;
- an unavailable engine (given as a class) and one that lacks the scene (registered by
  name) are left out with their reasons, and appear in no row.
"""

from __future__ import annotations

import math
import os
import shutil

import numpy as np
import pandas as pd
import pytest

from beadcol.harness.engines import Engine, get, register
from beadcol.harness.engines import registry as engine_registry
from beadcol.harness.engines.native import NativeEngine
from beadcol.harness.reader import InputError
from beadcol.harness.studies import STUDIES, files
from beadcol.harness.studies import workprecision as wp

CI = bool(os.environ.get("CI"))
TWINS = {("wall", "lammps"): "native", ("wall", "liggghts"): "native-secant",
         ("bead", "lammps"): "native", ("bead", "liggghts"): "native",
         ("bead", "esys"): "native-ahead"}  # fmt: skip
OWN = ["native", "native-secant", "native-ahead"]


def study() -> wp.Study:
    """The study of its shipped settings."""
    return wp.load_study(STUDIES["workprecision"].settings())


def wall() -> dict:
    """The study's wall scene (a scene dict)."""
    return study().scenes["wall"]


class AbsentCode(Engine):
    """An external code that is not installed here."""

    name = "absent-code"
    external = True
    scheme = "velocity-verlet-lammps"

    @classmethod
    def unavailable(cls) -> str:
        return "absent-code: command not found (the test's engine)"


class PickyNative(NativeEngine):
    """Native that cannot express a wall drive."""

    name = "picky-native"

    @classmethod
    def lacks(cls, scene) -> str:
        return "a wall drive (the test's engine)" if scene.drive.kind == "wall" else ""


def externals() -> list[str]:
    """The external engines of the test: LAMMPS (skip without it); LIGGGHTS, ESyS if here."""
    out = []
    why = get("lammps").unavailable()
    if why and not CI:
        pytest.skip(f"lammps: {why}")
    out.append("lammps")
    if shutil.which("liggghts") is not None or CI:
        out.append("liggghts")
    if shutil.which("esysparticle") is not None or CI:
        out.append("esys")
    return out


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    codes = externals()
    out = tmp_path_factory.mktemp("workprecision")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(engine_registry, "_registered", dict(engine_registry._registered))
        register(PickyNative)
        engines = [*OWN, *codes, AbsentCode, "picky-native"]
        done = STUDIES["workprecision"].run(out, quick=True, engines=engines, progress=False)
    frames = done.tables
    return out, frames, codes


def test_files_and_columns(quick):
    out, frames, codes = quick
    for name in ("", "_twins", "_orders", "_reference"):
        assert (out / f"workprecision{name}.csv").stat().st_size > 0, name
    for name in ("workprecision.png", "workprecision_summary.md"):
        assert (out / name).stat().st_size > 0, name
    every = pd.read_csv(out / "workprecision.csv")
    assert list(every.columns) == wp.CSV_COLUMNS
    assert list(dict.fromkeys(every.scene)) == ["wall", "bead"]
    assert (every.status == "ok").all(), every.message.tolist()
    for name, df in every.groupby("scene"):
        only = {"esys"} & set(codes) | {"picky-native"} if name == "bead" else set()
        assert set(df.engine) == {*OWN, *codes} - {"esys"} | only, name
        factors = study().factors["quick"]
        assert sorted(df.factor.unique()) == sorted(factors)
        for engine, group in df.groupby("engine"):  # the same dt and steps for every engine
            assert np.allclose(group.sort_values("factor").dt, df[df.engine == "native"]
                               .sort_values("factor").dt, rtol=0, atol=0), engine  # fmt: skip
        # dt = period / M with M even: whole steps per half period (LAMMPS' wiggle)
        scene = wp.scene_from_dict(study().scenes[name])
        per_half = scene.drive.period / 2 / df.dt
        assert np.allclose(per_half, np.round(per_half), rtol=0, atol=1e-9)
    for table in ("_twins", "_orders", "_reference"):
        assert list(pd.read_csv(out / f"workprecision{table}.csv").columns)[0] == "scene"
    text = (out / "workprecision_summary.md").read_text()
    assert "CPU:" in text
    assert "observed order" in text
    assert "Round-off twins: PASS:" in text
    assert "## Scene `wall`" in text
    assert "## Scene `bead`" in text


def test_reference(quick):
    _, frames, _ = quick
    frame, ref = frames["workprecision"], frames["workprecision_reference"]
    for scene in ("wall", "bead"):
        assert frame.attrs["uncertainty"][scene] / frame.attrs["reference"][scene] < 1e-8
        limits = ref[ref.scene == scene].groupby("engine")["limit"].first()
        for engine in ("native-secant", "native-ahead"):  # 3e-10 apart: a shared limit
            assert abs(limits[engine] / limits["native"] - 1) < 1e-9, (scene, engine)


def test_first_order_in_the_damping(quick):
    _, frames, codes = quick
    df = frames["workprecision"]
    for key, group in df.groupby(["scene", "engine"]):
        group = group.sort_values("dt")
        assert np.all(np.diff(group.relative_error) > 0), key  # the error falls with dt
    orders = frames["workprecision_orders"].set_index(["scene", "engine"])
    auto = df[df.factor == 1.0].set_index(["scene", "engine"]).relative_error
    for key in orders.index:
        assert abs(orders.order[key] - 1) < 0.25, (key, orders.order[key])
        # its own two steps extrapolate (first order) ten times closer to the reference
        assert abs(orders.limit_offset[key]) < 0.1 * auto[key]


def test_undamped_is_second_order():
    study = wp.load_study(STUDIES["workprecision"].settings())
    data = files.with_settings(study.scenes["wall"], {"contact.damping": "none"}, "test")
    del data["contact"]["restitution"]
    step, native = files.step_of(data), get("native")
    runs = [wp.one_run(native, files.with_run(data, step(f)), None, f)[0]
            for f in study.reference_factors]  # fmt: skip
    limit, spread = wp.richardson([r["dt"] for r in runs],
                                  [r["reciprocal_response"] for r in runs], [2, 4])  # fmt: skip
    assert spread / limit < 1e-10
    error = [abs(wp.one_run(native, files.with_run(data, step(f)), None, f)[0]
                 ["reciprocal_response"] / limit - 1) for f in (1.0, 0.5)]  # fmt: skip
    assert abs(math.log2(error[0] / error[1]) - 2) < 0.1


def test_twins_agree(quick):
    _, frames, codes = quick
    twins = frames["workprecision_twins"]
    assert set(twins.engine) == set(codes)
    expected = {key for key in TWINS if key[1] in codes}
    assert set(zip(twins.scene, twins.engine, strict=True)) == expected
    for (scene, engine), sub in twins.groupby(["scene", "engine"]):
        assert (sub.twin == TWINS[scene, engine]).all()
        assert (sub.relative_difference < 1e-9).all(), sub.relative_difference.tolist()
        assert (sub.trajectory_difference_A0 < 1e-9).all()
        assert sub.agree.all()


def restitution_for(beta: float) -> float:
    """Return e whose Hertz restitution damping beta(e) is beta (docs/scenes.md)."""
    return math.exp(-beta * math.pi / math.sqrt(5 - beta * beta))


@pytest.mark.parametrize("what", ["stiffness", "damping"])
def test_a_one_percent_change_fails_the_twins(quick, what):
    _, frames, _ = quick
    study = wp.load_study(STUDIES["workprecision"].settings())
    contact = study.scenes["wall"]["contact"]
    if what == "stiffness":
        change = {"contact.young": 1.01 * contact["young"]}
    else:
        e = contact["restitution"]
        beta = -math.sqrt(5) * math.log(e) / math.sqrt(math.log(e) ** 2 + math.pi**2)
        assert abs(restitution_for(beta) - e) < 1e-14
        change = {"contact.restitution": restitution_for(1.01 * beta)}
    data = files.with_settings(wall(), change, "test")
    dt = files.step_of(wall())(1.0)
    native = wp.one_run(get("native"), files.with_run(data, dt), None, 1.0, "wall")[0]
    lammps = frames["workprecision"].query("scene == 'wall' and engine == 'lammps' "
                                           "and factor == 1.0")  # fmt: skip
    rows = [native, lammps.iloc[0].to_dict() | {"amplitude": native["amplitude"]}]
    table = wp.twin_table(rows, {}, {"native": get("native"), "lammps": get("lammps")}, 1e-9)
    assert not table.agree.any()
    assert table.relative_difference.iloc[0] > 1e-6  # 1e3 x the tolerance


def test_left_out_with_the_reason(quick):
    _, frames, codes = quick
    frame = frames["workprecision"]
    left = frame.attrs["left_out"]
    absent = "unavailable: absent-code: command not found (the test's engine)"
    assert left["wall"]["absent-code"] == left["bead"]["absent-code"] == absent
    assert left["wall"]["picky-native"] == "lacks: a wall drive (the test's engine)"
    assert "picky-native" not in left["bead"]  # it runs the driven bead
    assert "picky-native" in set(frame[frame.scene == "bead"].engine)
    if "esys" in codes:
        assert left["wall"]["esys"].startswith("lacks: ESyS-Particle 2.3.5 has no Hertzian wall")
    summary = frame.attrs["summary"]
    assert "absent-code: unavailable: absent-code: command not found" in summary
    for scene, out in left.items():
        assert not set(out) & set(frame[frame.scene == scene].engine)


def test_richardson_recovers_a_known_limit():
    h = np.array([1e-3, 2e-3, 4e-3])
    limit, spread = wp.richardson(h, 0.5 + 3.0 * h - 40.0 * h**2, [1, 2])
    assert abs(limit - 0.5) < 1e-14
    assert spread > 1e-5  # without the h^2 term the limit is off


def test_unknown_engine_is_refused():
    with pytest.raises(InputError, match="engines: no engine 'no-such-engine'"):
        wp.left_out(["no-such-engine"], wall())
