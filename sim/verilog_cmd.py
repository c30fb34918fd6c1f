"""``seeing-eye verilog [--mode M] [--out DIR]``: every block and the top level as Verilog-2001."""

from __future__ import annotations

import sys

from golden.pipeline import output_folder, parse_mode

from .cli import add_design_command
from .flow import FlowError, stderr_progress, write_sources

__all__ = ["add_parser", "run"]


def add_parser(sub):
    add_design_command(sub, "verilog", "write the top level and every block as Verilog-2001 (for XST "
                       "and other tools), one file each, with a manifest", run, "build/verilog")


def run(args) -> int:
    cfg = parse_mode(args.mode)
    try:
        with output_folder(args.out) as stage:
            manifest = write_sources(cfg, stage, progress=stderr_progress("seeing-eye verilog"))
    except FlowError as exc:
        print(f"seeing-eye verilog: error: {exc}", file=sys.stderr)
        return 1
    print(f"seeing-eye verilog: mode {cfg.mode}, {len(manifest['files'])} files, top module "
          f"{manifest['top']}, board {manifest['board']}; wrote {args.out}/manifest.json")
    return 0
