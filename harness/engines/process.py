"""The one runner of external programs: bounded output, process groups, time limits.

Every program is started by one runner (``execute``; ``run_code`` for runs, ``ask`` for
probes): in a process group of its own, its output read as bytes and bounded (the first and
the last MiB kept, decoded with invalid UTF-8 replaced), the whole group ended (SIGTERM, then
SIGKILL after ``GRACE_S``) on its time limit, on Ctrl-C and when it leaves processes behind.
A probe ended by a signal or its time limit is asked once more and never cached
(``probe_cache``); a failed run's reason is the code's own last lines (``failure``).
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import os
import re
import select
import shlex
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

ERROR_MARK = r"ERROR|Error|error|Exception|Traceback"
HEAD_BYTES = TAIL_BYTES = 1 << 20  # what is kept of a code's output: its first and last MiB
GRACE_S = 5.0  # after SIGTERM, the seconds a code's process group has before SIGKILL
LINGER_S = 1.0  # after a code exits, the seconds its children may still hold its output open
PROBE_TIMEOUT_S = 60.0  # a probe (``-h``, ``--version``) longer than this is a transient failure
REASON_LINES = 3  # the code's last lines of output that a failed row's reason quotes
REASON_CHARS = 600  # at most this much of them (the end kept)
LAUNCHERS = ("mpirun", "mpiexec", "orterun", "srun", "aprun", "prun")  # ... then the program
PR_SET_PDEATHSIG = 1
_LIBC = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


@dataclass
class Ran:
    """One run of a command: how it ended and its output, bounded and decoded.

    ``returncode`` is the exit status, or -N when signal N ended it; ``timed_out`` says
    the time limit ended it (its process group killed); ``output`` is standard output and
    error as they came, decoded as UTF-8 with invalid bytes replaced: the first
    ``HEAD_BYTES`` and the last ``TAIL_BYTES``, with a line saying how many bytes between
    them were dropped (``dropped``); ``seconds`` how long it ran.
    """

    command: list[str]
    returncode: int
    output: str
    dropped: int = 0
    timed_out: bool = False
    seconds: float = 0.0

    @property
    def status(self) -> str:
        """How it ended, in words: ``exit status 3``, ``killed by signal 9 (SIGKILL)``."""
        if self.timed_out:
            return f"timed out after {self.seconds:.3g} s"
        if self.returncode < 0:
            try:
                name = f" ({signal.Signals(-self.returncode).name})"
            except ValueError:
                name = ""
            return f"killed by signal {-self.returncode}{name}"
        return f"exit status {self.returncode}"

    def last_lines(self, n: int = REASON_LINES) -> str:
        """Return its last n non-empty lines of output as one line of printable text."""
        return one_line(" / ".join(output_lines(self.output, n)))


def one_line(text: str, limit: int = REASON_CHARS) -> str:
    """Text as one line of printable characters, its end kept when longer than limit."""
    text = "".join(c if c.isprintable() else " " if c.isspace() else "\ufffd" for c in text)
    text = " ".join(text.split())
    return text if len(text) <= limit else "..." + text[-limit:]


def output_lines(text: str, last: int | None = None, marker: str = "") -> list[str]:
    """Return the non-empty lines of a code's output, each as one line of printable text.

    last: only the last ones; marker: only those matching it (a regular expression).
    """
    lines = [line for line in text.splitlines() if line.strip()]
    if marker:
        lines = [line for line in lines if re.search(marker, line)]
    return [one_line(line, 300) for line in (lines[-last:] if last else lines)]


def failure(done: Ran, marker: str = ERROR_MARK) -> str:
    """Return why a run failed, in one line ('' when it exited 0 with no error line).

    The code's last error line (a line matching marker), else how it ended (exit status, a
    signal, the time limit) and its last lines of output.
    """
    marked = output_lines(done.output, 1, marker)
    if marked:
        return marked[-1]
    if done.returncode != 0 or done.timed_out:
        return f"{done.status}: {done.last_lines() or 'no output'}"
    return ""


class _Capture:
    """A code's output as it comes: the first HEAD_BYTES and the last TAIL_BYTES kept.

    The head is streamed into the log file (if any) as it comes; the tail is written at the
    end, after a line counting the bytes dropped between them.
    """

    def __init__(self, log: Path | None):
        self.head, self.tail, self.dropped = bytearray(), bytearray(), 0
        self.file = open(log, "wb") if log is not None else None  # noqa: SIM115 - closed in finish

    def add(self, chunk: bytes) -> None:
        room = HEAD_BYTES - len(self.head)
        if room > 0:
            part, chunk = chunk[:room], chunk[room:]
            self.head += part
            if self.file is not None:
                self.file.write(part)
                self.file.flush()
        if chunk:
            self.tail += chunk
            if len(self.tail) > 2 * TAIL_BYTES:
                self._trim()

    def _trim(self) -> None:
        cut = len(self.tail) - TAIL_BYTES
        if cut > 0:
            self.dropped += cut
            del self.tail[:cut]

    def finish(self) -> str:
        """Close the log; return the output kept, decoded (invalid UTF-8 replaced)."""
        self._trim()
        marker = b""
        if self.dropped:
            marker = (f"\n[beadcol: {self.dropped} bytes of output dropped here; the first "
                      f"{HEAD_BYTES} and the last {TAIL_BYTES} are kept]\n").encode()  # fmt: skip
        if self.file is not None:
            try:
                self.file.write(marker + self.tail)
            finally:
                self.file.close()
                self.file = None
        return (bytes(self.head) + marker + bytes(self.tail)).decode("utf-8", "replace")

    def close(self) -> None:
        if self.file is not None:
            self.file.close()
            self.file = None


def _die_with_parent() -> None:  # in the child, before exec: SIGTERM when beadcol's thread dies
    if _LIBC is not None:
        _LIBC.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)


def _group_alive(pgid: int) -> bool:
    """Whether a process of the group still runs (zombies count as ended)."""
    proc = Path("/proc")
    if not proc.is_dir():  # no /proc: ask the kernel (zombies count as alive)
        try:
            os.killpg(pgid, 0)
        except ProcessLookupError:
            return False
        except PermissionError:
            return True
        return True
    for entry in proc.iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_bytes().rsplit(b")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if len(fields) > 2 and int(fields[2]) == pgid and fields[0] != b"Z":
            return True
    return False


def _signal_group(pgid: int, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)


def end_group(proc: subprocess.Popen) -> None:
    """End a command's process group: SIGTERM, then SIGKILL after GRACE_S; reap the command.

    Nothing is sent when no process of the group runs (a code that exited and left none).
    """
    pgid = proc.pid  # its own session: the group's id is the command's pid
    proc.poll()
    if proc.returncode is None or _group_alive(pgid):
        _signal_group(pgid, signal.SIGTERM)
        deadline = time.monotonic() + GRACE_S
        while time.monotonic() < deadline:
            proc.poll()
            if proc.returncode is not None and not _group_alive(pgid):
                break
            time.sleep(0.02)
        else:
            _signal_group(pgid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(timeout=GRACE_S)


def _readable(fd: int):
    """Return wait(seconds) -> whether fd has data or its end (``select.poll``: any fd number)."""
    poller = select.poll()
    poller.register(fd, select.POLLIN | select.POLLHUP | select.POLLERR)
    return lambda seconds: bool(poller.poll(max(seconds, 0.0) * 1000.0))


def _pump(proc: subprocess.Popen, capture: _Capture, deadline: float) -> bool:
    """Read the command's output until it ends; return whether the deadline passed first."""
    fd = proc.stdout.fileno()
    ready = _readable(fd)
    exited = None
    while True:
        now = time.monotonic()
        if now >= deadline:
            return True
        if exited is None and proc.poll() is not None:
            exited = now
        if exited is not None and now >= exited + LINGER_S:
            break  # it has ended; what holds its output open is left over: ended below
        wait = min(deadline, exited + LINGER_S if exited is not None else now + 0.25) - now
        if ready(wait):
            chunk = os.read(fd, 1 << 16)
            if not chunk:
                break
            capture.add(chunk)
    try:
        proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
    except subprocess.TimeoutExpired:
        return True
    return False


