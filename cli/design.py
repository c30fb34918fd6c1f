"""The design commands: ``seeing-eye verilog``, ``seeing-eye ise`` and ``seeing-eye synth``.

Each takes ``--mode M``, ``--config F`` and ``--set K=V`` (the configuration) and ``--out DIR``:

* ``verilog``: every block and the top level as Verilog-2001;
* ``ise``: the ISE build plan of the board for the XC4VFX60;
* ``synth [--top B] [--blocks all|none|B,...]``: Yosys resource and logic-depth estimates for the
  XC4VFX60, as report.json and report.md.

The toolflow itself is :mod:`sim.flow`; a failed check there (:class:`sim.flow.FlowError`) ends the
command with status 1.
"""

from __future__ import annotations

import sys

from sim.flow import (
    BLOCKS,
    BLOCKS_BY_NAME,
    ISE_NAME,
    FlowError,
    check_fits,
    synth_report,
    write_ise_plan,
    write_sources,
)

from .common import add_design_command, hardware_config, output_folder, stderr_progress
from .errors import UserError

__all__ = ["add_parser", "parse_blocks", "run_verilog", "run_ise", "run_synth"]


def add_parser(sub):
    add_design_command(sub, "verilog", "write the top level and every block as Verilog-2001 (for XST "
                       "and other tools), one file each, with a manifest", run_verilog, "build/verilog")
    add_design_command(sub, "ise", "write the ISE build plan (Verilog, .xst, .prj, .ucf, build script) "
                       "of the board for the XC4VFX60; pins are named placeholders", run_ise, "build/ise")
    s = add_design_command(sub, "synth", "Yosys synth_xilinx -family xc4v of the board and every block: "
                           "resources against the XC4VFX60 and logic depth", run_synth, "build/synth")
    s.add_argument("--top", default="board", help="the design report.json leads with (default board)")
    s.add_argument("--blocks", default="all", help="blocks synthesized besides the top: all (default), "
                   "none, or a comma-separated list")


def parse_blocks(text: str | None) -> list[str]:
    """``all`` (or None), ``none``, or a comma-separated list of block names."""
    if text is None or text == "all":
        return [b.name for b in BLOCKS]
    if text == "none":
        return []
    names = [n.strip() for n in text.split(",") if n.strip()]
    unknown = [n for n in names if n not in BLOCKS_BY_NAME]
    if unknown or not names:
        raise UserError(f"--blocks {text!r}: unknown block {unknown[0] if unknown else ''!r}; blocks are "
                        f"{', '.join(BLOCKS_BY_NAME)} (or all, none)")
    return list(dict.fromkeys(names))


def run_verilog(args) -> int:
    cfg = hardware_config(args)
    try:
        with output_folder(args.out) as stage:
            manifest = write_sources(cfg, stage, progress=stderr_progress("seeing-eye verilog"))
    except FlowError as exc:
        print(f"seeing-eye verilog: error: {exc}", file=sys.stderr)
        return 1
    print(f"seeing-eye verilog: mode {cfg.mode}, {len(manifest['files'])} files, top module "
          f"{manifest['top']}, board {manifest['board']}; wrote {args.out}/manifest.json")
    return 0


def run_ise(args) -> int:
    cfg = hardware_config(args)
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


def run_synth(args) -> int:
    cfg = hardware_config(args)
    if args.top not in BLOCKS_BY_NAME:
        raise UserError(f"--top {args.top!r}: choose one of {', '.join(b.name for b in BLOCKS)}")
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
          + ", ".join(f"{k} {rep[k]} ({'-' if pct[k] is None else f'{pct[k]:.2f}'} %)"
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
