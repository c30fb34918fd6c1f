"""``seeing-eye match LEFT RIGHT [--gt FILE] [--mode M] [--seed N] [--lines A:B:C] [--out DIR]``."""

from __future__ import annotations

import json

from .config import MODES
from .io import InputError

__all__ = ["add_parser", "run"]


def add_parser(sub):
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
    m.set_defaults(func=run)


def run(args) -> int:
    from .pipeline import run_match

    if args.list_modes:
        print("\n".join(MODES))
        return 0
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