def _drain(proc: subprocess.Popen, capture: _Capture) -> None:
    """Read what the ended group left in the pipe (at most about a second)."""
    fd = proc.stdout.fileno()
    ready = _readable(fd)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        if not ready(0.05):
            return
        chunk = os.read(fd, 1 << 16)
        if not chunk:
            return
        capture.add(chunk)


def execute(command: Sequence[str], folder: Path | None = None,
            timeout_s: float = 60.0, log: Path | None = None,
            env: dict | None = None) -> Ran:  # fmt: skip
    """Run a command in folder, its output bounded (``Ran``) and streamed into ``log``.

    The command runs in a session (process group) of its own, standard input closed,
    standard error into standard output; it gets SIGTERM if the thread that started it
    dies (Linux). When it runs past ``timeout_s`` (s), on KeyboardInterrupt or any other
    exception here, and when it ends leaving processes behind, the whole group gets
    SIGTERM, then SIGKILL after ``GRACE_S``. RuntimeError: the command cannot be started.
    """
    command = [str(word) for word in command]
    start = time.monotonic()
    try:
        proc = subprocess.Popen(command, cwd=folder, env=env, stdin=subprocess.DEVNULL,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                start_new_session=True,
                                preexec_fn=_die_with_parent if _LIBC is not None else None)  # noqa: PLW1509 # fmt: skip
    except FileNotFoundError as err:
        if err.filename is not None and folder is not None and str(err.filename) == str(folder):
            raise RuntimeError(f"{folder}: no such folder") from None
        raise RuntimeError(f"{command[0]}: command not found") from None
    except (OSError, ValueError) as err:
        why = err.strerror if isinstance(err, OSError) and err.strerror else str(err)
        raise RuntimeError(f"{command[0]}: cannot run it: {why}") from None
    try:
        capture = _Capture(log)
    except BaseException:
        end_group(proc)
        proc.stdout.close()
        raise
    try:
        timed_out = _pump(proc, capture, start + timeout_s)
        seconds = time.monotonic() - start
        end_group(proc)
        _drain(proc, capture)
        output = capture.finish()
    except BaseException:  # Ctrl-C, a time limit of the caller's, a full disk: end it all
        end_group(proc)
        capture.close()
        raise
    finally:
        proc.stdout.close()
    returncode = proc.returncode if proc.returncode is not None else -signal.SIGKILL
    return Ran(command, returncode, output, capture.dropped, timed_out, seconds)


