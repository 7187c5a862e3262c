"""The report page: ``DIR/index.html``, one self-contained file (figures embedded, no script).

Verdict at the top, the matrix of engine pairs (worst scaled error, coloured pass/fail,
informative pairs greyed), the figures, the gating failures, the informative comparisons that
failed, the campaign and the versions. Nothing is fetched: no URL but ``data:`` ones.
"""

from __future__ import annotations

import base64
import json
import math
from html import escape
from pathlib import Path

import pandas as pd

from beadcol.harness.output import atomic_write_text

__all__ = ["write_page"]

MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg"}
CAPTIONS = {  # by file stem; other figures are captioned by their name
    "response": "|R^-1| against Omega: each engine's points on the references",
    "phase": "Phase of R^-1 (rad) against Omega: each engine's points on the references",
    "agreement": "Each code against its own twin: relative differences over Omega, "
    "tolerances drawn",
    "matrix": "Worst scaled error of each pair of engines (<= 1 passes)",
    "onset": "Onset: critical Gamma against |R^-1| and the discrete linear prediction",
}
MAX_ROWS = 500  # failures listed; the rest are in agreement.csv
FAILURE_COLUMNS = [  # key, header, unit
    ("case", "case", ""), ("Omega", "Omega", ""), ("engines", "engines", ""),
    ("relation", "relation", ""), ("relative_difference", "relative difference", ""),
    ("phase_difference_rad", "phase difference", "rad"), ("tolerance_rtol", "rtol", ""),
    ("tolerance_atol", "atol", ""), ("phase_tolerance_rad", "phase tolerance", "rad"),
    ("scaled_error", "scaled error", ""), ("phase_scaled_error", "phase scaled error", ""),
]  # fmt: skip
CSS = """
*{box-sizing:border-box}
body{font:15px/1.45 system-ui,sans-serif;color:#222;margin:0 auto;padding:1rem 1.5rem;
max-width:75rem}
h1{font-size:1.4rem;margin:.2rem 0}h2{font-size:1.15rem;margin:1.6rem 0 .5rem;
border-bottom:1px solid #ccc}
.banner{padding:.8rem 1rem;border-radius:6px;font-size:1.2rem;font-weight:600;margin:0 0 1rem}
.banner p{margin:0}.banner.pass{background:#1e7b34;color:#fff}
.banner.fail{background:#b3261e;color:#fff}
.wrap{overflow-x:auto;max-width:100%}
table{border-collapse:collapse;width:100%;table-layout:fixed;font-size:.9rem}
th,td{border:1px solid #ccc;padding:.3rem .45rem;text-align:left;vertical-align:top;
overflow-wrap:anywhere;word-break:break-word}
th{background:#f2f2f2;font-size:.85rem;overflow-wrap:break-word;word-break:normal}td.num{text-align:right;font-variant-numeric:tabular-nums}
td.pass{background:#d4edda;color:#14532d}td.fail{background:#f8d7da;color:#7f1d1d}
td.info{background:#eceff1;color:#555}td.none{color:#999}.n{white-space:nowrap}
td small{display:block;font-size:.78rem}
figure{margin:1rem 0;padding:.5rem;border:1px solid #ddd;border-radius:4px}
figure img{display:block;max-width:100%;height:auto;margin:0 auto}
figcaption{font-size:.9rem;color:#444;margin-top:.4rem}
.muted{color:#666}dl{display:grid;grid-template-columns:max-content 1fr;gap:.2rem 1rem}
dt{font-weight:600}dd{margin:0;overflow-wrap:anywhere}
"""


def _number(x, unit: str = "") -> str:
    """Three significant digits and the unit; a missing or non-numeric value as a dash."""
    try:
        value = float(x)
    except (TypeError, ValueError):
        return escape(str(x)) if x not in (None, "") else "&ndash;"
    if math.isnan(value):
        return "&ndash;"
    return f'<span class="n">{value:.3g}</span>' + (f" {escape(unit)}" if unit else "")


