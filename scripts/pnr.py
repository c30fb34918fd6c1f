"""``scripts/pnr.py [--mode M] [--set "k=v ..."] [--board B] [--block B] [--seed N] [--freq-mhz F]
[--pins FILE] [--synth-opts OPTS] [--out DIR]``: place and route on an ECP5 with the open toolchain
(:func:`sim.pnr.place_and_route`), the entry of ``make pnr``. Exit status 0 when every clock meets
``--freq-mhz`` after routing, 1 when one does not or a tool fails (one line on stderr; the report is
still written when routing finished), 2 on a user mistake."""

from __future__ import annotations

import argparse
import ast
import dataclasses
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from golden.config import (  # noqa: E402
    Config,  # noqa: E402
    ConfigError,
    preset,
)
from sim.flow import BLOCKS  # noqa: E402
from sim.pnr import BOARDS, InputError, PnrError, TimingError, place_and_route, read_pins  # noqa: E402

PROG = "seeing-eye pnr"


def parse_set(text: str | None) -> dict:
    """``"k=v k2=v2"`` (spaces or commas between) as configuration overrides; values are Python
    literals (``16``, ``0.5``, ``True``, ``(1, 2)``) or else strings (``match=sad``)."""
    out = {}
    for item in (text or "").replace(",", " ").split():
        key, eq, value = item.partition("=")
        if not eq or not key:
            raise InputError(f"--set {item!r}: expected key=value")
        try:
            out[key] = ast.literal_eval(value)
        except (ValueError, SyntaxError):
            out[key] = value
    return out


class Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{PROG}: error: {message}\n")


def _mode(mode, **overrides):
    """The preset of a mode; a bad mode or value is a user mistake."""
    try:
        return preset(mode, **overrides)
    except ConfigError as exc:
        raise InputError(str(exc)) from None


def main(argv=None) -> int:
    p = Parser(prog=PROG, description=__doc__.split("\n\n")[0])
    p.add_argument("--mode", default="segment", help="matcher mode (default segment)")
    p.add_argument("--set", default=None, help='configuration overrides, "k=v k2=v2"')
    p.add_argument("--board", default="ecp5-85f", choices=list(BOARDS), help="part (default ecp5-85f)")
    p.add_argument("--block", default="board", choices=[b.name for b in BLOCKS],
                   help="design to build (default board: the board wrapper)")
    p.add_argument("--seed", type=int, default=1, help="nextpnr seed (default 1)")
    p.add_argument("--freq-mhz", type=float, default=100.0, help="clock constraint (default 100)")
    p.add_argument("--pins", default=None, help="pin file: placeholder,ball[,io_type] per line (the "
                   "pins.csv of a build, filled in); default: every pin placed by nextpnr")
    p.add_argument("--synth-opts", default="", help="extra synth_ecp5 options, e.g. -nowidelut")
    p.add_argument("--out", default="build/pnr", help="build folder (default build/pnr)")
    args = p.parse_args(argv)

    def progress(message):
        print(f"{PROG}: {message}", file=sys.stderr, flush=True)

    try:
        overrides = parse_set(args.set)
        fields = [f.name for f in dataclasses.fields(Config)]
        unknown = [k for k in overrides if k not in fields]
        if unknown:
            raise InputError(f"--set {unknown[0]}: not a configuration field; fields are {', '.join(fields)}")
        try:
            cfg = _mode(args.mode, **overrides)
        except TypeError as exc:  # a value of the wrong type
            raise InputError(f"--set: {exc}") from None
        pins = read_pins(Path(args.pins)) if args.pins else None
        rep = place_and_route(cfg, board=args.board, out=Path(args.out), seed=args.seed,
                              freq_mhz=args.freq_mhz, progress=progress, block=args.block, pins=pins,
                              synth_opts=args.synth_opts)
    except InputError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except TimingError as exc:
        print(f"{PROG}: error: {exc} (report: {args.out}/report.json)", file=sys.stderr)
        return 1
    except PnrError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    u = rep["utilisation"]
    print(f"{PROG}: {rep['design']} (mode {rep['mode']}) on {rep['device']}-{rep['speed']}{rep['package']}: "
          + ", ".join(f"{k} {v['used']} ({v['percent']:.1f} %)" for k, v in u.items()
                      if v["percent"] is not None)
          + "; Fmax " + ", ".join(f"{v['achieved_mhz']:.1f} MHz" for v in rep["fmax"].values())
          + f" (constraint {rep['freq_mhz']:g} MHz)")
    print(f"  wrote {args.out}/report.json, {args.out}/{rep['bitstream']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
