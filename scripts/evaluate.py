#!/usr/bin/env python3
"""Accuracy evaluation of the matcher modes against OpenCV and the exact optimum of the same cost.

``make evaluate`` (or ``python scripts/evaluate.py --out docs --readme README.md``) regenerates
``docs/evaluation.md``, ``docs/evaluation.json``, ``docs/images/compare.png`` and the accuracy table
of the README (between its ``evaluate:begin``/``evaluate:end`` marks) on the Middlebury motorcycle
pair at 640x480; ``--left/--right/--gt`` evaluates any other rectified pair the same way (the README
is only rewritten for the default pair).

Everything is counted the same way for every variant: pixels with known ground truth, a pixel
without an estimate counted as bad; work as pixel evaluations of the cost (citizens evaluated x
line width), against the paper's budget of 10 x 100 x 640 x 480 per frame.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from accuracy.anchors import ANCHORS, run_anchor
from accuracy.io import demo_pair, fit_pair, load_image, load_truth
from accuracy.metrics import metrics
from accuracy.pictures import colorize, grey_panel, strip, write_png
from golden import preset
from golden.dp import cost_volume, solve, solve_volume
from golden.frame import match_frame, matcher_lines
from golden.smoother import smooth
from golden.spline import disparity_float

#: Ablations of the segment GA: (name, what it measures, config overrides).
ABLATIONS = [
    ("segment (recommended)", "sweep + seed from the previous line + parity steps + stall stop", {}),
    ("no seeding", "lines independent: sweep + parity steps only", {"seed_prev_line": False}),
    ("no sweep", "start from a create-gene citizen (seeded lines start from the seed)",
     {"init_sweep": False}),
    ("no sweep, no seeding", "the segment GA alone from a random citizen",
     {"init_sweep": False, "seed_prev_line": False}),
    ("sweep only", "block match from the sweep plus one generation", {"generations": 1}),
    ("coarse sweep (step 2)", "half the sweep's evaluations", {"sweep_step": 2}),
    ("small steps only", "steps of +-1..3 only",
     {"steps": tuple([-3, -3, -2, -2, -2, -1, -1, -1] * 2 + [1, 1, 1, 2, 2, 2, 3, 3] * 2)}),
    ("SAD", "absolute instead of squared differences (w2 = w3 = 16, stop below 4 per pixel)",
     {"match": "sad", "w2": 16, "w3": 16, "stop_cost_per_pixel": 4}),
    ("no stall stop", "all 100 generations unless the cost falls below the threshold",
     {"stall_generations": 0}),
    ("stall stop 2", "stop after 2 generations without change", {"stall_generations": 2}),
    ("seed lag 2", "2 engines on consecutive lines", {"seed_lag": 2}),
    ("seed lag 4", "4 engines on consecutive lines", {"seed_lag": 4}),
]


def spline_fit(truth: np.ndarray, cfg) -> np.ndarray:
    """Least-squares linear-spline fit of every line of the ground truth (the spline's own limit)."""
    w, m, n = cfg.width, cfg.spacing, cfg.n_genes
    basis = np.zeros((w, n))
    x = np.arange(w)
    i, r = np.minimum(x // m, n - 1), x % m
    t = np.where(x // m < n - 1, r / m, 0.0)
    basis[x, i] += 1 - t
    basis[x[i < n - 1], i[i < n - 1] + 1] += t[i < n - 1]
    out = np.full(truth.shape, np.nan, np.float32)
    for y in range(truth.shape[0]):
        known = np.isfinite(truth[y])
        if known.sum() < n:
            continue
        coef, *_ = np.linalg.lstsq(basis[known], truth[y, known], rcond=None)
        out[y] = basis @ np.clip(coef, cfg.disp_min, cfg.disp_max)
    return out


def dp_frame(il, ir, cfg):
    genes = np.zeros((cfg.height, cfg.n_genes), np.int16)
    costs = np.zeros(cfg.height, np.int64)
    for y in range(cfg.height):
        genes[y], costs[y] = solve(il[y], ir[y], cfg)
    return genes, costs


def rounded(m: dict) -> dict:
    return {k: round(v, 2) for k, v in m.items()}


def run_mode(left, right, truth, cfg, seed, dp_costs, il, ir):
    t0 = time.perf_counter()
    res = match_frame(left, right, cfg, seed)
    secs = time.perf_counter() - t0
    cost = res.per_line("cost")
    gap = cost / np.maximum(dp_costs, 1) - 1
    out = rounded(metrics(res.disparity, truth))
    out.update({
        "time_s": round(secs, 2),
        "pixel_evaluations": int(res.per_line("evaluations").sum() * cfg.width),
        "generations_mean": round(float(res.per_line("generations").mean()), 1),
        "cost_gap_median_pct": round(100 * float(np.median(gap)), 2),
        "lines_at_optimum_pct": round(100 * float(np.mean(cost == dp_costs)), 1),
    })
    return out, res.disparity


def matching_terms(left, right, truth, cfg, step=4):
    """Exact optimum (DP) of the spline cost with other matching terms, every ``step``-th line."""
    sl, sr = smooth(left), smooth(right)
    il_all, ir_all = sr[:, ::-1].astype(np.int64), sl[:, ::-1].astype(np.int64)
    raw_l, raw_r = right[:, ::-1].astype(np.int64), left[:, ::-1].astype(np.int64)
    rows = np.arange(2, cfg.height - 2, step)
    terms = [
        ("SSD, 1 line (the hardware's)", 1, "ssd", None, False, 256),
        ("SAD, 1 line", 1, "sad", None, False, 16),
        ("SSD summed over 3 lines", 3, "ssd", None, False, 768),
        ("SSD summed over 5 lines", 5, "ssd", None, False, 1280),
        ("SSD truncated at 32^2, 5 lines", 5, "ssd", 1024, False, 1280),
        ("SSD of unsmoothed pixels, 5 lines", 5, "ssd", None, True, 1280),
    ]
    out = []
    for name, k, kind, trunc, raw, w in terms:
        c = dataclasses.replace(cfg, match=kind, w2=w, w3=w)
        disp = np.full(truth.shape, np.nan, np.float32)
        for y in rows:
            ys = range(y - k // 2, y + k // 2 + 1)
            vol = 0
            for yy in ys:
                a, b = (raw_l, raw_r) if raw else (il_all, ir_all)
                v = cost_volume(a[yy], b[yy], dataclasses.replace(c, w1=1))
                vol = vol + (np.minimum(v, trunc) if trunc else v)
            genes, _ = solve_volume(vol, c)
            disp[y] = disparity_float(genes, c)[::-1]
        m = rounded(metrics(disp[rows], truth[rows]))
        out.append({"term": name, "w2=w3": w, **m})
    return out


def table(rows, cols, heads):
    lines = ["| " + " | ".join(heads) + " |", "| " + " | ".join("---" for _ in heads) + " |"]
    for r in rows:
        lines.append("| " + " | ".join(str(r.get(c, "")) for c in cols) + " |")
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--left")
    ap.add_argument("--right")
    ap.add_argument("--gt")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--out", default="docs")
    ap.add_argument("--no-ablations", action="store_true")
    ap.add_argument("--readme", help="rewrite the accuracy table of this README (default pair only)")
    ap.add_argument("--readme-only", action="store_true",
                    help="rewrite the README table from OUT/evaluation.json without re-running")
    args = ap.parse_args(argv)
    if args.readme_only:
        if not args.readme:
            ap.error("--readme-only needs --readme FILE")
        update_readme(Path(args.readme), json.loads((Path(args.out) / "evaluation.json").read_text()))
        return
    seeds = [int(s) for s in args.seeds.split(",")]
    cfg = preset("paper")
    if args.left:
        left, right = load_image(args.left, "left image"), load_image(args.right, "right image")
        truth = load_truth(args.gt)
        left, right, truth, _ = fit_pair(left, right, truth, cfg)
        pair = f"{args.left} / {args.right}"
    else:
        left, right, truth, _ = demo_pair(cfg)
        pair = "Middlebury 2014 motorcycle (scikit-image), scaled to 640x480"
    out = Path(args.out)
    (out / "images").mkdir(parents=True, exist_ok=True)
    il, ir = matcher_lines(left, right, cfg)
    report = {"pair": pair, "seeds": seeds, "budget_pixel_evaluations": cfg.budget_pixel_evaluations}
    maps = {}

    print("anchors ...", flush=True)
    anchors = []
    for name in ANCHORS:
        d, secs = run_anchor(name, left, right, cfg)
        maps[name] = d
        anchors.append({"method": name, **rounded(metrics(d, truth)), "time_s": round(secs, 3)})
    print("dynamic programming optimum ...", flush=True)
    t0 = time.perf_counter()
    dp_genes, dp_costs = dp_frame(il, ir, cfg)
    dp_disp = disparity_float(dp_genes, cfg)[:, ::-1]
    maps["DP optimum"] = dp_disp
    dp_row = {"method": "exact optimum of the same cost (DP, reference only)",
              **rounded(metrics(dp_disp, truth)), "time_s": round(time.perf_counter() - t0, 2)}
    fit = spline_fit(truth, cfg)
    fit_row = {"method": "least-squares spline fit to the ground truth (the spline's limit)",
               **rounded(metrics(fit, truth))}

    modes = {}
    for mode in ("paper", "segment"):
        runs = []
        for s in seeds:
            print(f"{mode} seed {s} ...", flush=True)
            r, d = run_mode(left, right, truth, preset(mode), s, dp_costs, il, ir)
            runs.append(r)
            if s == seeds[0]:
                maps[f"golden {mode}"] = d
        b2 = [r["bad2"] for r in runs]
        mean = {k: round(float(np.mean([r[k] for r in runs])), 2) for k in runs[0]}
        mean.update(method=f"golden {mode} (mean of {len(seeds)} seeds)",
                    bad2_spread=f"{min(b2):.2f}-{max(b2):.2f}")
        modes[mode] = {"mean": mean, "runs": runs}
    report.update(anchors=anchors, dp=dp_row, spline_fit=fit_row, modes=modes)

    if not args.no_ablations:
        abl = []
        dp_by_cost = {}
        for name, what, over in ABLATIONS:
            print(f"ablation {name} ...", flush=True)
            c = dataclasses.replace(preset("segment"), mode="custom", **over) if over else preset("segment")
            key = (c.match, c.w1, c.w2, c.w3)
            if key not in dp_by_cost:  # the optimum of the variant's own cost
                same = key == (cfg.match, cfg.w1, cfg.w2, cfg.w3)
                dp_by_cost[key] = dp_costs if same else dp_frame(il, ir, c)[1]
            r, _ = run_mode(left, right, truth, c, seeds[0], dp_by_cost[key], il, ir)
            abl.append({"variant": name, "what": what, **r})
        report["ablations"] = abl
        print("matching terms ...", flush=True)
        report["matching_terms"] = matching_terms(left, right, truth, cfg)

    panels = [grey_panel(left), colorize(truth, cfg.disp_max)]
    titles = ["left", "ground truth"]
    for name in ("StereoBM", "StereoSGBM", "golden paper", "golden segment", "DP optimum"):
        panels.append(colorize(maps[name], cfg.disp_max))
        titles.append(name)
    panels.append(colorize(fit, cfg.disp_max))
    titles.append("spline fit to truth")
    write_png(str(out / "images" / "compare.png"), strip(panels, titles, columns=4), scale=0.6)
    (out / "evaluation.json").write_text(json.dumps(report, indent=2) + "\n")
    (out / "evaluation.md").write_text(render(report) + "\n")
    print(render(report))
    if args.readme and not args.left:
        update_readme(Path(args.readme), report)


README_BEGIN = "<!-- evaluate:begin (generated by make evaluate from docs/evaluation.json) -->"
README_END = "<!-- evaluate:end -->"


def readme_table(rep) -> str:
    """The README's accuracy table: the rows of :func:`summary_rows` with the README's names."""
    names = {"StereoBM": "OpenCV StereoBM, block 11", "StereoSGBM": "OpenCV StereoSGBM, block 5",
             "paper": "**paper's GA** (`--mode paper`)",
             "segment": "**segment GA** (`--mode segment`, recommended)",
             "dp": "exact optimum of the same cost (DP, a reference, not a mode)"}
    rows = [{**r, "density": f"{r['density']:g}", "work": "-" if r["work"] == "(reference)" else r["work"]}
            for r in summary_rows(rep, names)]
    return table(rows, ["method", "bad2", "bad2_spread", "bad4", "mae", "density", "work"],
                 ["method", "bad-2 %", f"bad-2 over {len(rep['seeds'])} seeds", "bad-4 %", "MAE px",
                  "density %", "work (of the paper's budget)"])


def update_readme(path: Path, rep) -> None:
    """Replace the block between the README's evaluate marks with the table of ``rep``."""
    text = path.read_text()
    start, end = text.find(README_BEGIN), text.find(README_END)
    if start < 0 or end < start:
        raise SystemExit(f"evaluate: {path} has no '{README_BEGIN}' ... '{README_END}' block")
    new = text[:start] + README_BEGIN + "\n" + readme_table(rep) + "\n" + text[end:]
    path.write_text(new)
    print(f"evaluate: rewrote the accuracy table in {path}")


def summary_rows(rep, names=None) -> list[dict]:
    """The accuracy table's rows: the anchors, both GA modes (mean and spread over the seeds), the
    exact optimum and the spline's own limit, each with its work against the paper's budget.
    ``names`` renames rows, keyed by anchor name, mode or ``dp``."""
    names = names or {}
    budget = rep["budget_pixel_evaluations"]
    rows = [{**a, "method": names.get(a["method"], a["method"]), "work": "-"} for a in rep["anchors"]]
    for mode in ("paper", "segment"):
        m = rep["modes"][mode]["mean"]
        rows.append({**m, "method": names.get(mode, m["method"]),
                     "work": f"{100 * m['pixel_evaluations'] / budget:.0f} %"})
    rows.append({**rep["dp"], "method": names.get("dp", rep["dp"]["method"]), "work": "(reference)"})
    rows.append({**rep["spline_fit"], "work": "(reference)", "time_s": "-"})
    return rows


def render(rep) -> str:
    budget = rep["budget_pixel_evaluations"]
    rows = summary_rows(rep)
    cols = ["method", "bad1", "bad2", "bad2_spread", "bad4", "mae", "density", "work", "time_s"]
    heads = ["method", "bad-1 %", "bad-2 %", "bad-2 over seeds", "bad-4 %", "MAE px", "density %",
             "work (of the paper's budget)", "time s"]
    parts = [f"Pair: {rep['pair']}. Seeds {', '.join(map(str, rep['seeds']))}. Pixels with known ground "
             "truth only; a pixel without an estimate counts as bad; MAE over the pixels that have an "
             "estimate. Work: pixel evaluations of the cost per frame against the paper's budget "
             f"(10 citizens x 100 generations x 640 x 480 = {budget:,}). Times are the golden model's "
             "(numpy) on this machine, not the hardware's.", "", table(rows, cols, heads), ""]
    gap_rows = []
    for mode in ("paper", "segment"):
        m = rep["modes"][mode]["mean"]
        gap_rows.append({"mode": mode, "gap": m["cost_gap_median_pct"], "opt": m["lines_at_optimum_pct"],
                         "b2": round(m["bad2"] - rep["dp"]["bad2"], 2)})
    parts += ["How close each GA mode gets to the exact optimum of its own cost (the DP):", "",
              table(gap_rows, ["mode", "gap", "opt", "b2"],
                    ["mode", "median cost above the optimum %", "lines at the optimum %",
                     "bad-2 above the optimum's (points)"]), ""]
    if "ablations" in rep:
        parts += ["Ablations of the segment GA (seed 0; each row changes one thing from the recommended "
                  "mode, except where it says otherwise):", "",
                  table(rep["ablations"], ["variant", "what", "bad2", "mae", "cost_gap_median_pct",
                                           "pixel_evaluations", "generations_mean"],
                        ["variant", "what", "bad-2 %", "MAE px", "median cost above optimum %",
                         "pixel evaluations / frame", "generations (mean)"]), "",
                  "Matching terms (exact optimum of the spline cost by DP on every 4th line, so the "
                  "best any search could do with that term):", "",
                  table(rep["matching_terms"], ["term", "w2=w3", "bad1", "bad2", "bad4", "mae"],
                        ["matching term", "w2 = w3", "bad-1 %", "bad-2 %", "bad-4 %", "MAE px"])]
    return "\n".join(parts)


if __name__ == "__main__":
    main()