def _worst(pair: dict) -> float:
    """max(scaled_error, phase_scaled_error) of the pair's worst comparison (NaN if none)."""
    worst = pair.get("worst") or {}
    values = []
    for key in ("scaled_error", "phase_scaled_error"):
        try:
            values.append(float(worst.get(key)))
        except (TypeError, ValueError):
            continue
    values = [v for v in values if not math.isnan(v)]
    return max(values) if values else math.nan


def _table(headers: list[str], rows: list[str], widths: list[str] | None = None) -> str:
    """Return a table in a wrapper that scrolls sideways rather than widening the page."""
    cols = "".join(f'<col style="width:{w}">' for w in widths) if widths else ""
    head = "".join(f"<th>{h}</th>" for h in headers)
    body = "\n".join(rows)
    return (f'<div class="wrap"><table><colgroup>{cols}</colgroup><thead><tr>{head}</tr>'
            f"</thead><tbody>\n{body}\n</tbody></table></div>")  # fmt: skip


def _matrix(pairs: list[dict]) -> str:
    """Rows engine_a, columns engine_b; each cell the pair's worst scaled error."""
    if not pairs:
        return '<p class="muted">No pair of engines was compared.</p>'
    rows_of = list(dict.fromkeys(str(p.get("engine_a")) for p in pairs))
    cols_of = list(dict.fromkeys(str(p.get("engine_b")) for p in pairs))
    cell = {(str(p.get("engine_a")), str(p.get("engine_b"))): p for p in pairs}
    rows = []
    for a in rows_of:
        tds = [f"<th>{escape(a)}</th>"]
        for b in cols_of:
            pair = cell.get((a, b))
            if pair is None:
                tds.append('<td class="none">&ndash;</td>')
                continue
            relation = escape(str(pair.get("relation", "")))
            worst = _worst(pair)
            counts = f"{pair.get('passed', 0)} of {pair.get('compared', 0)} within tolerance"
            if pair.get("gating_failed", 0) or (pair.get("gates") and worst > 1):
                kind, word = "fail", "FAIL"
            elif pair.get("gates"):
                kind, word = "pass", "pass"
            else:
                kind, word = "info", "informs only"
            title = escape(f"{a} vs {b}: {pair.get('relation', '')}, {counts}")
            value = _number(worst) if not math.isnan(worst) else "not compared"
            tds.append(f'<td class="{kind}" title="{title}"><b>{value}</b> <small>{word}'
                       f"</small><small>{relation}; {escape(counts)}</small></td>")  # fmt: skip
        rows.append("<tr>" + "".join(tds) + "</tr>")
    headers = ["engine_a \\ engine_b"] + [escape(b) for b in cols_of]
    return _table(headers, rows)


def _failures(failures: list[dict]) -> str:
    """Return the gating comparisons that failed, one row each (the first MAX_ROWS)."""
    if not failures:
        return '<p class="muted">No gating comparison failed.</p>'
    rows = []
    for row in failures[:MAX_ROWS]:
        engines = f"{row.get('engine_a', '')} vs {row.get('engine_b', '')}"
        cells = []
        for key, _, unit in FAILURE_COLUMNS:
            if key in ("case", "engines", "relation"):
                text = engines if key == "engines" else row.get(key, "")
                cells.append(f"<td>{escape(str(text))}</td>")
            else:
                cells.append(f'<td class="num">{_number(row.get(key), unit)}</td>')
        rows.append("<tr>" + "".join(cells) + "</tr>")
    more = len(failures) - MAX_ROWS
    note = f'<p class="muted">and {more} more: see agreement.csv</p>' if more > 0 else ""
    widths = ["13%", "7%", "13%", "8%", "8.5%", "9%", "7.5%", "7%", "9%", "9%", "9%"]
    return _table([escape(h) for _, h, _ in FAILURE_COLUMNS], rows, widths) + note


