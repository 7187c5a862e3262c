"""Running a campaign: local worker processes or a Dask cluster, progress, resume.

Workers die with the process that started them (``PR_SET_PDEATHSIG`` on Linux) and ignore
Ctrl-C, which the main process handles; only the main process writes the results folder.
Every case carries the engines file of the main process (its path and text), so that
workers that did not inherit its environment (Dask's) know its engines; a lost Dask
scheduler stops the sweep with one line, the finished cases kept.
"""

from __future__ import annotations

import atexit
import contextlib
import ctypes
import hashlib
import logging
import multiprocessing
import os
import shutil
import signal
import sys
import tempfile
import time
from concurrent.futures import CancelledError, Executor, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

from beadcol.harness import engines
from beadcol.harness.campaigns.campaign import Campaign, CaseSpec
from beadcol.harness.campaigns.store import FolderLock, Store
from beadcol.harness.engines.external import ExternalCode
from beadcol.harness.engines.process import GRACE_S
from beadcol.harness.engines.registry import ENGINES_FILE
from beadcol.harness.output import atomic_write_text, probe_folder, write_table
from beadcol.harness.progress import bars_allowed
from beadcol.harness.reader import InputError

PR_SET_PDEATHSIG = 1
MAX_WORKER_DEATHS = 3  # executors started anew when a worker process dies, per sweep


class SweepStopped(RuntimeError):
    """The sweep could not go on (workers keep dying); the finished cases are stored."""


class SchedulerLost(SweepStopped):
    """The Dask scheduler went away mid-sweep; the finished cases are stored."""


def run_case(spec: CaseSpec, workdir: str, engines_file: tuple[str, str] | None = None) -> dict:
    """Run one case in a worker process; always return a row.

    engines_file: (path, text) of the main process's engines file, used in the worker
    (``use_engines_file``) before the engine is looked up.
    """
    from beadcol.harness.campaigns.onset import onset_row

    use_engines_file(engines_file)
    start = time.perf_counter()
    name = engines.get(spec.engine).name  # registers an engine given as "module:class"
    scene = engines.scene_from_dict(spec.scene, spec.source)
    try:
        if spec.onset_tolerance is not None:
            row = onset_row(scene, spec.engine, spec.onset_tolerance, Path(workdir))
        else:
            row, _ = engines.run_engine(spec.engine, scene, Path(workdir))
    except Exception as err:  # noqa: BLE001 - a row, never a missing one
        row = engines.base_row(scene, name)
        row.update(status="failed", message=f"{type(err).__name__}: {err}",
                   wall_time_s=time.perf_counter() - start)  # fmt: skip
    row["case"], row["case_key"] = spec.label, spec.key
    return row


def engines_file() -> tuple[str, str] | None:
    """Return (path, text) of this process's engines file (``BEADCOL_ENGINES``), or None."""
    path = os.environ.get(ENGINES_FILE, "")
    if not path:
        return None
    return path, Path(path).read_bytes().decode("utf-8")


_ENGINES_DIR: list[str] = []  # this process's private folder of shipped engines files


def use_engines_file(shipped: tuple[str, str] | None) -> None:
    """Make the main process's engines file this process's (``BEADCOL_ENGINES``).

    A worker that inherited it (local processes) keeps it; any other (a Dask worker, on
    this machine or not) gets its text written into a private temporary folder, under a
    name made of the text's digest (so that a long-lived worker never sees a stale file).
    """
    if shipped is None:
        return
    path, text = shipped
    if os.environ.get(ENGINES_FILE) == path:
        return
    if not _ENGINES_DIR:
        _ENGINES_DIR.append(tempfile.mkdtemp(prefix="beadcol-engines-"))
        atexit.register(shutil.rmtree, _ENGINES_DIR[0], True)
    name = hashlib.sha256(text.encode()).hexdigest()[:16]
    local = Path(_ENGINES_DIR[0]) / f"{Path(path).stem}-{name}.toml"
    if not local.exists():
        atomic_write_text(local, text)
    os.environ[ENGINES_FILE] = str(local)


def _worker_init(parent: int) -> None:
    """Make a worker die with its parent and leave Ctrl-C to the parent."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _terminated)
    if sys.platform.startswith("linux"):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)


def make_executor(workers: int | None, scheduler: str | None) -> tuple[Executor, object]:
    """Return local worker processes, or the executor of a Dask cluster, and its client.

    The client is None for local processes.
    """
    if scheduler:
        client = connect(scheduler)
        return client.get_executor(), client
    context = multiprocessing.get_context("spawn")  # no inherited MPI or numba state
    executor = ProcessPoolExecutor(max_workers=workers, mp_context=context,
                                   initializer=_worker_init, initargs=(os.getpid(),))  # fmt: skip
    return executor, None


def connect(scheduler: str):
    """Return a Dask client of the scheduler at that address (InputError if unreachable)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler: dask.distributed is not installed") from None
    try:
        return Client(scheduler, timeout=10)
    except (OSError, ValueError, TypeError) as err:
        raise InputError(f"--scheduler: cannot reach {scheduler}: {err}") from None


def check_workers(workers: int | None) -> None:
    """Refuse a worker count that is not a positive number."""
    if workers is not None and workers < 1:
        raise InputError(f"--workers: must be at least 1, got {workers}")


