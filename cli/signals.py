"""Signals and broken pipes: how ``seeing-eye`` ends when it is interrupted, terminated or cut off.

Nothing here imports more than ``os``, ``signal`` and ``sys``, so :mod:`cli` installs the start-up
guard before its heavy imports (OpenCV, scikit-image, Amaranth, cocotb: a second or two). The first
tenth of a second or so, Python's own start-up before any line of ours runs, is the interpreter's.

* **Ctrl-C during start-up** (:func:`guard_startup`): SIGINT raises ``SystemExit(130)`` after one line
  ``seeing-eye: interrupted`` on stderr, so the interrupted imports unwind without a traceback; the
  previous handler comes back with :func:`end_startup`.
* **Ctrl-C while a command runs**: Python's ``KeyboardInterrupt``; :func:`cli.main` prints
  ``seeing-eye <command>: interrupted`` and returns 130, and every staged output folder
  (:func:`cli.common.output_folder`) has been removed on the way out.
* **SIGTERM while a command runs** (:func:`terminate_as_exit`): raises ``SystemExit(143)`` in the main
  thread, so the same clean-ups run (no ``.seeing-eye-*`` staging folder is left in OUT) and the
  process ends with status 143 (128 + SIGTERM), as if killed by the signal.
* **A closed pipe** (``seeing-eye ... | head -1``, :func:`silence_stdout`): the command stops writing,
  prints nothing more and exits with status 141 (128 + SIGPIPE), what ``cat`` or ``yes`` give in a
  shell; a ``set -o pipefail`` script sees the cut-off as the other tools report it.
"""

from __future__ import annotations

import os
import signal
import sys
from contextlib import contextmanager

__all__ = ["INTERRUPTED", "TERMINATED", "BROKEN_PIPE", "guard_startup", "end_startup", "terminate_as_exit",
           "silence_stdout"]

#: Exit statuses: 128 + the signal's number, as a shell reports a process the signal ended.
INTERRUPTED = 128 + signal.SIGINT
TERMINATED = 128 + signal.SIGTERM
BROKEN_PIPE = 128 + signal.SIGPIPE


def _startup_interrupt(signum, frame):
    print("seeing-eye: interrupted", file=sys.stderr, flush=True)
    raise SystemExit(INTERRUPTED)


def guard_startup():
    """Make SIGINT end the process quietly (status 130) until :func:`end_startup`; returns the
    previous handler (None when not in the main thread, where handlers cannot be set)."""
    previous = signal.getsignal(signal.SIGINT)
    if previous is signal.default_int_handler:  # only replace Python's own (not a test runner's)
        try:
            signal.signal(signal.SIGINT, _startup_interrupt)
        except ValueError:  # not the main thread: handlers cannot be set there
            return None
    return previous


def end_startup(previous) -> None:
    """Put back the SIGINT handler that :func:`guard_startup` replaced."""
    if previous is not None and signal.getsignal(signal.SIGINT) is _startup_interrupt:
        signal.signal(signal.SIGINT, previous)


def _terminate(signum, frame):
    raise SystemExit(TERMINATED)


@contextmanager
def terminate_as_exit():
    """While inside, SIGTERM raises ``SystemExit(143)`` so ``finally`` clauses and context managers
    clean up; the previous handler is restored afterwards. A no-op outside the main thread."""
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def silence_stdout() -> None:
    """After a broken pipe: point stdout at the null device, so the interpreter's final flush of the
    unwritten buffer does not fail again at exit."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError, AttributeError):
        pass

