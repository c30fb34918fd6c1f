"""The ``seeing-eye`` command: every subcommand's argument parsing, input checks and output staging.

Each subcommand module provides ``add_parser(subparsers)`` (declaring its arguments, with
``set_defaults(func=run)``) and ``run(args) -> int``; the work is in the libraries (:mod:`accuracy`,
:mod:`warner`, :mod:`sim`). A user mistake (:data:`cli.errors.USER_ERRORS`) ends in a one-line
``seeing-eye <command>: error: ...`` on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import sys

from . import config, design, match, rectify, sim, warn
from .errors import USER_ERRORS

__all__ = ["COMMANDS", "build_parser", "main"]

#: Subcommand modules, in the order ``seeing-eye --help`` lists them (design adds verilog, ise, synth).
COMMANDS = (match, sim, warn, rectify, config, design)


class Parser(argparse.ArgumentParser):
    """An argument parser whose errors are one line and exit status 2 (no usage block)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="seeing-eye", description="Spline-GA stereo vision engine for Seeing Eye Glasses.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for module in COMMANDS:
        module.add_parser(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except USER_ERRORS as exc:
        print(f"seeing-eye {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"seeing-eye {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
