"""The accuracy evaluation behind ``make evaluate``: every development pair through both GA modes, the
OpenCV anchors and the exact optimum of the same cost, with the report, the pictures and the README's
accuracy table.

The development pairs are the Middlebury 2014 motorcycle pair (scikit-image's copy, scaled to
640x480 as the demo shows it) and the eight pairs in ``../shared/data/middlebury`` (relative to the
repository root; each ``<name>/`` holds ``left.png``, ``right.png``, ``gt_left.npy`` and
``meta.json``), read in place at their native size. A width that is not a whole number of
control-point spacings is padded at the right edge (:func:`accuracy.io.pad_pair`, to the width
:func:`cli.configuration.work_width` gives, as ``seeing-eye match`` does) and the maps are cropped back.

The disparity range of each pair is fitted to its ground truth by one rule, never by hand:
``disp_min = 0`` and ``disp_max`` the ceiling of the 0.995 quantile of the pair's known true
disparities, capped at the most the 8-bit genes hold (127) (:func:`fit_range`). Both modes, the
dynamic programme and the anchors (``numDisparities`` the multiple of 16 that covers it) search
that range.

Counting: every pixel with known ground truth; a pixel without an estimate is bad. SGBM and StereoBM
are reported twice, with their holes counted as bad and with the holes filled from the background
side along each line (:func:`accuracy.anchors.fill_holes`). The segment mode and the anchors run on
every line; the paper mode (its fixed budget of 100 generations makes it the slowest) and the exact
optimum by DP (its work grows with the square of the range) on every 4th line (``PAPER_LINE_STEP``),
so the segment GA's distance to the optimum is measured on those lines. Both modes at 3 frame
seeds. The ablations of the segment GA and the study of matching terms run on the motorcycle pair
only (they multiply the run time).

Independent pairs run in parallel (``jobs`` processes); a line is printed as each pair finishes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from golden import preset
from golden.config import Config
from golden.dp import cost_volume, solve, solve_volume
from golden.frame import match_frame, matcher_lines
from golden.smoother import smooth
from golden.spline import disparity_float

from .anchors import ANCHORS, fill_holes, run_anchor
from .io import InputError, check_pair, demo_pair, load_image, load_truth, pad_pair, work_width
from .metrics import metrics
from .pictures import colorize, grey_panel, strip, write_png

__all__ = ["ROOT", "DATA_DIR", "MIDDLEBURY_PAIRS", "RANGE_QUANTILE", "PAPER_LINE_STEP", "ABLATIONS",
           "EvaluationError", "Pair", "fit_range", "development_pairs", "pair_config", "evaluate_pair",
           "evaluate_pairs", "summarize", "render", "readme_table", "update_readme", "write_report",
           "README_BEGIN", "README_END"]

ROOT = Path(__file__).resolve().parents[1]
#: The shared development pairs, beside the repository.
DATA_DIR = ROOT.parent / "shared" / "data" / "middlebury"
MIDDLEBURY_PAIRS = ("art", "books", "dolls", "laundry", "moebius", "teddy", "tsukuba", "venus")
PAIR_FILES = ("left.png", "right.png", "gt_left.npy", "meta.json")
#: The range rule: disp_max = ceil(this quantile of the known true disparities), capped by the genes.
RANGE_QUANTILE = 0.995
#: The paper mode and the DP optimum are evaluated on every this-many-th line (of the lines evaluated).
PAPER_LINE_STEP = 4
#: The largest side of a panel of the per-pair picture, and the size every picture stays below.
PANEL_SIDE = 360
PICTURE_BYTES = 300_000

#: The coupling off (the ablations of other matching terms: the preset's coupling weight is in
#: census_ssd units).
NO_COUPLING = {"couple_weight": 0, "couple_cap": 0}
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
    ("census only", "the census Hamming distance without the truncated squared difference "
     "(w2 = w3 = 4, no coupling: the preset before census_ssd)",
     {"match": "census", "w2": 4, "w3": 4, **NO_COUPLING}),
    ("SSD (before issue 19)", "squared differences of the smoothed pixels instead of census + SSD "
     "(w2 = w3 = 256, stop below 16 per pixel, no coupling)",
     {"match": "ssd", "w2": 256, "w3": 256, "stop_cost_per_pixel": 16, **NO_COUPLING}),
    ("SAD", "absolute differences instead of census + SSD (w2 = w3 = 16, stop below 4 per pixel, "
     "no coupling)", {"match": "sad", "w2": 16, "w3": 16, "stop_cost_per_pixel": 4, **NO_COUPLING}),
    ("no coupling", "genes not coupled to the seed's (the preset before: couple_weight = couple_cap = 0)",
     NO_COUPLING),
    ("coupling 64/512", "each gene costs min(64 x abs(d_i - seed_i), 512) instead of the preset's "
     "min(128 x abs(d_i - seed_i), 2048), seed_i the seed's gene one line up",
     {"couple_weight": 64, "couple_cap": 512}),
    ("no stall stop", "all 100 generations unless the cost falls below the threshold",
     {"stall_generations": 0}),
    ("stall stop 2", "stop after 2 generations without change", {"stall_generations": 2}),
    ("seed lag 2", "2 engines on consecutive lines", {"seed_lag": 2}),
    ("seed lag 4", "4 engines on consecutive lines", {"seed_lag": 4}),
]

#: Methods of every pair, in the order of the tables: (key, name in the tables).
METHODS = [
    ("StereoBM", "OpenCV StereoBM, block 11, holes bad"),
    ("StereoBM filled", "OpenCV StereoBM, holes filled"),
    ("StereoSGBM", "OpenCV StereoSGBM, block 5, holes bad"),
    ("StereoSGBM filled", "OpenCV StereoSGBM, holes filled"),
    ("segment", "golden segment (recommended)"),
    ("paper", "golden paper"),
    ("dp", "exact optimum of the same cost without the coupling (DP, reference)"),
    ("spline_fit", "least-squares spline fit to the truth (the spline's limit)"),
]


class EvaluationError(Exception):
    """A development pair is missing or unreadable. The message is one line and says where."""


@dataclass(frozen=True)
class Pair:
    """A development pair: its ``name``, what it is, and its folder (None for the demo pair)."""

    name: str
    source: str
    folder: str | None = None


def fit_range(truth: np.ndarray, gene_bits: int = 8, quantile: float = RANGE_QUANTILE) -> tuple[int, int]:
    """(disp_min, disp_max) fitted to a ground truth: 0 and the ceiling of ``quantile`` of its known
    disparities, capped at the largest ``gene_bits``-bit signed gene (127 at 8 bits)."""
    known = np.asarray(truth, dtype=np.float64)
    known = known[np.isfinite(known)]
    if known.size == 0:
        raise EvaluationError("the ground truth has no known pixel: no range can be fitted")
    cap = (1 << (gene_bits - 1)) - 1
    return 0, int(min(cap, max(1, math.ceil(float(np.quantile(known, quantile)) - 1e-9))))


def development_pairs(data_dir: Path | str = DATA_DIR, names=None) -> list[Pair]:
    """The motorcycle pair and the Middlebury pairs ``names`` (default all eight) of ``data_dir``,
    each checked to be there; EvaluationError names the folder or file that is missing."""
    data_dir = Path(data_dir)
    names = ["motorcycle", *MIDDLEBURY_PAIRS] if names is None else list(names)
    pairs = []
    for name in names:
        if name == "motorcycle":
            pairs.append(Pair("motorcycle", "Middlebury 2014 motorcycle (scikit-image), scaled to 640x480"))
            continue
        folder = data_dir / name
        if not folder.is_dir():
            raise EvaluationError(f"no development pair {name!r}: looked for the folder {folder.resolve()} "
                                  f"(with {', '.join(PAIR_FILES)})")
        for f in PAIR_FILES:
            if not (folder / f).is_file():
                raise EvaluationError(f"development pair {name!r}: {(folder / f).resolve()} is missing")
        try:
            meta = json.loads((folder / "meta.json").read_text())
        except (OSError, ValueError) as exc:
            raise EvaluationError(f"development pair {name!r}: cannot read {folder / 'meta.json'} ({exc})") \
                from None
        pairs.append(Pair(name, str(meta.get("dataset", name)), str(folder)))
    return pairs


def load_pair(pair: Pair, cfg: Config):
    """(left, right, truth) of a pair at its evaluated size: the demo pair at ``cfg``'s size, a
    Middlebury pair at its own."""
    if pair.folder is None:
        left, right, truth, _ = demo_pair(cfg)
        return left, right, truth
    f = Path(pair.folder)
    try:
        left = load_image(str(f / "left.png"), "left image")
        right = load_image(str(f / "right.png"), "right image")
        truth = load_truth(str(f / "gt_left.npy"))
        check_pair(left, right, truth, (f"left image {f}/left.png", f"right image {f}/right.png",
                                        f"ground truth {f}/gt_left.npy"))
    except InputError as exc:
        raise EvaluationError(f"development pair {pair.name!r}: {exc}") from None
    return left, right, truth


def pair_config(mode: str, truth: np.ndarray, image_width: int, overrides: dict | None = None) -> Config:
    """The preset of ``mode`` (with the user's ``overrides``, from ``--config``/``--set``) at the pair's
    size (width padded to whole spacings) and fitted range (unless the overrides set the range)."""
    overrides = dict(overrides or {})
    base = preset(mode, **overrides)
    lo, hi = fit_range(truth, base.gene_bits)
    lo, hi = overrides.get("disp_min", lo), overrides.get("disp_max", hi)
    return dataclasses.replace(base, width=work_width(base, image_width), height=truth.shape[0],
                               disp_min=lo, disp_max=hi)


def rounded(m: dict) -> dict:
    return {k: round(v, 2) if isinstance(v, float) else v for k, v in m.items()}


def spline_fit(truth: np.ndarray, cfg: Config) -> np.ndarray:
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


def dp_lines(il, ir, cfg: Config, rows) -> tuple[np.ndarray, np.ndarray]:
    """(disparity map on the left camera's grid, NaN off ``rows``; cost per line, -1 off ``rows``) of
    the exact optimum of the cost on the lines ``rows``."""
    genes = np.zeros((cfg.height, cfg.n_genes), np.int16)
    costs = np.full(cfg.height, -1, np.int64)
    for y in rows:
        genes[y], costs[y] = solve(il[y], ir[y], cfg)
    disp = np.full((cfg.height, cfg.width), np.nan, np.float32)
    disp[rows] = disparity_float(genes[rows], cfg)[:, ::-1]
    return disp, costs


def coupled_optima(left, right, cfg: Config, res, lines, both, opt) -> np.ndarray:
    """The exact optimum of each coupled line's own cost (:func:`golden.dp.solve` with the prior the
    GA coupled it to: the genes of the line ``seed_lag`` places before it), on the lines ``both``
    marks; the first ``seed_lag`` lines are not coupled and keep their optimum ``opt``."""
    il, ir = matcher_lines(left, right, cfg)
    genes = res.per_line("genes")
    out = np.array(opt, dtype=np.int64)
    for k, j in enumerate(np.flatnonzero(both)):
        if j >= cfg.seed_lag:
            out[k] = solve(il[lines[j]], ir[lines[j]], cfg, genes[j - cfg.seed_lag])[1]
    return out


def run_mode(left, right, truth, cfg: Config, seed: int, rows, dp_costs, image_width: int):
    """(metrics and work of one mode at one seed on the lines ``rows``, its map cropped)."""
    t0 = time.perf_counter()
    res = match_frame(left, right, cfg, seed, rows)
    secs = time.perf_counter() - t0
    lines = np.sort(rows)
    both = dp_costs[lines] >= 0  # the lines the DP solved
    cost, opt = res.per_line("cost")[both], dp_costs[lines][both]
    if cfg.couple_weight and cfg.seed_prev_line:  # a coupled line's own optimum, given its seed
        opt = coupled_optima(left, right, cfg, res, lines, both, opt)
    gap = cost / np.maximum(opt, 1) - 1
    disp = res.disparity[:, :image_width]
    out = rounded(metrics(disp[rows], truth[rows, :image_width]))
    evals = res.per_line("evaluations")
    out.update({
        "time_s": round(secs, 2),
        "work_pct": round(100 * float(evals.mean()) / (cfg.population * cfg.generations), 1),
        "pixel_evaluations": int(round(float(evals.mean()) * cfg.width * cfg.height)),
        "generations_mean": round(float(res.per_line("generations").mean()), 1),
        "cost_gap_median_pct": round(100 * float(np.median(gap)), 2),
        "lines_at_optimum_pct": round(100 * float(np.mean(cost == opt)), 1),
    })
    return out, disp


def seeds_summary(runs: list[dict], what: str) -> dict:
    """The mean of the runs at every seed, with the spread of bad-2."""
    b2 = [r["bad2"] for r in runs]
    mean = {k: round(float(np.mean([r[k] for r in runs])), 2) for k in runs[0]}
    mean.update(bad2_spread=f"{min(b2):.2f}-{max(b2):.2f}", seeds=len(runs), lines=what)
    return {**mean, "runs": runs}


def matching_terms(left, right, truth, cfg: Config, step: int = 4) -> list[dict]:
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
            vol = 0
            for yy in range(y - k // 2, y + k // 2 + 1):
                a, b = (raw_l, raw_r) if raw else (il_all, ir_all)
                v = cost_volume(a[yy], b[yy], dataclasses.replace(c, w1=1))
                vol = vol + (np.minimum(v, trunc) if trunc else v)
            genes, _ = solve_volume(vol, c)
            disp[y] = disparity_float(genes, c)[::-1]
        out.append({"term": name, "w2=w3": w, **rounded(metrics(disp[rows], truth[rows]))})
    return out


def ablations(left, right, truth, seg: Config, dp_costs, seed: int, rows, dp_rows,
              image_width: int) -> list[dict]:
    """The segment GA with one thing changed at a time (:data:`ABLATIONS`) on the lines ``rows``, each
    against the exact optimum of its own cost on the lines ``dp_rows``."""
    dp_by_cost = {(seg.match, seg.w1, seg.w2, seg.w3, seg.census_weight, seg.ssd_clip): dp_costs}
    out = []
    for name, what, over in ABLATIONS:
        c = dataclasses.replace(seg, mode="custom", **over) if over else seg
        # the DP has no coupling: a coupled variant is held to its matching cost's optimum
        key = (c.match, c.w1, c.w2, c.w3, c.census_weight, c.ssd_clip)
        if key not in dp_by_cost:
            il, ir = matcher_lines(left, right, c)
            dp_by_cost[key] = dp_lines(il, ir, c, dp_rows)[1]
        r, _ = run_mode(left, right, truth, c, seed, rows, dp_by_cost[key], image_width)
        out.append({"variant": name, "what": what, **r})
    return out


def _panel_rows(disp: np.ndarray, rows) -> np.ndarray:
    """A map computed on some lines only, each computed line repeated down to the next (for the
    picture alone; the metrics count the computed lines)."""
    rows = np.sort(np.asarray(rows))
    src = rows[np.clip(np.searchsorted(rows, np.arange(disp.shape[0]), side="right") - 1, 0, len(rows) - 1)]
    return disp[src]


def _write_small_png(path: Path, img: np.ndarray, scale: float) -> float:
    """Write ``img`` scaled by ``scale``, smaller again until the PNG is below PICTURE_BYTES; the scale."""
    while True:
        small = cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        ok, buf = cv2.imencode(".png", small, [cv2.IMWRITE_PNG_COMPRESSION, 9])
        if not ok:
            raise OSError(f"cannot encode {path}")
        if len(buf) < PICTURE_BYTES or scale < 0.1:
            path.write_bytes(buf.tobytes())
            return scale
        scale *= 0.85


def evaluate_pair(pair: Pair, out_dir: str | None = None, seeds=(0, 1, 2), line_step: int = 1,
                  paper_line_step: int = PAPER_LINE_STEP, with_studies: bool | None = None,
                  overrides: dict | None = None) -> dict:
    """Evaluate one pair: the anchors (holes bad and filled), both modes at every seed, the DP and the
    spline fit, at the pair's fitted range. ``line_step`` evaluates every n-th line only (a quick
    check); the paper mode runs on every ``paper_line_step``-th of those. ``with_studies`` (default:
    the motorcycle pair only) adds the ablations and the matching terms. With ``out_dir`` the pair's
    picture is written to ``out_dir/images/eval_<name>.png`` (and ``compare.png`` for the motorcycle
    pair). Returns the pair's report."""
    t_start = time.perf_counter()
    cv2.setNumThreads(1)  # one process per pair: the pairs, not OpenCV's threads, share the cores
    with_studies = pair.name == "motorcycle" if with_studies is None else with_studies
    base = preset("paper")
    left, right, truth = load_pair(pair, base)
    h, w = left.shape
    cfgs = {mode: pair_config(mode, truth, w, overrides) for mode in ("paper", "segment")}
    cfg = cfgs["segment"]
    lp, rp, tp = pad_pair(left, right, truth, cfg.width)
    rows = np.arange(0, h, line_step)
    paper_rows = rows[::paper_line_step]
    rep = {"name": pair.name, "source": pair.source, "size": [w, h], "matched_width": cfg.width,
           "range": [cfg.disp_min, cfg.disp_max],
           "lines": {"every": line_step, "paper_every": line_step * paper_line_step, "count": len(rows),
                     "paper_count": len(paper_rows)},
           "seeds": list(seeds), "methods": {}}
    methods = rep["methods"]
    maps = {}

    for name in ANCHORS:
        d, secs = run_anchor(name, left, right, cfg)
        filled = fill_holes(d)
        maps[name], maps[name + " filled"] = d, filled
        methods[name] = {**rounded(metrics(d[rows], truth[rows])), "time_s": round(secs, 3)}
        methods[name + " filled"] = rounded(metrics(filled[rows], truth[rows]))

    il, ir = matcher_lines(lp, rp, cfg)
    t0 = time.perf_counter()
    dp_disp, dp_costs = dp_lines(il, ir, cfg, paper_rows)
    maps["dp"] = dp_disp[:, :w]
    methods["dp"] = {**rounded(metrics(maps["dp"][paper_rows], truth[paper_rows])),
                     "time_s": round(time.perf_counter() - t0, 2),
                     "lines": every(rep["lines"]["paper_every"])}
    fit = spline_fit(tp, cfg)[:, :w]
    maps["spline_fit"] = fit
    methods["spline_fit"] = rounded(metrics(fit[rows], truth[rows]))

    for mode, sel in (("segment", rows), ("paper", paper_rows)):
        runs = []
        for s in seeds:
            r, d = run_mode(lp, rp, tp, cfgs[mode], s, sel, dp_costs, w)
            runs.append(r)
            if s == seeds[0]:
                maps[mode] = d
        n_every = rep["lines"]["every" if mode == "segment" else "paper_every"]
        methods[mode] = seeds_summary(runs, every(n_every))

    if with_studies:
        rep["ablations"] = ablations(lp, rp, tp, cfg, dp_costs, seeds[0], rows, paper_rows, w)
        rep["matching_terms"] = matching_terms(lp, rp, tp, cfgs["paper"], step=4 * line_step)

    if out_dir is not None:
        images = Path(out_dir) / "images"
        images.mkdir(parents=True, exist_ok=True)
        vmax = cfg.disp_max
        show = {k: _panel_rows(maps[k], sel) for k, sel in (("segment", rows), ("paper", paper_rows),
                                                             ("dp", paper_rows))}
        panels = [grey_panel(left), colorize(truth, vmax), colorize(maps["StereoBM"], vmax),
                  colorize(maps["StereoSGBM"], vmax), colorize(show["segment"], vmax),
                  colorize(show["paper"], vmax)]
        b2 = {k: methods[k]["bad2"] for k in ("StereoBM", "StereoSGBM", "segment", "paper")}
        paper_every = rep["lines"]["paper_every"]
        titles = [f"{pair.name} left", f"truth 0..{vmax}", f"StereoBM {b2['StereoBM']:.1f}%",
                  f"SGBM {b2['StereoSGBM']:.1f}%", f"segment {b2['segment']:.1f}%",
                  f"paper {b2['paper']:.1f}%" + (f" (1/{paper_every} lines)" if paper_every > 1 else "")]
        picture = strip(panels, titles, columns=3)
        _write_small_png(images / f"eval_{pair.name}.png", picture, min(1.0, PANEL_SIDE / max(w, h)))
        rep["picture"] = f"images/eval_{pair.name}.png"
        if pair.name == "motorcycle":
            panels = [grey_panel(left), colorize(truth, vmax)]
            titles = ["left", "ground truth"]
            for key, title in (("StereoBM", "StereoBM"), ("StereoSGBM", "StereoSGBM"),
                               ("paper", "golden paper"), ("segment", "golden segment"),
                               ("dp", "DP optimum"), ("spline_fit", "spline fit to truth")):
                panels.append(colorize(show.get(key, maps[key]), vmax))
                sparse = key in ("paper", "dp") and paper_every > 1
                titles.append(title + (f" (1/{paper_every} lines)" if sparse else ""))
            write_png(str(images / "compare.png"), strip(panels, titles, columns=4), scale=0.6)
    rep["time_s"] = round(time.perf_counter() - t_start, 1)
    return rep


