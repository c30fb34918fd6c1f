"""The ``seeing-eye`` command.

Each subcommand lives in its own module, which provides ``add_parser(subparsers)`` (declaring its
arguments, with ``set_defaults(func=run)``) and ``run(args) -> int``. A user mistake ends in a
one-line ``seeing-eye <command>: error: ...`` on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from golden.io import InputError

__all__ = ["COMMANDS", "add_design_command", "main"]

#: Subcommand modules, in the order ``seeing-eye --help`` lists them.
COMMANDS = [
    "golden.match_cmd",
    "sim.sim_cmd",
    "golden.warn_cmd",
    "sim.verilog_cmd",
    "sim.ise_cmd",
    "sim.synth_cmd",
]


def add_design_command(sub, name: str, help: str, run, out: str):
    """A subcommand that elaborates the design of one matcher mode into an output folder (``verilog``,
    ``ise``, ``synth``): its parser, with ``--mode`` and ``--out``."""
    s = sub.add_parser(name, help=help)
    s.add_argument("--mode", default="paper", help="matcher mode (seeing-eye match --list-modes)")
    s.add_argument("--out", default=out, help=f"output folder (default {out})")
    s.set_defaults(func=run)
    return s


class Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="seeing-eye", description="Spline-GA stereo vision engine for Seeing Eye Glasses.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=Parser)
    for name in COMMANDS:
        importlib.import_module(name).add_parser(sub)
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except InputError as exc:
        print(f"seeing-eye {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"seeing-eye {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
