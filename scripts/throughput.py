#!/usr/bin/env python3
"""Throughput of each mode: the guaranteed cycles per frame, the frames per second at 100 MHz, the
measured cycles on the demo pair, and the accuracy cost of the segment mode's generation cap.

``make throughput`` (``python scripts/throughput.py``) regenerates ``docs/throughput.md`` and
``docs/throughput.json``. Three parts, each can be run alone with ``--parts`` (the others are kept
from the existing JSON):

``bounds``    the cycle model (:mod:`golden.cycles`): line and frame bounds of each configuration;
``rtl``       ``seeing-eye sim`` on the demo pair for each mode (Verilator; minutes): the measured
              cycles per frame, worst and median cycles per line, frame latency;
``resources`` each mode's board resources from ``make synth MODE=mode OUT=build/synth-MODE`` (read,
              not run), for the table of frames per second per thousand LUT4s;
``accuracy``  bad-2 of the golden model on the development set (the demo pair and the Middlebury
              pairs in ``--data``, each resized to 640x480 with INTER_AREA, the ground truth scaled,
              disp_max the 0.99 quantile of its known values, at most 127), with and without the cap
              (tens of minutes on one core).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import time
from pathlib import Path

import cv2
import numpy as np

from accuracy.io import demo_pair
from accuracy.metrics import metrics
from cli.sim import simulate
from golden.config import MODES, preset
from golden.cycles import frame_cycle_bound, frame_cycles, line_cycle_bound, line_cycles
from golden.frame import match_frame

ROOT = Path(__file__).resolve().parent.parent
CLOCK_HZ = 100e6
DATA = Path("/work/shared/data/middlebury")

#: The configurations of the accuracy table: (name, what it is, overrides of preset("segment")).
VARIANTS = [
    ("uncapped", "segment mode, 100 generations (the cap before issue 17)", {"generations": 100}),
    ("cap 14 (recommended)", "segment mode as shipped: at most 14 generations", {}),
    ("60 fps: sweep step 2, cap 7", "every other disparity level in the sweep, at most 7 generations",
     {"sweep_step": 2, "generations": 7}),
]


def bounds() -> dict:
    """Line and frame bounds from the cycle model, for the configurations it covers."""
    out = {}
    for name, over in [("segment", {})] + [(v[0], v[2]) for v in VARIANTS if v[2]]:
        cfg = preset("segment", **over)
        out[name] = {"generations": cfg.generations, "sweep_step": cfg.sweep_step,
                     "line_bound": line_cycle_bound(cfg), "frame_bound": frame_cycle_bound(cfg),
                     "fps_bound": CLOCK_HZ / frame_cycle_bound(cfg)}
    return out


#: The paper mode on one line engine, before issue 17's engines (measured on the demo pair by
#: ``make sim MODE=paper`` and ``make synth MODE=paper`` at commit 823bfb7): the reference row of
#: the fps-per-LUT4 table.
PAPER_ONE_ENGINE = {"engines": 1, "cycles_total": 21_992_595, "cycles_median_line": 47_312,
                    "cycles_worst_line": 48_451, "LUT4": 7_701, "FF": 4_054, "RAMB16": 59, "DSP48": 35,
                    "source": "commit 823bfb7 (before issue 17), make sim and make synth MODE=paper"}


def rtl(build: Path, reuse: bool = False, modes=None, old: dict | None = None) -> dict:
    """``seeing-eye sim`` on the demo pair, every mode (or those in ``modes``; the others are kept
    from ``old``), Verilator, into ``build/throughput-MODE`` (``reuse``: read the report.json a run
    there left, e.g. ``make sim MODE=... OUT=build/throughput-MODE``)."""
    out = {}
    for mode in MODES:
        if modes is not None and mode not in modes and mode in (old or {}):
            out[mode] = old[mode]
            continue
        folder = build / f"throughput-{mode}"
        if reuse and (folder / "report.json").exists():
            rep = json.loads((folder / "report.json").read_text())
        else:
            rep = simulate(mode=mode, out=str(folder), quiet=True)
        out[mode] = {k: rep[k] for k in ("simulator", "cycles_total", "cycles_per_line", "frame_latency_ms",
                                         "lines_mismatched", "fps", "generations_per_line")}
        out[mode]["bound"] = rep.get("frame_cycle_bound")
        out[mode]["engines"] = preset(mode).engines
        print(f"rtl {mode}: {rep['cycles_total']:,} cycles, {rep['lines_mismatched']} mismatched")
    return out


def resources(build: Path, old: dict | None = None) -> dict:
    """Each mode's board resources from ``make synth MODE=mode OUT=build/synth-MODE`` (its
    report.json; a mode without one keeps its entry of ``old``)."""
    out = dict(old or {})
    for mode in MODES:
        path = build / f"synth-{mode}" / "report.json"
        if not path.exists():
            continue
        rep = json.loads(path.read_text())
        out[mode] = {k: rep[k] for k in ("LUT4", "FF", "RAMB16", "DSP48", "percent", "fits", "tool")}
        out[mode]["engines"] = preset(mode).engines
        print(f"resources {mode}: LUT4 {rep['LUT4']:,}, RAMB16 {rep['RAMB16']}, DSP48 {rep['DSP48']}")
    return out


def development_set(data: Path):
    """(name, left, right, truth, disp_max) of the demo pair and every pair in ``data``."""
    cfg = preset("segment")
    left, right, truth, _ = demo_pair(cfg)
    yield "motorcycle (demo)", left, right, truth, cfg.disp_max
    for d in sorted(p for p in data.iterdir() if (p / "gt_left.npy").exists()):
        left = cv2.imread(str(d / "left.png"), cv2.IMREAD_GRAYSCALE)
        right = cv2.imread(str(d / "right.png"), cv2.IMREAD_GRAYSCALE)
        gt = np.load(d / "gt_left.npy").astype(np.float32)
        h, w = left.shape
        size = (cfg.width, cfg.height)
        left = cv2.resize(left, size, interpolation=cv2.INTER_AREA)
        right = cv2.resize(right, size, interpolation=cv2.INTER_AREA)
        gt = cv2.resize(gt, size, interpolation=cv2.INTER_NEAREST) * np.float32(cfg.width / w)
        gt[~np.isfinite(gt)] = np.nan
        q = float(np.quantile(gt[np.isfinite(gt)], 0.99))
        yield d.name, left, right, gt, min(127, int(math.ceil(q)))


def accuracy(data: Path) -> dict:
    """bad-2 (and the cycles) of each variant on each pair of the development set, golden model."""
    out = {}
    for name, left, right, truth, disp_max in development_set(data):
        row = {"disp_max": disp_max}
        for vname, _, over in VARIANTS:
            cfg = dataclasses.replace(preset("segment", **over), disp_max=disp_max)
            t0 = time.perf_counter()
            f = match_frame(left, right, cfg, 0)
            gens = f.per_line("generations")
            seeded = np.arange(cfg.height) > 0
            per_line = [line_cycles(cfg, int(g), bool(s)) for g, s in zip(gens, seeded)]
            m = metrics(f.disparity, truth)
            row[vname] = {"bad2": m["bad2"], "mae": m["mae"], "generations_max": int(gens.max()),
                          "generations_median": float(np.median(gens)),
                          "line_cycles_max": int(max(per_line)),
                          "frame_cycles": frame_cycles(cfg, per_line),
                          "frame_bound": frame_cycle_bound(cfg)}
            print(f"{name:18s} {vname:28s} bad-2 {m['bad2']:5.1f} %  gens max {gens.max():3d}  "
                  f"{time.perf_counter() - t0:.0f} s", flush=True)
        out[name] = row
    return out


def fmt_fps(cycles) -> str:
    return f"{CLOCK_HZ / cycles:.2f}" if cycles else "-"


def markdown(res: dict) -> str:
    seg = preset("segment")
    parts = [
        "# Throughput: cycles per frame and the guaranteed frame rate",
        "",
        "Generated by `make throughput` (`scripts/throughput.py`); do not edit by hand. Frames per second",
        "are at 100 MHz (the timing issue: 66 MHz is what an ECP5 routes today).",
        "",
        "## The bound (segment mode)",
        "",
        "The cycle model `golden/cycles.py` gives the exact cycles of a segment-mode line from the",
        "configuration and the generations the golden model ran; the engine test checks it against the",
        "RTL's own cycle counter on every line (`tb/test_line_engine.py`), and `tb/test_cosim.py` checks",
        "each line and the frame count of the top level (cameras, double-buffered line memories, engine)",
        "against it; `tests/test_cycles.py` runs adversarial pairs (uniform noise, flat grey, saturated",
        "white, vertical stripes, a pair with nothing in common, the cameras swapped) through the golden",
        "model and the cycle model. The generation cap (`generations`, 14 in the segment preset) bounds",
        "every line, so every frame, for any input (the host keeps the random FIFO from running empty: a",
        "missing byte stalls the engine). With II = width / lanes,",
        "D = fitness_depth, L = (disp_max - disp_min) / sweep_step + 1 sweep levels, a = ceil(n_genes / 2)",
        "active genes and T = ceil(log4 n_genes) sum-tree stages:",
        "",
        "```",
        "line_bound  = 1 + (L + 1) * II + 2 * (D + 1) + width / lanes + 4 + generations * gen_max",
        "gen_max     = a + 1 + (population - 2) * max(II, a + 2) + II + D + 1 + T + 2",
        "frame_bound = 8 + width + height * line_bound",
        "```",
        "",
        f"For the segment preset: II = {seg.width // seg.lanes}, D = {seg.fitness_depth}, L = 64, a = 16,"
        " T = 3: gen_max = 322 and line_bound = 2,141 + 322 x generations.",
        "",
        "A line is counted from the cycle that takes `start` to the one with `done`; the frame from the",
        "reset to the last disparity beat, the cameras sending a line (width + 1 cycles) whenever a",
        "line-memory pair is free, so a frame is its first line's pixels plus its lines back to back",
        "(while a line takes longer than the cameras need for the next one). The frame latency in",
        "`seeing-eye sim` is the same count from the first camera pixel.",
        "",
        "The cap is the largest that keeps 30 fps: 15 generations would give 29.9. 60 fps needs about",
        "half the cycles: the sweep (2,060 cycles at 64 levels) and the generations must both shrink;",
        "a sweep of every other level (`sweep_step=2`, 1,036 cycles) and a cap of 7 give 61.8. Both",
        "grow with the disparity range: `disp_max` = 127 doubles the sweep, and the cap of 14 then",
        "gives 24.0 fps. `golden.cycles.cap_for_rate(cfg, fps)` is the largest cap that keeps a rate for",
        "any configuration: 30 fps allows 18 generations at disp_max 24..27, 14 at 63..69, 11 at",
        "95..100, 10 at 107 and 8 at 127; the per-pair ranges of the development set below therefore",
        "need their own cap for 30 fps (the table's fps bound column is the cap of 14 at that range).",
        "",
        "| configuration | generations cap | sweep step | line bound (cycles) | frame bound (cycles) | "
        "guaranteed fps at 100 MHz |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, b in res.get("bounds", {}).items():
        parts.append(f"| {name} | {b['generations']} | {b['sweep_step']} | {b['line_bound']:,} | "
                     f"{b['frame_bound']:,} | {b['fps_bound']:.1f} |")
    parts += [
        "",
        "The paper mode has no cycle model: its lines depend on the operators each bad citizen",
        "draws, and it runs all 100 generations on real lines (out of scope of this table's bound);",
        "its measured cycles per line are below.",
        "",
        "## Measured on the demo pair (`seeing-eye sim`, Verilator, every line bit-exact)",
        "",
        "| mode | cycles per frame | fps at 100 MHz | frame bound | cycles per line: median | worst | "
        "frame latency (ms) | lines mismatched |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for mode, r in res.get("rtl", {}).items():
        b = f"{r['bound']:,}" if r.get("bound") else "none"
        cpl = r["cycles_per_line"]
        parts.append(f"| {mode} | {r['cycles_total']:,} | {fmt_fps(r['cycles_total'])} | {b} | "
                     f"{cpl['median']:,.0f} | {cpl['max']:,} | {r['frame_latency_ms']:.2f} | "
                     f"{r['lines_mismatched']} |")
    parts += [
        "",
        "The segment mode's measured frame equals the cycle model's for the same lines (golden model's",
        "generations through `golden/cycles.py`) to the cycle, and `seeing-eye sim` reports 0 lines whose",
        "cycles differ from the model. Worst cases through the golden model and the cycle model",
        "(`pytest -m slow tests/test_cycles.py`): a uniform-noise pair runs every line into the cap",
        "(the issue measured 3,990,855 cycles, 25.1 fps, before it) and takes 3,151,079 cycles, 31.7 fps.",
    ]
    parts += paper_section(res)
    acc = res.get("accuracy", {})
    if acc:
        names = [v[0] for v in VARIANTS]
        parts += [
            "",
            "## The accuracy cost of the cap (development set, golden model, seed 0)",
            "",
            "bad-2 in percent of the pixels with known ground truth (a pixel without an estimate counts",
            "as bad). Each Middlebury pair is resized to 640x480 (INTER_AREA), its ground truth scaled, and",
            "disp_max set to the 0.99 quantile of the scaled ground truth's known values (at most 127), so",
            "the sweep and with it the bound grow with the pair's range; the frame bound column is that",
            "pair's. Variants: " + "; ".join(f"**{n}**: {d}" for n, d, _ in VARIANTS) + ".",
            "",
            "| pair | disp_max | " + " | ".join(f"bad-2 {n}" for n in names) +
            " | generations max (uncapped) | fps bound cap 14 | fps bound 60-fps variant |",
            "| --- | --- | " + " | ".join("---" for _ in names) + " | --- | --- | --- |",
        ]
        for pair, row in acc.items():
            cells = " | ".join(f"{row[n]['bad2']:.1f}" for n in names)
            fps = " | ".join(fmt_fps(row[n]["frame_bound"]) for n in names[1:])
            gens = row[names[0]]["generations_max"]
            parts.append(f"| {pair} | {row['disp_max']} | {cells} | {gens} | {fps} |")
        means = " | ".join(f"{np.mean([r[n]['bad2'] for r in acc.values()]):.1f}" for n in names)
        parts.append(f"| mean of {len(acc)} | | {means} | | | |")
    return "\n".join(parts) + "\n"


def paper_section(res: dict) -> list:
    """The paper mode on several line engines (issue 17) and the fps per thousand LUT4s."""
    pap = res.get("rtl", {}).get("paper")
    parts = []
    if pap:
        cpl, e = pap["cycles_per_line"], pap.get("engines", 1)
        per_engine = -(-preset("paper").height // e)
        parts += [
            "",
            "## The paper mode at camera rate (issue 17)",
            "",
            "The paper's GA runs all 100 generations on real lines, and a line is serial work (each",
            "generation needs the last one's costs, each operator the bank as the operators before it",
            f"left it), so the paper preset runs **{e} line engines** side by side (`engines` in",
            "`golden/config.py`): the matched lines go to the engines in turn, each engine with its own",
            "double-buffered line memories and its own random FIFO, which the host fills with that line's",
            "own stream (`line_start[e]`, `line_index[e]`, `rnd[e]`); the engines take turns on the output",
            "(each beat names its line, so lines may leave out of order). Every line is computed exactly as",
            "on one engine, so the frame is bit for bit the golden model's. Measured (`make sim",
            f"MODE=paper`, Verilator, the demo pair, {pap['lines_mismatched']} lines mismatched): a line "
            f"takes {cpl['median']:,.0f} cycles (median; at most {cpl['max']:,}) on its engine, each "
            f"engine matches {per_engine} of the 480 lines, and the frame takes {pap['cycles_total']:,} "
            f"cycles: **{CLOCK_HZ / pap['cycles_total']:.2f} fps at 100 MHz** (one engine: "
            f"{PAPER_ONE_ENGINE['cycles_total']:,} cycles, {CLOCK_HZ / PAPER_ONE_ENGINE['cycles_total']:.2f} "
            f"fps). The frame is close to (480 / engines) x the mean line ({cpl['mean']:,.0f} cycles "
            f"here: {per_engine * cpl['mean']:,.0f}), while the cameras (641 cycles a line) are faster",
            "than the engines: there is no cycle model of the paper's line, whose cycles depend on the",
            "operators its bad citizens draw.",
        ]
    res_ = res.get("resources", {})
    rows = [("paper, 1 engine (before issue 17)", PAPER_ONE_ENGINE, PAPER_ONE_ENGINE)]
    for mode in MODES:
        if mode in res.get("rtl", {}) and mode in res_:
            rows.append((f"{mode}, {res_[mode]['engines']} engine{'s' if res_[mode]['engines'] > 1 else ''}",
                         res["rtl"][mode], res_[mode]))
    parts += [
        "",
        "## Frames per second per thousand LUT4s (demo pair, board resources)",
        "",
        "Cycles from `make sim` (Verilator, every line bit-exact), resources of the board from `make synth`",
        "(Yosys `synth_xilinx -family xc4v`, estimates) of the XC4VFX60 (50,560 LUT4, 232 RAMB16, 128 DSP48;",
        "every resource must stay at or below 70 %).",
        "",
        "| configuration | cycles per frame | fps at 100 MHz | LUT4 | RAMB16 | DSP48 | largest share | "
        "fps per 1000 LUT4 |",
        "| --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    cap = {"LUT4": 50_560, "RAMB16": 232, "DSP48": 128}
    for name, r, hw in rows:
        fps = CLOCK_HZ / r["cycles_total"]
        share = max(100 * hw[k] / v for k, v in cap.items())
        parts.append(f"| {name} | {r['cycles_total']:,} | {fps:.2f} | {hw['LUT4']:,} | {hw['RAMB16']} | "
                     f"{hw['DSP48']} | {share:.1f} % | {1000 * fps / hw['LUT4']:.3f} |")
    parts += ["", f"The one-engine row: {PAPER_ONE_ENGINE['source']}. A mode's cycles are its last `rtl` run",
              "(`--parts rtl --modes MODE`), its resources the last `make synth MODE=mode "
              "OUT=build/synth-MODE`. LUT4 counts the LUTs of LUT RAM too (`synth` since 2026-12-21, "
              "when the Right line memories moved into LUT RAM); the one-engine row counts logic LUTs "
              "only."]
    return parts


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "docs"), help="folder of throughput.md/.json (docs)")
    ap.add_argument("--parts", default="bounds,rtl,resources,accuracy",
                    help="comma-separated: bounds,rtl,resources,accuracy")
    ap.add_argument("--data", default=str(DATA), help="folder of the Middlebury development pairs")
    ap.add_argument("--build", default=str(ROOT / "build"), help="folder for the co-simulations")
    ap.add_argument("--modes", default=None,
                    help="comma-separated modes the rtl part simulates (default all; the others are kept "
                    "from the JSON)")
    ap.add_argument("--reuse-sim", action="store_true",
                    help="take the rtl part from the report.json of earlier runs in BUILD/throughput-MODE")
    args = ap.parse_args(argv)
    out = Path(args.out)
    path = out / "throughput.json"
    res = json.loads(path.read_text()) if path.exists() else {}
    parts = set(args.parts.split(","))
    if "bounds" in parts:
        res["bounds"] = bounds()
    if "rtl" in parts:
        modes = None if args.modes is None else set(args.modes.split(","))
        res["rtl"] = rtl(Path(args.build), args.reuse_sim, modes, res.get("rtl"))
    if "resources" in parts:
        res["resources"] = resources(Path(args.build), res.get("resources"))
    if "accuracy" in parts:
        res["accuracy"] = accuracy(Path(args.data))
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(res, indent=2) + "\n")
    (out / "throughput.md").write_text(markdown(res))
    print(f"wrote {out / 'throughput.md'} and {path.name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
