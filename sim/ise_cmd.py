"""``seeing-eye ise [--mode M] [--out DIR]``: the ISE build plan of the board for the XC4VFX60."""

from __future__ import annotations

import sys

from golden.pipeline import output_folder, parse_mode

from .cli import add_design_command
from .flow import ISE_NAME, FlowError, write_ise_plan

__all__ = ["add_parser", "run"]


def add_parser(sub):
    add_design_command(sub, "ise", "write the ISE build plan (Verilog, .xst, .prj, .ucf, build script) "
                       "of the board for the XC4VFX60; pins are named placeholders", run, "build/ise")


def run(args) -> int:
    cfg = parse_mode(args.mode)
    try:
        with output_folder(args.out) as stage:
            plan = write_ise_plan(cfg, stage)
    except FlowError as exc:
        print(f"seeing-eye ise: error: {exc}", file=sys.stderr)
        return 1
    print(f"seeing-eye ise: mode {cfg.mode}, part {plan['part']}, {plan['pins']} of {plan['package_io']} "
          f"user I/Os (placeholders TBD_..., see pins.csv), clock {plan['clock_mhz']:g} MHz")
    print(f"  wrote {args.out}/: {', '.join(plan['files'])}")
    print(f"  with ISE on PATH: cd {args.out} && sh build_{ISE_NAME}.sh "
          "(after replacing the placeholder pins)")
    return 0