def _work(pair: Pair) -> float:
    """A pair's rough cost (pixels x range squared, the DP's), to start the longest first."""
    if pair.folder is None:
        return 640 * 480 * 52 ** 2 * 2.0  # the ablations and matching terms on top
    f = Path(pair.folder) / "gt_left.npy"
    t = np.load(f, mmap_mode="r")
    return float(t.size) * float(np.nanmax(np.where(np.isfinite(t), t, np.nan))) ** 2


def _progress_line(rep: dict, done: int, total: int) -> str:
    m = rep["methods"]
    return (f"evaluate: [{done}/{total}] {rep['name']} {rep['size'][0]}x{rep['size'][1]} "
            f"0..{rep['range'][1]} in {rep['time_s']:.0f} s: bad-2 StereoBM {m['StereoBM']['bad2']}, "
            f"SGBM {m['StereoSGBM']['bad2']} (filled {m['StereoSGBM filled']['bad2']}), "
            f"segment {m['segment']['bad2']}, paper {m['paper']['bad2']}, DP {m['dp']['bad2']}")


def evaluate_pairs(pairs: list[Pair], out_dir: str | None, jobs: int | None = None, seeds=(0, 1, 2),
                   line_step: int = 1, log=print, overrides: dict | None = None) -> list[dict]:
    """Every pair through :func:`evaluate_pair`, ``jobs`` at a time in separate processes (default
    one per core), longest first; a line per finished pair goes to ``log``. The reports come back in
    the order of ``pairs``."""
    jobs = max(1, min(jobs or os.cpu_count() or 1, len(pairs)))
    order = sorted(range(len(pairs)), key=lambda k: -_work(pairs[k]))
    reports = [None] * len(pairs)
    args = dict(out_dir=out_dir, seeds=tuple(seeds), line_step=line_step, overrides=overrides)
    log(f"evaluate: {len(pairs)} pairs on {jobs} process{'es' if jobs > 1 else ''}")
    if jobs == 1:
        for done, k in enumerate(order, 1):
            reports[k] = evaluate_pair(pairs[k], **args)
            log(_progress_line(reports[k], done, len(pairs)))
        return reports
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        futures = {pool.submit(evaluate_pair, pairs[k], **args): k for k in order}
        for done, fut in enumerate(as_completed(futures), 1):
            k = futures[fut]
            reports[k] = fut.result()
            log(_progress_line(reports[k], done, len(pairs)))
    return reports


