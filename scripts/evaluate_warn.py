#!/usr/bin/env python3
"""Reproduce the numbers and pictures of docs/warning.md.

1. The evaluation (``warner.evaluate.evaluate``): every generated scene at 10 and 30 fps, the golden
   matcher in paper and segment mode plus two references (OpenCV StereoBM, and the exact disparity
   of the renderer, which measures the detector alone), each with the three detector rules. Writes
   ``<build>/evaluation.md`` and ``evaluation.json`` and prints the summary table. Rendered frames
   and disparity maps are cached in ``--cache``, so a second run only re-runs the detector.
2. The annotated strip and the sound: ``seeing-eye warn --scene bin`` with the segment matcher,
   copied to ``<docs>/images/warning_strip.png`` and ``<docs>/warning.wav``.

Usage: ``.venv/bin/python scripts/evaluate_warn.py [--docs docs] [--build build/warn-eval]``
(about an hour and a half on a 2-core machine the first time; minutes from the cache).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import cv2  # noqa: E402

from cli import main as seeing_eye  # noqa: E402
from cli.common import progress_bar  # noqa: E402
from warner.evaluate import detail_table, evaluate, summary_table  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--docs", default="docs", help="where the strip and the WAV go")
    ap.add_argument("--build", default="build/warn-eval", help="where the tables go")
    ap.add_argument("--cache", default="build/warn-cache")
    ap.add_argument("--seed", type=int, default=1, help="evaluation seed (the scenes you see in the README)")
    ap.add_argument("--matchers", default="paper,segment,bm,truth")
    ap.add_argument("--skip-eval", action="store_true")
    ap.add_argument("--skip-demo", action="store_true")
    args = ap.parse_args(argv)
    os.makedirs(args.build, exist_ok=True)
    if not args.skip_eval:
        t0 = time.time()
        rows = evaluate(matchers=tuple(args.matchers.split(",")), rules=("robust", "paper", "percentile"),
                        seed=args.seed, cache=args.cache, log=lambda s: print(s, file=sys.stderr),
                        progress=progress_bar)
        with open(os.path.join(args.build, "evaluation.md"), "w") as f:
            f.write(summary_table(rows) + "\n" + detail_table(rows))
        with open(os.path.join(args.build, "evaluation.json"), "w") as f:
            json.dump(rows, f, indent=1)
        print(summary_table(rows))
        print(f"evaluation: {time.time() - t0:.0f} s; wrote {args.build}/evaluation.md, evaluation.json")
    if not args.skip_demo:
        demo = os.path.join(args.build, "demo-bin")
        code = seeing_eye(["warn", "--scene", "bin", "--seed", "3", "--matcher", "segment", "--out", demo])
        if code:
            return code
        os.makedirs(os.path.join(args.docs, "images"), exist_ok=True)
        strip = cv2.imread(os.path.join(demo, "strip.png"))
        cv2.imwrite(os.path.join(args.docs, "images", "warning_strip.png"), strip,
                    [cv2.IMWRITE_PNG_COMPRESSION, 9])
        shutil.copy(os.path.join(demo, "warnings.wav"), os.path.join(args.docs, "warning.wav"))
        outputs = (os.path.join(args.docs, "images", "warning_strip.png"),
                   os.path.join(args.docs, "warning.wav"))
        for p in outputs:
            print(f"wrote {p} ({os.path.getsize(p) / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
