"""What a command prints on standard output, its failures' one line, and the exit statuses.

Exit 0 success; 1 a run failed or a check did not pass; 2 bad input (one line on standard
error naming the file and the key, nothing written); 130 interrupted (Ctrl-C).
"""

from __future__ import annotations

import os
import sys

EXIT_OK, EXIT_CHECK, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


def say(text: str) -> None:
    """Print a line on standard output; a closed pipe (``| head``) does not stop the work."""
    try:
        print(text, flush=True)  # the one print to standard output
    except BrokenPipeError:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())


def fail(message: str, code: int) -> int:
    """Print a failure's one line on standard error; return the exit status."""
    print(f"beadcol: {' '.join(message.split())}", file=sys.stderr)
    return code
