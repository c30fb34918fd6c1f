"""Soak test of the top level (``make soak``): consecutive frames of a rendered walk through the RTL
on Verilator, every selected line checked against the golden model bit for bit, with faults that may
change the timing only: the host's random bytes held back at a random duty cycle (a starved random
FIFO), camera pixels with random gaps, and back-pressure on the disparity output (its ``ready`` held
low at a random duty cycle), all drawn afresh for every frame.

Writes ``OUT/report.json`` (frames, lines, cycles, mismatches, per-frame faults and cycle counts)
and prints a summary; exit status 1 if any line differs. One model build (a minute or two, cached
under ``build/models``), then a few seconds per frame at the default 60 lines per frame.

    python scripts/soak.py --frames 30 --lines 0:480:8 --scene bin --out build/soak
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from cli.common import parse_lines
from golden.config import preset
from sim import cosim
from sim.hdl import run_folder
from warner.scenes import SCENES, make_scene, render


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=30)
    p.add_argument("--lines", default="0:480:8", help="START:STOP:STEP of the lines matched per frame")
    p.add_argument("--scene", default="bin", choices=sorted(SCENES))
    p.add_argument("--mode", default="segment")
    p.add_argument("--seed", type=int, default=7, help="scene, frame seeds and faults")
    p.add_argument("--out", default="build/soak")
    a = p.parse_args(argv)
    cfg = preset(a.mode)
    sel = parse_lines(a.lines, cfg.height)
    scene = make_scene(a.scene, a.seed, 10.0)
    n = min(a.frames, scene.n_frames)
    rng = np.random.default_rng(a.seed)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = np.array(sel)
    frames, t0 = [], time.perf_counter()
    total_cycles = mismatched = 0
    build_s = 0.0
    for k in range(n):
        t_frame = time.perf_counter()
        fr = render(scene, k, rows=rows)
        left = np.zeros((cfg.height, cfg.width), np.uint8)
        right = np.zeros_like(left)
        left[rows], right[rows] = fr.left, fr.right  # the other lines stream through, unmatched
        faults = {"starve": int(rng.integers(0, 224)), "cam_gap": int(rng.integers(0, 160)),
                  "backpressure": int(rng.integers(0, 256)), "fault_seed": int(rng.integers(1, 2**31))}
        frame_seed = int(rng.integers(0, 2**31))
        work = run_folder("soak")
        rec = cosim.run(cfg, left, right, sel, frame_seed, "verilator", work, faults=faults)
        _, bad = cosim.check(rec, left, right, cfg, sel, frame_seed)
        shutil.rmtree(work, ignore_errors=True)
        build_s += rec.build_s
        total_cycles += rec.frame_cycles
        mismatched += len(bad)
        frames.append({"frame": k, "seed": frame_seed, "faults": faults, "cycles": rec.frame_cycles,
                       "lines": len(sel), "mismatched": len(bad),
                       "first_mismatch": list(bad[0]) if bad else None, "sim_s": round(rec.wall_s, 2),
                       "frame_s": round(time.perf_counter() - t_frame, 1)})
        write_report(out, a, cfg, frames, sel, t0, build_s)
        print(f"frame {k}: {len(sel)} lines, {rec.frame_cycles} cycles, starve {faults['starve']}/256, "
              f"camera gaps {faults['cam_gap']}/256, back-pressure {faults['backpressure']}/256: "
              f"{len(bad)} mismatched", file=sys.stderr, flush=True)
    report = write_report(out, a, cfg, frames, sel, t0, build_s)
    print(f"soak: {n} frames, {report['lines']} lines, {total_cycles} cycles, {mismatched} mismatches "
          f"({report['wall_s']} s, build {report['build_s']} s); wrote {out / 'report.json'}")
    return 1 if mismatched else 0


def write_report(out: Path, a, cfg, frames: list, sel: range, t0: float, build_s: float) -> dict:
    """``out/report.json`` for the frames done so far (rewritten after every frame)."""
    report = {
        "scene": a.scene, "mode": cfg.mode, "simulator": "verilator", "lines_per_frame": a.lines,
        "frames": len(frames), "lines": len(frames) * len(sel), "cycles": sum(f["cycles"] for f in frames),
        "mismatches": sum(f["mismatched"] for f in frames),
        "faults": "per frame: random FIFO starvation (host bytes held back in starve/256 of the cycles), "
                  "camera gaps (cam_gap/256 of the cycles without a pixel) and back-pressure on the "
                  "disparity output (ready low in backpressure/256 of the cycles)",
        "wall_s": round(time.perf_counter() - t0, 1), "build_s": round(build_s, 1), "per_frame": frames,
    }
    (out / "report.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


if __name__ == "__main__":
    sys.exit(main())
