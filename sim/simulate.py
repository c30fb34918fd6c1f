"""One stereo pair through the RTL top level, every scan line checked against the golden model, and
the frame rate from the simulated cycle count: the work behind ``seeing-eye sim`` (whose options
are checked in :mod:`cli.sim`)."""

from __future__ import annotations

import json
import os
import sys
import time

import numpy as np

from accuracy.match import input_notes, range_note
from accuracy.metrics import metrics
from accuracy.pictures import colorize, grey_panel, strip, write_png
from golden.config import Config
from golden.cycles import frame_cycle_bound, has_model, line_cycle_bound, line_cycles
from golden.frame import match_frame

from . import cosim

__all__ = ["cycle_report", "simulate_pair"]


def cycle_report(rec, golden, cfg: Config, sel: range, clock: float) -> dict:
    """Worst and median cycles per line, the frame latency (first camera pixel in to the last
    disparity beat out: the harness counts one cycle before the first pixel) and, where
    :mod:`golden.cycles` models the mode, the bounds and the lines whose cycles differ from the model."""
    done = [y for y in sel if y in rec.stats]
    per_line = np.array([rec.stats[y][0] for y in done]) if done else np.zeros(1, dtype=np.int64)
    out = {"cycles_worst_line": int(per_line.max()), "cycles_median_line": float(np.median(per_line)),
           "frame_latency_ms": max(rec.frame_cycles - 1, 0) / clock * 1e3,
           "line_cycle_bound": None, "frame_cycle_bound": None, "frame_bound_fps": None,
           "cycle_model_mismatches": None, "within_bound": None}
    if has_model(cfg):
        bound = frame_cycle_bound(cfg, list(sel))
        wrong = []
        for j, y in enumerate(sel):
            if y not in rec.stats:
                continue
            res, k = golden.line_result(y)
            model = line_cycles(cfg, int(res.generations[k]), j > 0 and cfg.seed_prev_line)
            if rec.stats[y][0] + 1 != model:  # the top samples the count in the done cycle
                wrong.append({"line": int(y), "rtl": rec.stats[y][0] + 1, "model": model})
        out.update(line_cycle_bound=line_cycle_bound(cfg), frame_cycle_bound=bound,
                   frame_bound_fps=clock / bound if bound else None,
                   cycle_model_mismatches=len(wrong), cycle_model_first=wrong[:5],
                   within_bound=bool(rec.frame_cycles <= bound and per_line.max() < line_cycle_bound(cfg)))
    return out


def simulate_pair(l_img, r_img, truth, info: dict, cfg: Config, sel: range, seed: int, stage: str, work: str,
                  selection: str, simulator: str = "verilator", clock_mhz: float = 100.0, waves: bool = False,
                  vs_native: bool = False, progress=None, image_width: int | None = None) -> dict:
    """Simulate the lines ``sel`` of a pair (at the configured size) in the folder ``work`` and write
    ``report.json``, ``disparity.png``, ``disparity.npy`` and ``compare.png`` into ``stage``.

    ``progress(stage, name)`` (or None) gives a ``callback(done, total)`` for the golden model
    (``"golden"``, the mode) and the RTL (``"rtl"``, the simulator); ``selection`` is the lines as
    the user gave them; ``image_width`` (default the configured width) crops the maps of a padded
    pair to the input's grid. A missing simulator raises :class:`sim.hdl.SimulatorMissing`.
    """
    progress = progress or (lambda what, name: None)
    t0 = time.perf_counter()
    golden = match_frame(l_img, r_img, cfg, int(seed), np.array(sel), progress=progress("golden", cfg.mode))
    golden_s = time.perf_counter() - t0
    bar = progress("rtl", simulator)
    if bar is not None:
        print(f"building the {simulator} model (a minute or two) ...", file=sys.stderr, flush=True)
    rec = cosim.run(cfg, l_img, r_img, sel, int(seed), simulator, work, progress=bar, waves=waves)
    if bar:
        bar(len(sel), len(sel))
    _, bad = cosim.check(rec, l_img, r_img, cfg, sel, int(seed), golden=golden)
    rtl = np.full((cfg.height, cfg.width), np.nan, np.float32)
    done = [y for y in sel if y in rec.stats]
    rtl[done] = rec.disparity[done] / cfg.spacing
    w = cfg.width if image_width is None else image_width
    rtl, shown_left = rtl[:, :w], l_img[:, :w]
    golden_map = golden.disparity[:, :w]
    truth = None if truth is None else truth[:, :w]
    notes = input_notes(info)
    note = range_note(rtl[np.array(done, dtype=np.int64)], cfg) if done else None
    if note:
        notes.append(note)
    per_line = np.array([rec.stats[y][0] for y in done]) if done else np.zeros(1)
    full = len(sel) == cfg.height
    clock = clock_mhz * 1e6
    report = {
        "simulator": simulator, "mode": cfg.mode, "seed": int(seed),
        "width": w, "height": cfg.height, "matcher_width": cfg.width,
        "config": cfg.describe(), "notes": notes,
        "lines": {"selection": selection, "count": len(sel)},
        "lines_checked": len(sel), "lines_mismatched": len(bad),
        "mismatches": [{"line": y, "first_pixel": x, "rtl": a, "golden": b}
                       for y, x, a, b in bad[:20]],
        "cycles_total": rec.frame_cycles,
        "cycles_per_line": {"min": int(per_line.min()), "median": float(np.median(per_line)),
                            "max": int(per_line.max()), "mean": float(per_line.mean())},
        "generations_per_line": float(np.mean([rec.stats[y][1] for y in done])) if done else 0.0,
        **cycle_report(rec, golden, cfg, sel, clock_mhz * 1e6),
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
    panels = [grey_panel(shown_left), colorize(rtl, cfg.disp_max), colorize(golden_map, cfg.disp_max)]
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
