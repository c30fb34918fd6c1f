"""``seeing-eye sim``: a stereo pair through the RTL top level, every scan line checked against the
golden model, frames per second from the simulated cycle count."""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from golden.images import colorize, grey_panel, strip, write_png
from golden.io import InputError
from golden.metrics import metrics
from golden.pipeline import load_inputs, output_folder, parse_lines, parse_mode, progress_bar

from .hdl import SIMULATOR_EXE, SIMULATORS, SimulatorMissing, check_simulator

__all__ = ["add_parser", "run", "simulate"]

KINDS = SIMULATORS + ("native",)


def add_parser(sub):
    s = sub.add_parser("sim", help="co-simulate the RTL on a stereo pair, every line checked against "
                                   "the golden model")
    s.add_argument("--simulator", default="verilator", help=f"one of {', '.join(KINDS)} (native: "
                   "Verilator's own main, no cocotb, for speed comparisons)")
    s.add_argument("--left", help="left image (default: the demo pair)")
    s.add_argument("--right", help="right image")
    s.add_argument("--gt", help="ground truth for the comparison picture and metrics")
    s.add_argument("--lines", help="START:STOP:STEP of the scan lines to match (default all)")
    s.add_argument("--mode", default="paper", help="matcher mode (seeing-eye match --list-modes)")
    s.add_argument("--seed", type=int, default=0, help="frame seed of the random streams")
    s.add_argument("--clock-mhz", type=float, default=100.0,
                   help="clock for the frame rate (default 100)")
    s.add_argument("--out", default="build/sim", help="output folder (default build/sim)")
    s.add_argument("--waves", action="store_true", help="write an FST waveform (large for a frame)")
    s.add_argument("--vs-native", action="store_true",
                   help="also run the native Verilator harness and report the speed ratio")
    s.set_defaults(func=run)


def _check_simulator(name: str) -> None:
    if name not in KINDS:
        raise InputError(f"--simulator {name!r}: choose one of {', '.join(KINDS)}")
    try:
        check_simulator("verilator" if name == "native" else name)
    except SimulatorMissing:
        exe = SIMULATOR_EXE["verilator" if name == "native" else name]
        raise InputError(f"--simulator {name}: {exe} is not installed (run make install)") from None