def summarize(reports: list[dict], wall_s: float | None = None, jobs: int | None = None) -> dict:
    """The whole report: the pairs, the mean of every method over them, and the rules."""
    mean = {}
    for key, _ in METHODS:
        rows = [r["methods"][key] for r in reports]
        mean[key] = {k: round(float(np.mean([x[k] for x in rows])), 2)
                     for k in ("bad1", "bad2", "bad4", "mae", "density")}
    wins = sum(r["methods"]["segment"]["bad2"] <= r["methods"]["StereoSGBM"]["bad2"] for r in reports)
    rep = {
        "range_rule": f"disp_min 0, disp_max = ceil of the {RANGE_QUANTILE} quantile of the pair's known "
                      f"true disparities, capped at 127 (8-bit genes)",
        "counting": "every pixel with known ground truth; a pixel without an estimate is bad; MAE over "
                    "the pixels with an estimate",
        "seeds": reports[0]["seeds"],
        "pairs": reports,
        "mean": mean,
        "segment_at_or_below_sgbm": [wins, len(reports)],
    }
    for r in reports:
        for k in ("ablations", "matching_terms"):
            if k in r:
                rep[k] = {"pair": r["name"], "rows": r.pop(k)}
    if wall_s is not None:
        rep["wall_time_s"] = round(wall_s)
        rep["jobs"] = jobs
    return rep


