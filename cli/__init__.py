"""The ``seeing-eye`` command: every subcommand's argument parsing, input checks and output staging.

Each subcommand module provides ``add_parser(subparsers)`` (declaring its arguments, with
``set_defaults(func=run)``) and ``run(args) -> int``; the work is in the libraries (:mod:`accuracy`,
:mod:`warner`, :mod:`sim`). A user mistake (:data:`cli.errors.USER_ERRORS`) ends in a one-line
``seeing-eye <command>: error: ...`` on stderr and exit status 2, never a traceback. Interrupts,
SIGTERM and a closed pipe end it quietly too (:mod:`cli.signals`).
"""

from __future__ import annotations

# first, before any other import: Ctrl-C during the (heavy) imports below ends quietly
from .signals import BROKEN_PIPE, INTERRUPTED, end_startup, guard_startup, silence_stdout, terminate_as_exit

_previous_sigint = guard_startup()

import argparse  # noqa: E402
import signal  # noqa: E402
import sys  # noqa: E402
from importlib import metadata  # noqa: E402

from . import config, design, match, rectify, sim, warn  # noqa: E402
from .common import tidy_path  # noqa: E402
from .errors import USER_ERRORS  # noqa: E402

end_startup(_previous_sigint)

__all__ = ["COMMANDS", "build_parser", "entry", "main"]

#: Subcommand modules, in the order ``seeing-eye --help`` lists them (design adds verilog, ise, synth).
COMMANDS = (match, sim, warn, rectify, config, design)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2 (no usage block)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="seeing-eye", description="Spline-GA stereo vision engine for Seeing Eye Glasses.")
    p.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return p


def _version() -> str:
    try:
        return metadata.version("seeing-eye")
    except metadata.PackageNotFoundError:  # run from a source tree that was never installed
        return "unknown"


def main(argv=None) -> int:
    command = "seeing-eye"
    try:
        with terminate_as_exit():
            parser = build_parser()
            args, extra = parser.parse_known_args(argv)
            command = f"seeing-eye {args.command}"
            if extra:  # named by the subcommand, like its other errors
                parser.exit(2, f"{command}: error: unrecognized arguments: {' '.join(extra)}\n")
            if isinstance(getattr(args, "out", None), str) and args.out:
                args.out = tidy_path(args.out)  # one slash in the summary's paths
            try:
                status = args.func(args)
            except USER_ERRORS as exc:
                print(f"{command}: error: {exc}", file=sys.stderr)
                status = 2
            sys.stdout.flush()  # a closed pipe shows here, not at the interpreter's exit
            return status
    except KeyboardInterrupt:
        print(f"{command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except BrokenPipeError:
        silence_stdout()
        return BROKEN_PIPE


def entry() -> int:
    """The ``seeing-eye`` console script: :func:`main`, then Ctrl-C is ignored for the rest of the exit.

    A SIGINT that arrives after the command has ended (its output written) would otherwise meet the
    interpreter's finalisation, which puts the default handler back: the process would die of the
    signal (status -2) instead of reporting the finished command's status."""
    status = INTERRUPTED
    try:
        status = main()
    except KeyboardInterrupt:  # in the instant after main returned: its work is done
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    return status


if __name__ == "__main__":
    sys.exit(entry())
