"""``seeing-eye synth [--mode M] [--out DIR] [--top B] [--blocks all|none|B,...]``: Yosys resource and
logic-depth estimates for the XC4VFX60, as report.json and report.md."""

from __future__ import annotations

import sys

from golden.io import InputError
from golden.pipeline import output_folder, parse_mode

from .cli import add_design_command
from .flow import BLOCKS, FlowError, check_fits, parse_blocks, stderr_progress, synth_report

__all__ = ["add_parser", "run"]


def add_parser(sub):
    s = add_design_command(sub, "synth", "Yosys synth_xilinx -family xc4v of the board and every block: "
                           "resources against the XC4VFX60 and logic depth", run, "build/synth")
    s.add_argument("--top", default="board", help="the design report.json leads with (default board)")
    s.add_argument("--blocks", default="all", help="blocks synthesized besides the top: all (default), "
                   "none, or a comma-separated list")


def run(args) -> int:
    cfg = parse_mode(args.mode)
    if args.top not in {b.name for b in BLOCKS}:
        raise InputError(f"--top {args.top!r}: choose one of {', '.join(b.name for b in BLOCKS)}")
    blocks = parse_blocks(args.blocks)
    progress = stderr_progress("seeing-eye synth")
    progress(f"mode {cfg.mode}: {1 + len([b for b in blocks if b != args.top])} designs, the board and "
             "the top take a minute or two each")
    try:
        with output_folder(args.out) as stage:
            rep = synth_report(cfg, stage, top=args.top, blocks=blocks, progress=progress)
    except RuntimeError as exc:  # Yosys itself failed
        print(f"seeing-eye synth: error: {exc}", file=sys.stderr)
        return 1
    pct = rep["percent"]
    print(f"seeing-eye synth: {rep['design']} (mode {rep['mode']}) on the {rep['device'].upper()}: "
          + ", ".join(f"{k} {rep[k]} ({'-' if pct[k] is None else f'{pct[k]:.1f}'} %)"
                      for k in ("LUT4", "FF", "RAMB16", "DSP48", "MUXF"))
          + (f"; {rep['IO']} of {rep['capacity']['IO']} user I/Os" if "IO" in pct else "")
          + f"; logic levels {rep['logic_levels']} ({rep['lut_levels']} LUT, carry chain "
            f"{rep['carry_chain']})")
    print(f"  wrote {args.out}/report.json, report.md")
    try:
        check_fits(rep)
    except FlowError as exc:
        print(f"seeing-eye synth: error: {exc}", file=sys.stderr)
        return 1
    return 0
