"""The report page ``DIR/index.html`` in a real browser: Debian's chromium through Playwright.

On a passing and a failing campaign the page must load with no console error and no page
error, fetch nothing but its own file, show every figure (naturalWidth > 0), carry the
summary's line verbatim in #verdict (PASS / FAIL), colour the failing pairs, and fit a
1280-pixel-wide window (no sideways scroll, no table wider than its box). Each test saves
a screenshot in its tmp_path and prints the path.

First the page alone (``write_page`` on summaries of the contract's shape and real PNGs),
then end to end: ``beadcol sweep`` and ``beadcol report`` on small real campaigns (the
failing one with the planted engines of tests/planted.py).

Without chromium or Playwright these tests are skipped; in CI (CI set) they fail.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from beadcol.harness.report.page import write_page
from beadcol.harness.shipped import shipped_path

CHROMIUM = shutil.which("chromium")
ARGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-sync",
        "--disable-background-networking", "--disable-component-update"]  # fmt: skip
WIDTH, HEIGHT = 1280, 900
REPO = Path(__file__).resolve().parents[2]
TESTS = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.code("chromium")


@pytest.fixture(scope="module")
def browser():
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield chromium
        chromium.close()


def check_page(browser, html: Path, line: str, shot: Path) -> dict:
    """Open the page at 1280x900, check it and save a screenshot; return what it shows."""
    page = browser.new_page(viewport={"width": WIDTH, "height": HEIGHT})
    errors, requests = [], []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda err: errors.append(str(err)))
    page.on("request", lambda r: requests.append(r.url))
    page.goto(html.as_uri(), wait_until="load")
    images = page.evaluate(
        "() => Array.from(document.images, i => ({alt: i.alt, complete: i.complete,"
        " width: i.naturalWidth, shown: i.getBoundingClientRect().right}))"
    )
    shown = page.evaluate(
        "() => ({verdict: document.getElementById('verdict').textContent,"
        " banner: document.getElementById('verdict').parentElement.className,"
        " scroll: document.documentElement.scrollWidth,"
        " wide: Array.from(document.querySelectorAll('.wrap'))"
        "   .filter(w => w.scrollWidth > w.clientWidth).length,"
        " failing: document.querySelectorAll('td.fail').length,"
        " passing: document.querySelectorAll('td.pass').length,"
        " informing: document.querySelectorAll('td.info').length,"
        " text: document.body.innerText})"
    )
    page.screenshot(path=str(shot), full_page=True)
    print(f"screenshot: {shot}")
    page.close()
    assert errors == [], errors
    assert [u for u in requests if not u.startswith(("file:", "data:"))] == []
    assert images, "no figure on the page"
    for image in images:
        assert image["complete"], f"figure not loaded: {image['alt']}"
        assert image["width"] > 0, f"figure not loaded: {image['alt']}"
        assert image["alt"]
        assert image["shown"] <= WIDTH
    assert shown["verdict"] == line
    assert shown["scroll"] <= WIDTH, f"the page is {shown['scroll']} px wide"
    assert shown["wide"] == 0, "a table is wider than the window"
    shown["images"] = images
    return shown


def assert_self_contained(html: Path) -> None:
    text = html.read_text()
    assert "<script" not in text
    assert re.findall(r"(?:src|href)=\"(?!data:)", text) == []
    assert "http://" not in text
    assert "https://" not in text


# --- the page alone: write_page on summaries of the contract's shape ----------------------


def figures(folder: Path) -> list[Path]:
    """Three real PNGs, one wider than the window."""
    from matplotlib.figure import Figure

    out = []
    for name, size in (("response", (16, 5)), ("phase", (8, 4)), ("agreement", (9, 5))):
        fig = Figure(figsize=size, dpi=100)
        ax = fig.add_subplot()
        ax.plot([0.5, 1.0, 2.0], [1.0, 0.4, 0.9], "o-", label="native")
        ax.set_xlabel("Omega")
        ax.legend()
        fig.savefig(folder / f"{name}.png")
        out.append(folder / f"{name}.png")
    return out


LONG_CASE = "drive.Omega=1.0 column.b=0.05 column.n_beads=100 " + "x" * 120


def worst(case="drive.Omega=1.0", scaled=0.3, phase=0.1) -> dict:
    return {"case": case, "Omega": 1.0, "scaled_error": scaled, "phase_scaled_error": phase,
            "relative_difference": 1e-10, "phase_difference_rad": 1e-10, "tolerance_rtol": 1e-9,
            "tolerance_atol": 1e-12, "phase_tolerance_rad": 1e-9}  # fmt: skip


def pair(a, b, relation, gates, compared=2, failed=0, **kw) -> dict:
    return {"engine_a": a, "engine_b": b, "relation": relation, "gates": gates,
            "cases": compared, "compared": compared, "passed": compared - failed,
            "failed": failed, "gating_failed": failed if gates else 0, "not_compared": 0,
            "worst": worst(**kw)}  # fmt: skip


def summary(folder: Path, verdict: str, line: str, pairs: list, failures: list) -> dict:
    gating = sum(p["compared"] for p in pairs if p["gates"])
    return {
        "schema": "beadcol-summary/1", "kind": "report", "verdict": verdict, "line": line,
        "campaign": "page-test & <co>", "folder": str(folder),
        "counts": {"comparisons": sum(p["compared"] for p in pairs), "gating": gating,
                   "gating_failed": len(failures)},
        "classes": {}, "pairs": pairs, "failures": failures,
        "versions": {"python": "3.11.2", "beadcol": "0.2.0", "engine native": "0.2.0",
                     "engine lammps": "unavailable: " + "no-lmp-" * 40},
    }  # fmt: skip


def agreement(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=["case", "Omega", "engine_a", "engine_b", "relation",
                                       "scaled_error", "phase_scaled_error", "passed", "gates",
                                       "gate_reason"])  # fmt: skip


INFORMATIVE = ["drive.Omega=2.0", 2.0, "native", "bessel", "continuum", 40.0, 2.0, False, False,
               "informs: separated"]  # fmt: skip


def test_page_of_a_passing_campaign(tmp_path, browser):
    pairs = [pair("native", "native-predictor", "round-off", True),
             pair("native", "bessel", "continuum", False, scaled=40.0, phase=2.0)]  # fmt: skip
    line = "PASS: 2 of 2 gating comparisons within tolerance"
    table = agreement([INFORMATIVE])
    html = write_page(tmp_path, summary(tmp_path, "pass", line, pairs, []), table,
                      figures(tmp_path))  # fmt: skip
    assert html == tmp_path / "index.html"
    assert_self_contained(html)
    shown = check_page(browser, html, line, tmp_path / "passing.png")
    assert shown["verdict"].startswith("PASS")
    assert "pass" in shown["banner"].split()
    assert (shown["failing"], shown["passing"], shown["informing"]) == (0, 1, 1)
    assert len(shown["images"]) == 3
    assert "No gating comparison failed." in shown["text"]
    assert "informs: separated" in shown["text"]
    assert "page-test & <co>" in shown["text"]  # escaped, shown as written


def test_page_of_a_failing_campaign(tmp_path, browser):
    pairs = [pair("native", "planted-modulus", "round-off", True, failed=2, scaled=1e3),
             pair("native", "native-predictor", "round-off", True),
             pair("native-predictor", "planted-modulus", "round-off", True, failed=2, scaled=1e3),
             pair("native", "bessel", "continuum", False, scaled=40.0, phase=2.0)]  # fmt: skip
    failures = [worst(case, scaled=1e3) | {"engine_a": "native", "engine_b": "planted-modulus",
                                           "relation": "round-off"}
                for case in ("drive.Omega=0.5", LONG_CASE)]  # fmt: skip
    line = "FAIL: 2 of 8 gating comparisons out of tolerance (native vs planted-modulus)"
    html = write_page(tmp_path, summary(tmp_path, "fail", line, pairs, failures),
                      agreement([INFORMATIVE, INFORMATIVE]), figures(tmp_path))  # fmt: skip
    assert_self_contained(html)
    shown = check_page(browser, html, line, tmp_path / "failing.png")
    assert shown["verdict"].startswith("FAIL")
    assert "fail" in shown["banner"].split()
    assert (shown["failing"], shown["passing"], shown["informing"]) == (2, 1, 1)
    assert LONG_CASE in shown["text"].replace("\n", "")
    assert "rad" in shown["text"]


# --- end to end: beadcol sweep, beadcol report, the page ----------------------------------
# beadcol report writes DIR/summary.json and DIR/index.html (write_page).


def campaign_file(path: Path, name: str, engines: list[str]) -> Path:
    path.write_text(
        f'[campaign]\nname = "{name}"\nscene = "{shipped_path("scene", "paper")}"\n'
        f"engines = {json.dumps(engines)}\n\n[set]\n"
        '"column.n_beads" = 10\n"run.transient_periods" = 5\n"run.periods" = 5\n\n'
        '[[axis]]\nkey = "drive.Omega"\nvalues = [0.5, 1.0]\n'
    )
    return path


def beadcol(*args) -> subprocess.CompletedProcess:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(TESTS), env.get("PYTHONPATH")]))
    return subprocess.run([sys.executable, "-m", "beadcol", *map(str, args)], cwd=REPO,
                          env=env, capture_output=True, text=True, timeout=600)  # fmt: skip


def report_page(browser, out: Path, code: int, shot: Path) -> tuple[dict, dict]:
    done = beadcol("report", out)
    assert done.returncode == code, done.stderr
    result = json.loads((out / "summary.json").read_text())
    html = out / "index.html"
    assert_self_contained(html)
    return result, check_page(browser, html, result["line"], shot)


def test_end_to_end_passing_campaign(tmp_path, browser):
    campaign = campaign_file(tmp_path / "twins.toml", "twins", ["native", "native-predictor"])
    out = tmp_path / "out"
    done = beadcol("sweep", campaign, "--out", out)
    assert done.returncode == 0, done.stderr
    result, shown = report_page(browser, out, 0, tmp_path / "e2e_passing.png")
    assert result["verdict"] == "pass"
    assert shown["verdict"].startswith("PASS")
    assert shown["failing"] == 0
    assert shown["passing"] >= 1


def test_end_to_end_failing_campaign(tmp_path, browser, monkeypatch):
    import planted

    from beadcol.harness.campaigns.campaign import load_campaign
    from beadcol.harness.campaigns.sweep import sweep
    from beadcol.harness.engines import registry

    registry.register(planted.ScaledModulus)
    registry.register(planted.ShiftedPhase)
    path = os.pathsep.join(filter(None, [str(TESTS), os.environ.get("PYTHONPATH")]))
    monkeypatch.setenv("PYTHONPATH", path)  # the workers import planted:ScaledModulus
    names = ["native", planted.ScaledModulus.name, planted.ShiftedPhase.name]
    campaign = load_campaign(campaign_file(tmp_path / "planted.toml", "planted", names))
    out = tmp_path / "out"
    sweep(campaign, out, workers=1, scheduler=None, progress=False)
    result, shown = report_page(browser, out, 1, tmp_path / "e2e_failing.png")
    assert result["verdict"] == "fail"
    assert shown["verdict"].startswith("FAIL")
    assert shown["failing"] >= 2
    assert result["failures"]