def table(rows, cols, heads) -> str:
    lines = ["| " + " | ".join(heads) + " |", "| " + " | ".join("---" for _ in heads) + " |"]
    for r in rows:
        lines.append("| " + " | ".join(str(r.get(c, "")) for c in cols) + " |")
    return "\n".join(lines)


def every(n: int) -> str:
    """'every line', 'every 4th line', 'every 32nd line'."""
    if n == 1:
        return "every line"
    suffix = "th" if 10 <= n % 100 < 20 else {1: "st", 2: "nd", 3: "rd"}.get(n % 10, "th")
    return f"every {n}{suffix} line"


def _pair_label(r: dict) -> str:
    return f"{r['name']} ({r['size'][0]}x{r['size'][1]}, 0..{r['range'][1]})"


def bad2_table(rep: dict, names: dict | None = None) -> str:
    """Bad-2 % per pair and method, the mean over the pairs last."""
    cols = ["StereoBM", "StereoSGBM", "StereoSGBM filled", "segment", "paper", "dp"]
    names = names or {}
    heads = ["pair (size, range)"] + [names.get(c, c) for c in cols]
    rows = [{"pair": _pair_label(r), **{c: f"{r['methods'][c]['bad2']:.1f}" for c in cols}}
            for r in rep["pairs"]]
    rows.append({"pair": f"**mean of {len(rep['pairs'])} pairs**",
                 **{c: f"**{rep['mean'][c]['bad2']:.1f}**" for c in cols}})
    return table(rows, ["pair"] + cols, heads)


