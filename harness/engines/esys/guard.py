"""Run an ESyS script so that an error ends the job: ``esysparticle guard.py SCRIPT ARGS``.

An uncaught exception in an ESyS-Particle script (a syntax error too) leaves the master and
the worker waiting on each other, a process spinning at 100 % CPU until killed. Here the
script runs by ``runpy``; any exception but ``SystemExit`` prints its traceback and leaves at
once (``os._exit(3)``), and mpirun ends the job within about 2 s. A ``SystemExit`` before
``sim.exit()`` (the script's refusal, exit status 2) leaves the same way, with its status.
The standard library only (the system Python inside esysparticle).
"""

import os
import runpy
import sys
import traceback


def main():
    """Run sys.argv[1] as __main__ with the arguments after it."""
    script = sys.argv[1]
    sys.argv = sys.argv[1:]
    try:
        runpy.run_path(script, run_name="__main__")
    except SystemExit as done:
        code = done.code if isinstance(done.code, int) else (0 if done.code is None else 1)
        if code:
            sys.stderr.flush()
            sys.stdout.flush()
            os._exit(code)
        raise
    except BaseException:  # noqa: BLE001 - every error must end the MPI job
        traceback.print_exc()
        sys.stderr.flush()
        sys.stdout.flush()
        os._exit(3)


if __name__ == "__main__":
    main()