def simulate(left=None, right=None, gt=None, mode="paper", seed=0, lines=None, out="build/sim",
             simulator="verilator", clock_mhz=100.0, waves=False, vs_native=False, quiet=False) -> dict:
    from golden.frame import match_frame

    from . import cosim

    _check_simulator(simulator)
    cfg = parse_mode(mode)
    if not 0 <= int(seed) < 2**32:
        raise InputError(f"--seed {seed}: must be 0 .. 2**32 - 1")
    if not clock_mhz > 0:
        raise InputError(f"--clock-mhz {clock_mhz}: must be positive")
    sel = parse_lines(lines, cfg.height)
    l_img, r_img, truth, info = load_inputs(left, right, gt, cfg)
    with output_folder(out) as stage:
        t0 = time.perf_counter()
        golden = match_frame(l_img, r_img, cfg, int(seed), np.array(sel),
                             progress=None if quiet else progress_bar(len(sel), f"golden {cfg.mode}"))
        golden_s = time.perf_counter() - t0
        work = os.path.join(os.path.dirname(os.path.abspath(out)), f".{os.path.basename(out)}-{simulator}")
        bar = None if quiet else progress_bar(len(sel), f"rtl {simulator}")
        if not quiet:
            print(f"building the {simulator} model (a minute or two) ...", file=sys.stderr, flush=True)
        try:
            rec = cosim.run(cfg, l_img, r_img, sel, int(seed), simulator, work, progress=bar, waves=waves)
        except SimulatorMissing as exc:
            raise InputError(str(exc)) from None
        if bar:
            bar(len(sel), len(sel))
        _, bad = cosim.check(rec, l_img, r_img, cfg, sel, int(seed), golden=golden)
        rtl = np.full((cfg.height, cfg.width), np.nan, np.float32)
        done = [y for y in sel if y in rec.stats]
        rtl[done] = rec.disparity[done] / cfg.spacing
        per_line = np.array([rec.stats[y][0] for y in done]) if done else np.zeros(1)
        full = len(sel) == cfg.height
        clock = clock_mhz * 1e6
        report = {
            "simulator": simulator, "mode": cfg.mode, "seed": int(seed),
            "width": cfg.width, "height": cfg.height,
            "lines": {"selection": lines or f"0:{cfg.height}:1", "count": len(sel)},
            "lines_checked": len(sel), "lines_mismatched": len(bad),
            "mismatches": [{"line": y, "first_pixel": x, "rtl": a, "golden": b}
                           for y, x, a, b in bad[:20]],
            "cycles_total": rec.frame_cycles,
            "cycles_per_line": {"min": int(per_line.min()), "median": float(np.median(per_line)),
                                "max": int(per_line.max()), "mean": float(per_line.mean())},
            "generations_per_line": float(np.mean([rec.stats[y][1] for y in done])) if done else 0.0,
            "clock_hz": clock,
            "fps": clock / rec.frame_cycles if full and rec.frame_cycles else None,
            "fps_estimate": clock / (per_line.mean() * cfg.height),
            "fps_note": ("measured: clock / cycles of the whole frame, pixel input, GA and output "
                         "overlapped" if full else "a subset of lines: fps_estimate = clock / (mean "
                         "engine cycles per line x height); run all lines for the measured rate"),
            "wall_s": round(rec.wall_s, 2), "build_s": round(rec.build_s, 2),
            "golden_s": round(golden_s, 2),
            "camera": "one pixel per clock on both cameras whenever a line-memory pair is free",
            "build_folder": work,
            **info,
        }
        if vs_native and simulator != "native":
            nat = cosim.run(cfg, l_img, r_img, sel, int(seed), "native", work + "-native")
            report["native_wall_s"] = round(nat.wall_s, 2)
            report["speed_ratio_vs_native"] = round(rec.wall_s / max(nat.wall_s, 1e-9), 2)
        if truth is not None:
            rows = np.array(done)
            if len(rows):
                report["metrics"] = metrics(rtl[rows], truth[rows])
        write_png(os.path.join(stage, "disparity.png"), colorize(rtl, cfg.disp_max))
        panels = [grey_panel(l_img), colorize(rtl, cfg.disp_max), colorize(golden.disparity, cfg.disp_max)]
        titles = ["left", f"RTL ({simulator})", "golden model"]
        if truth is not None:
            panels.append(colorize(truth, cfg.disp_max))
            titles.append("ground truth")
        write_png(os.path.join(stage, "compare.png"), strip(panels, titles, columns=2))
        np.save(os.path.join(stage, "disparity.npy"), rtl)
        with open(os.path.join(stage, "report.json"), "w") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    return report


def run(args) -> int:
    rep = simulate(args.left, args.right, args.gt, args.mode, args.seed, args.lines, args.out,
                   args.simulator, args.clock_mhz, args.waves, args.vs_native)
    cpl = rep["cycles_per_line"]
    fps = rep["fps"] if rep["fps"] is not None else rep["fps_estimate"]
    kind = "measured" if rep["fps"] is not None else "estimated from the selected lines"
    lines = [
        f"seeing-eye sim: {rep['simulator']}, mode {rep['mode']}, {rep['width']}x{rep['height']}, "
        f"{rep['lines_checked']} lines checked against the golden model",
        f"  lines mismatched : {rep['lines_mismatched']}",
        f"  cycles per line  : min {cpl['min']}  median {cpl['median']:.0f}  max {cpl['max']}",
        f"  cycles in total  : {rep['cycles_total']}",
        f"  frame rate       : {fps:.2f} fps at {rep['clock_hz'] / 1e6:g} MHz ({kind})",
        f"  wall time        : {rep['wall_s']} s simulation + {rep['build_s']} s build "
        f"(golden model {rep['golden_s']} s)",
    ]
    if "speed_ratio_vs_native" in rep:
        lines.append(f"  vs native        : {rep['speed_ratio_vs_native']}x the native Verilator run "
                     f"({rep['native_wall_s']} s)")
    if "metrics" in rep:
        m = rep["metrics"]
        lines.append(f"  accuracy         : bad-2 {m['bad2']:.1f} %  MAE {m['mae']:.2f} px")
    lines.append(f"  wrote {args.out}/report.json, disparity.png, compare.png")
    print("\n".join(lines))
    if rep["lines_mismatched"]:
        first = rep["mismatches"][0]
        where = ("did not finish" if first["first_pixel"] < 0 else
                 f"first differs at pixel {first['first_pixel']}: RTL {first['rtl']}, "
                 f"golden {first['golden']}")
        print(f"seeing-eye sim: error: {rep['lines_mismatched']} lines differ from the golden model; "
              f"line {first['line']} {where} (1/{parse_mode(args.mode).spacing} px)", file=sys.stderr)
        return 1
    return 0