def run_code(command: Sequence[str], folder: Path, timeout_s: float, log: str,
             env: dict | None = None) -> Ran:  # fmt: skip
    """Run a code in folder, its output kept in ``folder/log`` (bounded, ``execute``).

    RuntimeError: the command cannot be started, or it ran past timeout_s (s), with its
    last lines; the caller judges the exit status (``failure``).
    """
    done = execute(command, folder, timeout_s, folder / log, env)
    if done.timed_out:
        last = done.last_lines(1)
        raise RuntimeError(f"{done.status}" + (f"; its last output: {last}" if last else ""))
    return done


class TransientProbe(RuntimeError):
    """A probe ended by a signal or its time limit twice: not the code's answer."""


def ask(command: Sequence[str], timeout_s: float | None = None) -> Ran:
    """Run a probe command (``-h``, ``--version``), once more if a signal or its limit ended it.

    timeout_s: the limit of each try (default ``PROBE_TIMEOUT_S``). RuntimeError: it cannot
    be started; TransientProbe: a signal or the limit ended it twice.
    """
    done = None
    for _ in range(2):
        done = execute(command, None, PROBE_TIMEOUT_S if timeout_s is None else timeout_s)
        if not (done.timed_out or done.returncode < 0):
            return done
    last = done.last_lines()
    raise TransientProbe(f"{shlex.join(done.command)}: {done.status}, twice"
                         + (f": {last}" if last else ""))  # fmt: skip


def ask_banner(
    command: Sequence[str], pattern: str, code: str, timeout_s: float | None = None
) -> tuple[Ran | None, re.Match | None, str]:
    """Ask a program for its banner (``ask``): (its run, the pattern's match, '') or why not.

    A signal or the time limit twice (TransientProbe) goes up, to be asked again later; a
    program that cannot start gives its reason; output without the banner is "not CODE",
    quoting the program's own last lines.
    """
    try:
        done = ask(command, timeout_s)
    except TransientProbe:
        raise
    except RuntimeError as err:
        return None, None, str(err)
    found = re.search(pattern, done.output)
    if found:
        return done, found, ""
    said = done.last_lines()
    return (
        done,
        None,
        (
            f"{shlex.join(command)}: not {code} (no {code} banner in its output; "
            f"{done.status}" + (f": {said})" if said else ", no output)")
        ),
    )


def probe_cache(probe):
    """Cache a probe's (version, why), except a transient failure's or an exception's.

    A ``TransientProbe`` (or any exception) gives ("", its reason) and is asked again next
    time; the wrapper has ``cache_clear()`` as ``functools.cache`` has.
    """
    results: dict = {}

    @functools.wraps(probe)
    def wrapper(*args):
        if args in results:
            return results[args]
        try:
            out = probe(*args)
        except TransientProbe as err:
            return "", str(err)
        except Exception as err:  # noqa: BLE001 - a probe that breaks: why, never a traceback
            return "", f"its probe failed: {type(err).__name__}: {one_line(str(err))}"
        results[args] = out
        return out

    wrapper.cache_clear = results.clear
    return wrapper


def resolve(command: Sequence[str]) -> list[str]:
    """Return the command with its program as an absolute path (``shutil.which``).

    After an MPI launcher (``mpirun``, ``mpiexec``, ``srun``...) the launched program's
    too: the first later word that is not an option and names an executable. A word that
    is not found stays as it is.
    """
    out = [str(word) for word in command]

    def which(word: str) -> str | None:
        found = shutil.which(word) if word and "\x00" not in word else None
        return os.path.abspath(found) if found else None

    if not out:
        return out
    out[0] = which(out[0]) or out[0]
    if Path(out[0]).name.split(".")[0] in LAUNCHERS:
        for i, word in enumerate(out[1:], 1):
            found = None if word.startswith("-") else which(word)
            if found:
                out[i] = found
                break
    return out