README_BEGIN = "<!-- evaluate:begin (generated by make evaluate from docs/evaluation.json) -->"
README_END = "<!-- evaluate:end -->"

README_NAMES = {"StereoBM": "OpenCV StereoBM", "StereoSGBM": "OpenCV SGBM, holes bad",
                "StereoSGBM filled": "SGBM, holes filled", "segment": "**segment GA** (recommended)",
                "paper": "paper's GA", "dp": "DP optimum (reference)"}


def readme_table(rep: dict) -> str:
    """The README's accuracy table: bad-2 % of every method on every pair, the mean, and a note."""
    first = rep["pairs"][0]
    paper_every = first["lines"]["paper_every"]
    wins, n = rep["segment_at_or_below_sgbm"]
    note = (f"Bad-2 % (lower is better), mean of {len(rep['seeds'])} seeds for the GA modes. The paper's GA "
            f"and the DP optimum are evaluated on {every(paper_every)}, everything else on "
            f"{every(first['lines']['every'])}. "
            f"The segment GA is at or below SGBM (holes bad) on {wins} of {n} pairs.")
    return bad2_table(rep, README_NAMES) + "\n\n" + note


def update_readme(path: Path, rep: dict) -> None:
    """Replace the block between the README's evaluate marks with the table of ``rep``."""
    text = path.read_text()
    start, end = text.find(README_BEGIN), text.find(README_END)
    if start < 0 or end < start:
        raise SystemExit(f"evaluate: {path} has no '{README_BEGIN}' ... '{README_END}' block")
    path.write_text(text[:start] + README_BEGIN + "\n" + readme_table(rep) + "\n" + text[end:])
    print(f"evaluate: rewrote the accuracy table in {path}")


