"""``seeing-eye rectify --calib FILE... FRAMES... --out DIR``: rectified frames for other tools.

``FRAMES`` is an ASL/EuRoC folder (``mav0/cam0/data.csv`` and ``cam1``; the folder holding ``mav0``
or ``mav0`` itself), or two folders of left and right images (paired by file name). The output has
the same layout (ASL with its ``data.csv`` and a ``sensor.yaml`` of the rectified rig per camera, or
``left/`` and ``right/``) and ``calibration.yaml``, the rectified calibration as an OpenCV file.
"""

from __future__ import annotations

import os

from rig import load_sequence, write_rectified

from .common import progress_bar, rectifier_from
from .errors import UserError

__all__ = ["add_parser", "run"]


def add_parser(sub):
    r = sub.add_parser("rectify", help="rectify a stereo sequence with its calibration (for other tools)")
    r.add_argument("frames", nargs="+", help="an ASL/EuRoC folder, or a left and a right folder of images")
    r.add_argument("--calib", nargs="+", required=True, metavar="FILE",
                   help="OpenCV stereo calibration (YAML/XML), or cam0 and cam1 sensor.yaml "
                        "(or a mav0 folder)")
    r.add_argument("--out", required=True, help="output folder (must be new or empty; --force to replace "
                   "an earlier output of this command)")
    r.add_argument("--force", action="store_true", help="replace an earlier output of seeing-eye rectify")
    r.set_defaults(func=run)


def run(args) -> int:
    if len(args.frames) > 2:
        raise UserError(f"give one ASL/EuRoC folder or two image folders, not {len(args.frames)} paths")
    rect = rectifier_from(args.calib)
    seq = load_sequence(args.frames if len(args.frames) == 2 else args.frames[0])
    if len(seq) == 0:
        raise UserError(f"{' '.join(args.frames)}: no stereo pairs")
    bar = progress_bar(len(seq), "rectify", unit="pair")
    out = write_rectified(seq, rect, os.path.normpath(args.out), overwrite=args.force,
                          progress=lambda done: bar(done))
    bar.close()
    print(f"seeing-eye rectify: {seq.summary()}; focal {rect.focal_px:.1f} px, baseline "
          f"{rect.baseline_m * 100:.2f} cm; wrote {out}")
    return 0
