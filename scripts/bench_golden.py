#!/usr/bin/env python3
"""Benchmark of the golden model: a full 640x480 frame of the motorcycle pair per mode.

``python scripts/bench_golden.py [--runs 5]`` prints the minimum and median wall time of
:func:`golden.frame.match_frame` over several runs (after one warm-up) for each mode.
"""

from __future__ import annotations

import argparse
import statistics
import time

from accuracy.io import demo_pair
from golden import MODES, preset
from golden.frame import match_frame


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    args = ap.parse_args(argv)
    for mode in MODES:
        cfg = preset(mode)
        left, right, _, _ = demo_pair(cfg)
        match_frame(left, right, cfg, 0)
        times = []
        for k in range(args.runs):
            t0 = time.perf_counter()
            match_frame(left, right, cfg, k)
            times.append(time.perf_counter() - t0)
        print(f"{mode}: full frame min {min(times):.2f} s, median {statistics.median(times):.2f} s "
              f"over {args.runs} runs")


if __name__ == "__main__":
    main()
