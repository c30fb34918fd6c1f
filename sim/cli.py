"""The ``seeing-eye`` command.

Each subcommand parses its arguments here and calls a library function; a user mistake ends in a
one-line ``seeing-eye <command>: error: ...`` on stderr and exit status 2, never a traceback.
"""

from __future__ import annotations

import argparse
import json
import sys

from golden.config import MODES
from golden.io import InputError

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _match(args) -> int:
    from golden.pipeline import run_match

    if args.list_modes:
        print("\n".join(MODES))
        return 0
    if args.left is None and not args.demo and args.right is None:
        args.demo = True
    if args.demo and (args.left or args.right):
        raise InputError("--demo takes no LEFT/RIGHT images")
    rep = run_match(args.left, args.right, args.gt, args.mode, args.seed, args.lines, args.out,
                    compare=args.compare)
    summary = {k: rep[k] for k in ("mode", "seed", "time_s")}
    summary["lines"] = rep["lines"]["count"]
    if "metrics" in rep:
        summary.update({k: round(v, 2) for k, v in rep["metrics"].items()})
    print(json.dumps(summary))
    if args.compare:
        with open(f"{args.out}/compare.md") as f:
            print(f.read(), end="")
    print(f"wrote {args.out}/disparity.npy, disparity.png, report.json"
          + (", compare.md, compare.png" if args.compare else ""))
    return 0


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="seeing-eye", description="Spline-GA stereo vision engine for Seeing Eye Glasses.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    m = sub.add_parser("match", help="run the golden model on a rectified stereo pair")
    m.add_argument("left", nargs="?", help="left image (default: the demo pair)")
    m.add_argument("right", nargs="?", help="right image")
    m.add_argument("--gt", help="ground-truth disparity (.npy, .npz, .pfm, or image)")
    m.add_argument("--mode", default="paper", help="matcher mode (see --list-modes)")
    m.add_argument("--list-modes", action="store_true", help="print the modes, one per line")
    m.add_argument("--seed", type=int, default=0, help="frame seed of the random streams")
    m.add_argument("--lines", help="START:STOP:STEP of the scan lines to match")
    m.add_argument("--out", default="build/match", help="output folder")
    m.add_argument("--demo", action="store_true", help="the Middlebury motorcycle pair (default)")
    m.add_argument("--compare", action="store_true",
                   help="also run OpenCV StereoBM/SGBM and every mode; write compare.md/png")
    m.set_defaults(func=_match)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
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