def _informative(agreement: pd.DataFrame) -> str:
    """Return the informative comparisons that failed, counted per pair and gate reason."""
    needed = {"gates", "passed", "engine_a", "engine_b"}
    if agreement is None or agreement.empty or not needed <= set(agreement.columns):
        return '<p class="muted">No informative comparison failed.</p>'
    gates = agreement["gates"].astype("boolean").fillna(True)
    passed = agreement["passed"].astype("boolean").fillna(False)
    failed = agreement[~gates & ~passed].copy()
    if failed.empty:
        return '<p class="muted">No informative comparison failed.</p>'
    for col in ("relation", "gate_reason"):
        failed[col] = failed[col].fillna("").astype(str) if col in failed else ""
    groups = failed.groupby(["engine_a", "engine_b", "relation", "gate_reason"], sort=False)
    rows = [
        f"<tr><td>{escape(f'{a} vs {b}')}</td><td>{escape(rel)}</td>"
        f'<td class="num">{len(group)}</td><td>{escape(reason)}</td></tr>'
        for (a, b, rel, reason), group in groups
    ]
    return _table(["engines", "relation", "failed", "why it only informs"], rows,
                  ["25%", "15%", "10%", "50%"])  # fmt: skip


def _figures(figures: list[Path]) -> str:
    """Each figure embedded as a data: URL in a <figure> with its caption."""
    parts = []
    for path in map(Path, figures):
        mime = MIME.get(path.suffix.lower())
        if mime is None or not path.is_file():
            continue
        data = base64.b64encode(path.read_bytes()).decode("ascii")
        caption = escape(CAPTIONS.get(path.stem, path.stem.replace("_", " ")))
        img = f'<img src="data:{mime};base64,{data}" alt="{caption}">'
        note = f"<figcaption>{caption} ({escape(path.name)})</figcaption>"
        parts.append(f"<figure>{img}{note}</figure>")
    return "\n".join(parts) or '<p class="muted">No figure.</p>'


def _versions(versions: dict) -> str:
    """Return the versions as a two-column table (nested values as compact JSON)."""
    if not versions:
        return '<p class="muted">No versions recorded (versions.json missing).</p>'
    rows = []
    for key, value in versions.items():
        text = value if isinstance(value, str) else json.dumps(value, default=str)
        rows.append(f"<tr><td>{escape(str(key))}</td><td>{escape(text)}</td></tr>")
    return _table(["what", "version"], rows, ["30%", "70%"])


def write_page(folder: Path, summary: dict, agreement: pd.DataFrame, figures: list[Path]) -> Path:
    """Write ``folder/index.html``, the campaign's report page; return its path.

    Parameters
    ----------
    folder : Path
        The campaign folder; the page is written there.
    summary : dict
        The contents of summary.json (schema ``beadcol-summary/1``).
    agreement : pandas.DataFrame
        The agreement table (columns of agreement.csv, with ``gates`` and ``gate_reason``).
    figures : list of Path
        The figures to embed, in order (PNG; other kinds but SVG and JPEG are left out).

    Returns
    -------
    Path
        The page written.
    """
    folder = Path(folder)
    verdict = "pass" if summary.get("verdict") == "pass" else "fail"
    name = summary.get("campaign") or "(unnamed)"
    counts = summary.get("counts", {})
    tally = ", ".join(f"{escape(str(k)).replace('_', ' ')} {escape(str(v))}"
                      for k, v in counts.items())  # fmt: skip
    html = f"""<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<link rel="icon" href="data:,">
<title>beadcol report: {escape(str(name))} ({verdict.upper()})</title>
<style>{CSS}</style></head><body>
<header class="banner {verdict}"><p id="verdict">{escape(str(summary.get("line", "")))}</p></header>
<h1>Campaign {escape(str(name))}</h1>
<dl><dt>folder</dt><dd>{escape(str(summary.get("folder", folder)))}</dd>
<dt>kind</dt><dd>{escape(str(summary.get("kind", "report")))}</dd>
<dt>counts</dt><dd>{tally or "&ndash;"}</dd></dl>
<h2>Engine pairs: worst scaled error (&le; 1 passes)</h2>
{_matrix(summary.get("pairs", []))}
<h2>Figures</h2>
{_figures(figures)}
<h2>Gating comparisons that failed</h2>
{_failures(summary.get("failures", []))}
<h2>Informative comparisons that failed</h2>
{_informative(agreement)}
<h2>Versions</h2>
{_versions(summary.get("versions") or {})}
</body></html>
"""
    path = folder / "index.html"
    atomic_write_text(path, html)
    return path