def sweep(campaign: Campaign, out: str | Path, workers: int | None = None,
          scheduler: str | None = None, retry_failed: bool = False,
          progress: bool = True, new_versions: bool = False) -> list[dict]:  # fmt: skip
    """Run the cases of a campaign that ``out`` does not hold yet; return all its rows."""
    check_workers(workers)
    if scheduler:
        connect(scheduler).close()  # an address that does not answer: refused before any work
    out = Path(out)
    store = Store(out)
    store.check(campaign)  # before anything is written, and again under the lock
    probe_folder(out, "--out")
    with FolderLock(out, f"beadcol sweep {campaign.name}"):
        store.prepare(campaign, new_versions)
        done = store.load(campaign.cases)
        todo = [c for c in campaign.cases if c.key not in done
                or (retry_failed and done[c.key]["status"] != "ok")]  # fmt: skip
        if todo:
            _run(slowest_first(todo), len(campaign.cases), store, done,
                 str(out.resolve() / "runs"), workers, scheduler, progress)  # fmt: skip
        rows = [done[c.key] for c in campaign.cases]
        write_table(out / "results.csv", engines.rows_frame(rows))
    return rows


def slowest_first(todo: list[CaseSpec]) -> list[CaseSpec]:
    """Return the cases of external codes first, then the others, each in campaign order.

    External codes take tens of us per step against ns natively: their rows start first and
    the workers end together.
    """
    return sorted(todo, key=lambda spec: not issubclass(engines.get(spec.engine), ExternalCode))


def _run(todo, total, store, done, workdir, workers, scheduler, progress) -> None:
    """Run the cases on fresh executors, a new one when a worker process dies (killed)."""
    failed, deaths = 0, 0
    shipped = engines_file()
    executor, client = make_executor(workers, scheduler)
    bar = _bar(len(todo), total - len(todo), progress)
    quiet = _quiet("distributed") if client is not None else contextlib.nullcontext()
    with quiet:  # a lost scheduler: our one line, not the client's traceback
        try:
            while todo:
                if executor is None:
                    executor, client = make_executor(workers, scheduler)
                try:
                    futures = {executor.submit(run_case, spec, workdir, shipped): spec
                               for spec in todo}  # fmt: skip
                    for future in as_completed(futures):
                        key = futures[future].key
                        row = done[key] = store.put(key, future.result())
                        failed += row["status"] != "ok"
                        bar.set_postfix(failed=failed, refresh=False)
                        bar.update()
                except CancelledError:
                    if client is None:
                        raise
                    _stop(executor, client)  # the scheduler is gone (nothing else cancels)
                    raise SchedulerLost(
                        f"the Dask scheduler at {scheduler} was lost; {len(done)} finished cases "
                        "are kept, rerun to resume"
                    ) from None
                except BrokenProcessPool as err:  # a worker was killed: its case was not stored
                    _stop(executor, client)
                    deaths += 1
                    if deaths > MAX_WORKER_DEATHS:
                        raise SweepStopped(
                            f"worker processes died {deaths} times ({err}); the finished cases "
                            "are kept: rerun to resume"
                        ) from None
                    todo = [spec for spec in todo if spec.key not in done]
                    executor = None
                    continue
                except BaseException:
                    _stop(executor, client)
                    raise
                _close(executor, client)
                todo = []
        finally:
            bar.close()


@contextlib.contextmanager
def _quiet(name: str):
    """Keep the records below CRITICAL of a logger and its children off standard error."""
    names = [name] + [n for n in logging.root.manager.loggerDict if n.startswith(f"{name}.")]
    loggers = [logging.getLogger(n) for n in names]
    levels = [logger.level for logger in loggers]
    for logger in loggers:
        logger.setLevel(logging.CRITICAL)
    try:
        yield
    finally:
        for logger, level in zip(loggers, levels, strict=True):
            logger.setLevel(level)


def _close(executor: Executor, client) -> None:
    if client is None:
        executor.shutdown(wait=True)
    else:
        executor.shutdown(wait=False)
        client.close()


# Stopping a sweep: a worker's seconds after SIGTERM to end its external code's process group
# (its own SIGTERM, then SIGKILL after GRACE_S) before it is killed itself.
STOP_GRACE_S = GRACE_S + 1.0


def _terminated(signum, frame) -> None:
    """In a worker: SIGTERM (the sweep stopping) unwinds the case, which ends its code's group."""
    raise KeyboardInterrupt


def _stop(executor: Executor, client) -> None:
    """Cancel what is pending and end local workers now (an error or Ctrl-C in the main)."""
    if client is not None:
        executor.shutdown(wait=False)
        client.close()
        return
    processes = list(getattr(executor, "_processes", {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for process in processes:  # SIGTERM first: a worker ends its external code's group
        process.terminate()
    deadline = time.monotonic() + STOP_GRACE_S
    for process in processes:
        process.join(max(0.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            process.kill()
    for process in processes:
        process.join(5)


def _bar(total: int, skipped: int, enabled: bool):
    from tqdm import tqdm

    desc = f"cases ({skipped} already done)" if skipped else "cases"
    disable = not (enabled and bars_allowed())
    return tqdm(total=total, unit="case", disable=disable, file=sys.stderr, desc=desc)
