"""Running a campaign: the resumable results store, local or Dask executors, progress."""

from __future__ import annotations

import json
import multiprocessing
import platform
import sys
import time
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from importlib import metadata
from pathlib import Path

from beadcol import engines
from beadcol.campaigns.campaign import Campaign, CaseSpec
from beadcol.scene import SceneError
from beadcol.tables import atomic_write_text, write_table


class Store:
    """One JSON file per finished case in ``DIR/cases``, written atomically (rename).

    A case's file exists only once its result is complete, so a campaign killed at any
    moment leaves finished cases and nothing half-written; temporary files are ignored.
    """

    def __init__(self, root: str | Path):
        self.root = Path(root)
        self.cases = self.root / "cases"

    def load(self) -> dict[str, dict]:
        """Finished cases by key."""
        out = {}
        for path in sorted(self.cases.glob("*.json")):
            try:
                row = json.loads(path.read_text())
            except (OSError, json.JSONDecodeError):
                continue  # not a result (cannot happen with atomic writes; never trusted)
            if isinstance(row, dict) and "status" in row:
                out[path.stem] = row
        return out

    def put(self, key: str, row: dict) -> None:
        atomic_write_text(self.cases / f"{key}.json", json.dumps(row, default=_plain))

    def prepare(self, campaign: Campaign) -> None:
        """Record the campaign file and versions; refuse a folder of another campaign."""
        self.cases.mkdir(parents=True, exist_ok=True)
        recorded = self.root / "campaign.toml"
        if recorded.exists() and recorded.read_text() != campaign.text:
            raise SceneError(
                f"{self.root}: holds the results of another campaign (its campaign.toml "
                "differs); give another --out"
            )
        atomic_write_text(recorded, campaign.text)
        used = sorted({case.engine for case in campaign.cases})
        atomic_write_text(self.root / "versions.json", json.dumps(versions(used), indent=2) + "\n")


def _plain(x):
    return x.item() if hasattr(x, "item") else str(x)


def versions(used: list[str] = ()) -> dict:
    """Versions of everything a result depends on: Python, packages, the engines used."""
    out = {"python": platform.python_version()}
    for package in ("beadcol", "numpy", "numba", "scipy", "pandas"):
        try:
            out[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            out[package] = "not installed"
    for name in used:
        try:
            cls = engines.get(name)
            out[f"engine {cls.name}"] = cls.unavailable() and "unavailable" or cls.version()
        except Exception as err:  # noqa: BLE001 - recorded, not fatal
            out[f"engine {name}"] = f"unavailable: {err}"
    return out


def run_case(spec: CaseSpec, workdir: str) -> dict:
    """Run one case in a worker process; always returns a row."""
    from beadcol.campaigns.onset import onset_row

    scene = engines.scene_from_dict(spec.scene, spec.source)
    start = time.perf_counter()
    try:
        if spec.onset_tolerance is not None:
            row = onset_row(scene, spec.engine, spec.onset_tolerance, Path(workdir))
        else:
            row, _ = engines.run_engine(spec.engine, scene, Path(workdir))
    except Exception as err:  # noqa: BLE001 - a row, never a missing one
        row = engines.base_row(scene, spec.engine)
        row.update(status="failed", message=f"{type(err).__name__}: {err}",
                   wall_time_s=time.perf_counter() - start)  # fmt: skip
    row["case"], row["case_key"] = spec.label, spec.key
    return row


def make_executor(workers: int | None, scheduler: str | None) -> tuple[Executor, object]:
    """Local worker processes, or the executor of a Dask cluster at ``scheduler``.

    Returns (executor, client); client is None for local processes.
    """
    if scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise SceneError("--scheduler: dask.distributed is not installed") from None
        try:
            client = Client(scheduler, timeout=30)
        except OSError as err:
            raise SceneError(f"--scheduler: cannot reach {scheduler}: {err}") from None
        return client.get_executor(), client
    context = multiprocessing.get_context("spawn")  # no inherited MPI or numba state
    return ProcessPoolExecutor(max_workers=workers, mp_context=context), None


def sweep(campaign: Campaign, out: str | Path, workers: int | None = None,
          scheduler: str | None = None, retry_failed: bool = False,
          progress: bool = True) -> list[dict]:  # fmt: skip
    """Run the cases of a campaign that ``out`` does not hold yet; return all its rows."""
    store = Store(out)
    store.prepare(campaign)
    done = store.load()
    todo = [c for c in campaign.cases if c.key not in done
            or (retry_failed and done[c.key].get("status") != "ok")]  # fmt: skip
    todo = list({c.key: c for c in todo}.values())
    workdir = str(Path(out).resolve() / "runs")
    if todo:
        executor, client = make_executor(workers, scheduler)
        bar = _bar(len(todo), len(campaign.cases) - len(todo), progress)
        failed = 0
        try:
            futures = {executor.submit(run_case, spec, workdir): spec for spec in todo}
            for future in as_completed(futures):
                row = future.result()
                store.put(futures[future].key, row)
                done[futures[future].key] = row
                failed += row["status"] != "ok"
                bar.set_postfix(failed=failed, refresh=False)
                bar.update()
        finally:
            bar.close()
            if client is None:
                executor.shutdown(wait=True, cancel_futures=True)
            else:  # a Dask ClientExecutor: shutdown(wait=False) cancels what is pending
                executor.shutdown(wait=False)
                client.close()
    rows = [done[c.key] for c in {c.key: c for c in campaign.cases}.values()]
    write_table(Path(out) / "results.csv", engines.rows_frame(rows))
    return rows


def _bar(total: int, skipped: int, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, unit="case", disable=not enabled, file=sys.stderr,
                desc=f"cases ({skipped} already done)" if skipped else "cases")  # fmt: skip
