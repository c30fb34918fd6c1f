"""``seeing-eye match LEFT RIGHT [--gt FILE] [--mode M] [--config F] [--set K=V] [--calib F] [--resize WxH]
[--seed N] [--lines A:B:C] [--out DIR]``."""

from __future__ import annotations

import json

from accuracy.match import match_pair
from golden.config import MODES

from .common import (
    add_config_arguments,
    add_image_arguments,
    check_seed,
    config_from_args,
    load_inputs,
    output_folder,
    parse_lines,
    parse_size,
    progress_bar,
)
from .configuration import Resolved, resolve
from .errors import UserError
from .validate import check_truth_lines

__all__ = ["add_parser", "run", "run_match"]


def add_parser(sub):
    m = sub.add_parser("match", help="run the golden model on a rectified stereo pair")
    m.add_argument("left", nargs="?", help="left image (default: the demo pair)")
    m.add_argument("right", nargs="?", help="right image")
    m.add_argument("--gt", help="ground-truth disparity (.npy, .npz, .pfm, or image)")
    add_config_arguments(m)
    add_image_arguments(m)
    m.add_argument("--list-modes", action="store_true", help="print the modes, one per line")
    m.add_argument("--seed", type=int, default=0, help="frame seed of the random streams")
    m.add_argument("--lines", help="START:STOP:STEP of the scan lines to match")
    m.add_argument("--out", default="build/match", help="output folder")
    m.add_argument("--demo", action="store_true", help="the Middlebury motorcycle pair (default)")
    m.add_argument("--compare", action="store_true",
                   help="also run OpenCV StereoBM/SGBM and every mode; write compare.md/png")
    m.set_defaults(func=run)


def run_match(left=None, right=None, gt=None, mode="paper", seed=0, lines=None, out="build/match",
              compare=False, quiet=False, config: Resolved | None = None, resize=None, calib=None) -> dict:
    """Check the input, then run the golden model (and with ``compare`` the OpenCV anchors) into the
    output folder ``out``, which is left untouched when anything is refused. ``config`` (default the
    preset of ``mode``) is the resolved configuration; the size follows the images unless it sets it."""
    resolved = config or resolve(mode)
    seed = check_seed(seed)
    inp = load_inputs(left, right, gt, resolved, resize=resize, calib=calib)
    cfg = inp.cfg
    sel = parse_lines(lines, cfg.height)
    inp.info["config_source"] = resolved.source
    check_truth_lines(inp.truth, sel, f"ground truth {gt}" if gt else "the demo ground truth")
    with output_folder(out) as stage:
        return match_pair(inp.left, inp.right, inp.truth, cfg, seed, sel, stage, lines or f"0:{cfg.height}:1",
                          inp.info, compare=compare, image_width=inp.image_width,
                          progress=None if quiet else progress_bar(len(sel), f"golden {cfg.mode}"))


def run(args) -> int:
    if args.list_modes:
        print("\n".join(MODES))
        return 0
    if args.demo and (args.left or args.right):
        raise UserError("--demo takes no LEFT/RIGHT images")
    rep = run_match(args.left, args.right, args.gt, None, args.seed, args.lines, args.out,
                    compare=args.compare, config=config_from_args(args), resize=parse_size(args.resize),
                    calib=args.calib)
    summary = {k: rep[k] for k in ("mode", "seed", "time_s")}
    summary["lines"] = rep["lines"]["count"]
    if "metrics" in rep:
        summary.update({k: round(v, 2) for k, v in rep["metrics"].items()})
    print(json.dumps(summary))
    for note in rep.get("notes", []):
        print(f"seeing-eye match: {note}")
    if args.compare:
        with open(f"{args.out}/compare.md") as f:
            print(f.read(), end="")
    print(f"wrote {args.out}/disparity.npy, disparity.png, report.json"
          + (", compare.md, compare.png" if args.compare else ""))
    return 0