def _pair_section(r: dict) -> list[str]:
    m = r["methods"]
    rows = []
    for key, name in METHODS:
        x = m[key]
        rows.append({**x, "method": name, "lines": x.get("lines", every(r["lines"]["every"])),
                     "work": f"{x['work_pct']:.0f} %" if "work_pct" in x else "-",
                     "time_s": x.get("time_s", "-")})
    cols = ["method", "lines", "bad1", "bad2", "bad2_spread", "bad4", "mae", "density", "work", "time_s"]
    heads = ["method", "lines", "bad-1 %", "bad-2 %", "bad-2 over seeds", "bad-4 %", "MAE px", "density %",
             "work (of the paper's budget)", "time s"]
    seg, pap = m["segment"], m["paper"]
    gap = (f"The segment GA's cost is a median {seg['cost_gap_median_pct']} % above the exact optimum "
           f"of its own cost (a coupled line's given its seed) ({seg['lines_at_optimum_pct']} % of its "
           f"lines at the optimum, bad-2 {seg['bad2'] - m['dp']['bad2']:+.2f} points from the DP row's, "
           f"which has no coupling); the paper GA's "
           f"{pap['cost_gap_median_pct']} % ({pap['lines_at_optimum_pct']} %, "
           f"{pap['bad2'] - m['dp']['bad2']:+.2f} points).")
    out = [f"### {r['name']}", "",
           f"{r['source']}; {r['size'][0]}x{r['size'][1]}"
           + (f", matched at width {r['matched_width']} (padded, the maps cropped back)"
              if r["matched_width"] != r["size"][0] else "")
           + f"; range 0..{r['range'][1]}; {r['time_s']:.0f} s.", "",
           table(rows, cols, heads), "", gap, ""]
    if "picture" in r:
        out += [f"![{r['name']}: left, truth, StereoBM, SGBM, segment, paper]({r['picture']})", ""]
    return out


