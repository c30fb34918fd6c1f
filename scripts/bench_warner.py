#!/usr/bin/env python3
"""The warner's own time per frame: everything after the disparity map, on one core.

``python scripts/bench_warner.py [--frames 20] [--line-step 4] [--matcher truth|bm]`` renders a
640x480 walk (the bin scene with a bobbing head; ``truth``: the renderer's exact disparity with
0.3 px noise and 5 % wild values, ``bm``: OpenCV StereoBM on the rendered images), then times the
chain per frame: the trust tests and median (``trusted``), the ground estimate
(``warner.ground``), detection, tracking and the policy. Times are CPU seconds of this process
(``time.process_time``) with one thread for OpenCV and numpy's BLAS, so other jobs on the machine
inflate them less than wall-clock time (also printed, ``wall_*``); the load average before and after
and the CPUs the process may run on are printed with them. Run it on one core:
``taskset -c 0 .venv/bin/python scripts/bench_warner.py``. The budget is 20 ms per frame
(``--budget-ms``); the exit status is 1 when the median frame's CPU time is over it.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from warner.camera import Camera  # noqa: E402
from warner.ground import GroundEstimator  # noqa: E402
from warner.obstacles import DetectorParams, detect, trusted  # noqa: E402
from warner.scenes import make_scene, render  # noqa: E402
from warner.tracking import Tracker  # noqa: E402
from warner.warning import WarningChain, WarningPolicy  # noqa: E402


def maps_of(args):
    sc = make_scene(args.scene, seed=args.seed, head=args.head)
    rows = np.arange(0, 480, args.line_step)
    rng = np.random.default_rng(args.seed)
    out = []
    step = max(1, sc.n_frames // args.frames)
    for k in range(0, sc.n_frames, step)[:args.frames]:
        fr = render(sc, k, rows, supersample=1, images=args.matcher != "truth")
        if args.matcher == "truth":
            d = np.where(fr.disparity > 0, fr.disparity, np.nan).astype(np.float32)
            d += rng.normal(0, 0.3, d.shape).astype(np.float32)
            wild = rng.random(d.shape) < 0.05
            d[wild] = rng.uniform(0, 40, int(wild.sum()))
            out.append((k / sc.fps, d, None, None))
        else:
            from warner.evaluate import match_rows

            d = match_rows(fr.left, fr.right, rows, sc.camera, args.matcher, k)
            out.append((k / sc.fps, d, fr.left, fr.right))
    return sc, rows, out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=20)
    ap.add_argument("--line-step", type=int, default=4)
    ap.add_argument("--matcher", default="truth", choices=("truth", "bm", "sgbm"))
    ap.add_argument("--scene", default="bin")
    ap.add_argument("--head", default="bobbing")
    ap.add_argument("--seed", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3, help="passes over the frames (the best is kept)")
    ap.add_argument("--budget-ms", type=float, default=20.0)
    ap.add_argument("--json", help="write the numbers here too")
    args = ap.parse_args(argv)
    cv2.setNumThreads(1)
    sc, rows, frames = maps_of(args)
    cam = Camera()
    p = DetectorParams()
    # a warm-up pass (first calls allocate, load and fill caches), not counted
    warm = WarningChain(cam, sc.fps)
    for t, d, left, right in frames:
        warm.step(d, rows, t, left, right)
    # the stages, for the record
    stages = {"trusted": [], "ground": [], "detect": [], "track+policy": []}
    est, tracker, policy = GroundEstimator(cam, sc.fps), Tracker(sc.fps), WarningPolicy()
    for t, d, left, right in frames:
        c0 = time.process_time()
        df = trusted(d, rows, p, left, right)
        c1 = time.process_time()
        g = est.update(df, rows, t, p.col_step)
        c2 = time.process_time()
        dets = detect(df, g.camera(cam), rows, p, prepared=True)
        c3 = time.process_time()
        policy.step(tracker.update(dets.detections, t))
        c4 = time.process_time()
        for name, v in zip(stages, (c1 - c0, c2 - c1, c3 - c2, c4 - c3)):
            stages[name].append(1000 * v)
    # the whole chain, frame by frame (each pass a fresh chain: the tracks and the ground start over)
    per_pass, per_pass_wall = [], []
    load0 = os.getloadavg()
    for _ in range(args.repeat):
        chain = WarningChain(cam, sc.fps)
        ts, ws = [], []
        for t, d, left, right in frames:
            w0, c0 = time.perf_counter(), time.process_time()
            chain.step(d, rows, t, left, right)
            ts.append(time.process_time() - c0)
            ws.append(time.perf_counter() - w0)
        per_pass.append(ts)
        per_pass_wall.append(ws)
    best = np.min(np.array(per_pass), axis=0) * 1000
    best_wall = np.min(np.array(per_pass_wall), axis=0) * 1000
    res = {"frames": len(frames), "size": "640x480", "line_step": args.line_step, "matcher": args.matcher,
           "median_ms": round(float(np.median(best)), 2), "p90_ms": round(float(np.percentile(best, 90)), 2),
           "max_ms": round(float(best.max()), 2),
           "wall_median_ms": round(float(np.median(best_wall)), 2),
           "wall_max_ms": round(float(best_wall.max()), 2),
           "stages_median_ms": {k: round(float(np.median(v)), 2) for k, v in stages.items()},
           "load_average_before": [round(x, 2) for x in load0],
           "load_average": [round(x, 2) for x in os.getloadavg()],
           "cpus": sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
           "budget_ms": args.budget_ms}
    print(json.dumps(res, indent=1))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=1)
    return 0 if res["median_ms"] <= args.budget_ms else 1


if __name__ == "__main__":
    sys.exit(main())