def ga_study_table(run: dict, sgbm: dict) -> list[str]:
    """A run of the segment GA itself (``scripts/ga_study.py``, kept in ``docs/cost_study.json`` with
    ``"kind": "ga"``): bad-2 % per pair of each variant, the mean, and the pairs at or below SGBM."""
    names = [p["name"] for p in run["pairs"]]
    heads = ["segment GA variant"] + names + ["mean", "<= SGBM", "generations (mean)"]
    rows = []
    for v in run["variants"]:
        vals = [p[v["name"]]["bad2"] for p in run["pairs"]]
        gens = [p[v["name"]].get("gens") for p in run["pairs"]]
        wins = sum(x <= sgbm[n] for x, n in zip(vals, names) if n in sgbm)
        row = {"segment GA variant": v["desc"], "mean": f"{np.mean(vals):.2f}",
               "<= SGBM": f"{wins} of {len(vals)}",
               "generations (mean)": f"{np.mean(gens):.2f}" if None not in gens else "-"}
        row.update({n: f"{x:.1f}" for n, x in zip(names, vals)})
        rows.append(row)
    return [f"The segment GA itself (golden model, every line, frame seed {run['seed']}; "
            f"`{run['command']}`):", "", table(rows, heads, heads), ""]


def cost_study_section(study: list, rep: dict) -> list[str]:
    """The cost study (``scripts/cost_study.py``, ``docs/cost_study.json``): bad-2 of the exact
    optimum (DP) of each candidate cost on every pair, against SGBM with its holes counted as bad."""
    sgbm = {r["name"]: r["methods"]["StereoSGBM"]["bad2"] for r in rep["pairs"]}
    out = ["## Cost study: the exact optimum of candidate costs (issue 19)", "",
           "`scripts/cost_study.py` (the commands are in `docs/cost_study.json`): every pair at its fitted "
           "range, the exact optimum (DP over the same linear spline, `golden/dp.py`) of each candidate "
           "cost, so the best any search could do with it. A coupled cost adds per gene "
           "min(lambda x abs(d_i - p_i), cap), p the previous line's optimum (lines top to bottom, so each "
           "setting is a chain of lines, as the hardware runs it). Bad-2 %; the last column counts the "
           "pairs at or below SGBM with its holes counted as bad (this report's).", ""]
    for run in study:
        if run.get("kind") == "ga":
            out += ga_study_table(run, sgbm)
            continue
        names = [p["name"] for p in run["pairs"]]
        heads = ["cost", "coupling"] + names + ["mean", "<= SGBM"]
        rows = []
        for t in run["terms"]:
            for key in run["pairs"][0]["terms"][t["name"]]:
                a, c = key.split("/")
                vals = [p["terms"][t["name"]][key] for p in run["pairs"]]
                wins = sum(v <= sgbm[n] for v, n in zip(vals, names) if n in sgbm)
                row = {"cost": t["desc"], "coupling": "none" if a == "0" else f"min({a} x abs(d - p), {c})",
                       "mean": f"{np.mean(vals):.2f}", "<= SGBM": f"{wins} of {len(vals)}"}
                row.update({n: f"{v:.1f}" for n, v in zip(names, vals)})
                rows.append(row)
        out += [f"On {every(run['step'])}:", "", table(rows, heads, heads), ""]
    return out


def render(rep: dict, study: list | None = None) -> str:
    """docs/evaluation.md (with the cost study ``study`` when given)."""
    n = len(rep["pairs"])
    first = rep["pairs"][0]
    parts = ["# Accuracy on the development pairs", "",
             f"Generated by `make evaluate` (`accuracy/evaluate.py`) from the {n} development pairs: the "
             "Middlebury 2014 motorcycle pair (scikit-image's copy) at 640x480, and the pairs of "
             "`../shared/data/middlebury` at their native sizes (a width that is not a whole number of "
             "20-pixel spacings is padded at the right edge and the maps cropped back).", "",
             f"* **Range**: {rep['range_rule']}; the same for every pair, never set by hand. Both GA modes, "
             "the DP, StereoBM and SGBM (numDisparities the multiple of 16 that covers it) search it.",
             f"* **Counting**: {rep['counting']}. StereoBM and SGBM are reported with their holes counted "
             "as bad and with the holes filled from the background side along each line (each hole takes "
             "the smaller of the disparities of its nearest estimated neighbours to the left and right).",
             f"* **Lines**: the segment GA, the anchors and the spline fit on "
             f"{every(first['lines']['every'])}; the paper's GA (its fixed 100 generations make it the "
             f"slowest) and the DP optimum (its work grows with the square of the range) on "
             f"{every(first['lines']['paper_every'])}, where the segment GA's distance to the optimum is "
             f"measured too. GA modes: the mean of seeds "
             f"{', '.join(map(str, rep['seeds']))}.",
             "* **Work**: the fitness evaluations per line against the paper's budget (10 citizens x 100 "
             "generations). Times are the golden model's (numpy) on this machine, one process per pair.",
             ""]
    if "wall_time_s" in rep:
        parts += [f"`make evaluate` took {rep['wall_time_s'] / 60:.1f} minutes on {rep['jobs']} processes.",
                  ""]
    wins, total = rep["segment_at_or_below_sgbm"]
    parts += ["## Bad-2 % per pair", "", bad2_table(rep, README_NAMES), "",
              f"The segment GA is at or below SGBM with holes counted as bad on {wins} of {total} pairs.", "",
              "Mean over the pairs of every figure:", ""]
    mrows = [{"method": name, **rep["mean"][key]} for key, name in METHODS]
    parts += [table(mrows, ["method", "bad1", "bad2", "bad4", "mae", "density"],
                    ["method", "bad-1 %", "bad-2 %", "bad-4 %", "MAE px", "density %"]), "",
              "## Every pair", ""]
    for r in rep["pairs"]:
        parts += _pair_section(r)
    if "ablations" in rep:
        a = rep["ablations"]
        parts += ["## Ablations of the segment GA", "",
                  f"On the {a['pair']} pair only (seed {rep['seeds'][0]}; every row changes one thing "
                  "from the recommended mode, except where it says otherwise; each against the exact "
                  "optimum of its own cost):", "",
                  table(a["rows"], ["variant", "what", "bad2", "mae", "cost_gap_median_pct", "work_pct",
                                    "generations_mean"],
                        ["variant", "what", "bad-2 %", "MAE px", "median cost above optimum %",
                         "work (% of the paper's budget)", "generations (mean)"]), ""]
    if "matching_terms" in rep:
        t = rep["matching_terms"]
        parts += ["## Matching terms", "",
                  f"On the {t['pair']} pair only: the exact optimum of the spline cost by DP on every 4th "
                  "line, so the best any search could do with that term:", "",
                  table(t["rows"], ["term", "w2=w3", "bad1", "bad2", "bad4", "mae"],
                        ["matching term", "w2 = w3", "bad-1 %", "bad-2 %", "bad-4 %", "MAE px"]), ""]
    if study:
        parts += cost_study_section(study, rep)
    return "\n".join(parts).rstrip() + "\n"


def write_report(out_dir: str, rep: dict, readme: str | None = None) -> None:
    """docs/evaluation.json and docs/evaluation.md into ``out_dir``, and the README's table."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / "evaluation.json").write_text(json.dumps(rep, indent=2) + "\n")
    study_file = out / "cost_study.json"
    study = json.loads(study_file.read_text()) if study_file.is_file() else None
    (out / "evaluation.md").write_text(render(rep, study))
    if readme:
        update_readme(Path(readme), rep)


def main_error(message: str) -> None:
    """A one-line error of ``make evaluate`` on stderr, exit status 2."""
    print(f"evaluate: error: {message}", file=sys.stderr)
    raise SystemExit(2)
