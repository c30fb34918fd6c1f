"""One stereo pair through the golden model: the disparity map, its pictures and a report, and with
``compare`` the OpenCV anchors and every other mode on the same pair.

The command line (:mod:`cli.match`) checks the user's input and stages the output folder; the work
is here, so scripts and tests call the same code.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np

from golden.config import MODES, Config, preset
from golden.frame import match_frame

from .anchors import ANCHORS, run_anchor
from .metrics import metrics
from .pictures import colorize, grey_panel, strip, write_png

__all__ = ["match_pair", "stats", "range_note", "input_notes"]


def stats(values) -> dict:
    """min, median, max and mean of per-line counts."""
    v = np.asarray(values)
    return {"min": int(v.min()), "median": float(np.median(v)), "max": int(v.max()), "mean": float(v.mean())}


def input_notes(info: dict) -> list[str]:
    """What was done to the input before matching (rectified, resized, padded), one line each."""
    return [info[k] for k in ("rectified", "resized", "padded") if k in info]


def range_note(disparity: np.ndarray, cfg: Config, share: float = 0.03) -> str | None:
    """One line when the map piles up at the top of the disparity range (a scene nearer than the
    range allows): more than ``share`` of the estimated pixels within one pixel of ``disp_max``.
    It suggests a range half as wide again, within what the genes hold."""
    d = disparity[np.isfinite(disparity)]
    if d.size == 0:
        return None
    top = float(np.mean(d >= cfg.disp_max - 1))
    if top <= share:
        return None
    limit = (1 << (cfg.gene_bits - 1)) - 1
    wider = min(limit, cfg.disp_max + max(8, (cfg.disp_levels + 1) // 2))
    if wider <= cfg.disp_max:
        return (f"{top * 100:.0f} % of the map lies at the top of the range (disp_max {cfg.disp_max}, "
                f"the most {cfg.gene_bits}-bit genes hold); the scene may be nearer than the range allows: "
                f"try --resize to a smaller size or --set gene_bits={cfg.gene_bits + 1}")
    return (f"{top * 100:.0f} % of the map lies at the top of the range (disp_max {cfg.disp_max}); the "
            f"scene may be nearer than the range allows: try --set disp_max={wider}")


def match_pair(l_img, r_img, truth, cfg: Config, seed: int, sel: range, stage: str, selection: str,
               info: dict, compare: bool = False, progress=None, image_width: int | None = None) -> dict:
    """Match the lines ``sel`` of a pair (at the configured size) and write ``disparity.npy``,
    ``disparity.png`` and ``report.json`` (with ``compare`` also ``compare.md`` and ``compare.png``)
    into the folder ``stage``; returns the report. ``selection`` is the lines as the user gave them.
    ``image_width`` (default the configured width) crops the map of a padded pair to the input's grid."""
    res = match_frame(l_img, r_img, cfg, int(seed), np.array(sel), progress=progress)
    w = cfg.width if image_width is None else image_width
    disp = res.disparity[:, :w]
    truth = None if truth is None else truth[:, :w]
    np.save(os.path.join(stage, "disparity.npy"), disp)
    write_png(os.path.join(stage, "disparity.png"), colorize(disp, cfg.disp_max))
    pix = res.per_line("evaluations") * cfg.width
    notes = input_notes(info)
    note = range_note(disp[np.array(sel)], cfg)
    if note:
        notes.append(note)
    report = {
        "mode": cfg.mode, "seed": int(seed), "width": w, "height": cfg.height, "matcher_width": cfg.width,
        "lines": {"selection": selection, "count": len(sel)},
        "grid": "left camera (the matcher runs on the mirrored pair; see golden/frame.py)",
        "time_s": round(res.time_s, 3),
        "generations": stats(res.per_line("generations")),
        "pixel_evaluations": {"total": int(pix.sum()),
                              "per_frame_equivalent": int(pix.mean() * cfg.height),
                              "paper_budget_per_frame": cfg.budget_pixel_evaluations},
        "random_bytes_per_line": stats(res.per_line("bytes_consumed")),
        "config": cfg.describe(),
        "notes": notes,
        **info,
    }
    rows = np.array(sel)
    if truth is not None:
        report["metrics"] = metrics(disp[rows], truth[rows])
    if compare:
        report["compare"] = _compare(stage, l_img, r_img, truth, rows, cfg, disp, res.time_s, int(seed), w)
    with open(os.path.join(stage, "report.json"), "w") as f:
        json.dump(report, f, indent=2)
        f.write("\n")
    return report


def _compare(stage, l_img, r_img, truth, rows, cfg, disp, disp_time, seed, w) -> list:
    """Anchors and the other named modes on the same pair: table files and a side-by-side PNG."""
    entries = []
    maps = {}
    for name in ANCHORS:
        d, secs = run_anchor(name, l_img, r_img, cfg)
        maps[name] = d[:, :w]
        entries.append({"method": name, "time_s": round(secs, 3)})
    for mode in MODES:
        if mode == cfg.mode:
            d, secs = disp, disp_time
        else:
            t0 = time.perf_counter()
            other = preset(mode, **{k: getattr(cfg, k) for k in ("width", "height", "disp_min", "disp_max")})
            d = match_frame(l_img, r_img, other, seed, rows).disparity[:, :w]
            secs = time.perf_counter() - t0
        maps[f"golden {mode}"] = d
        entries.append({"method": f"golden {mode}", "time_s": round(secs, 3)})
    for e in entries:
        d = maps[e["method"]]
        if truth is not None:
            e.update({k: round(v, 2) for k, v in metrics(d[rows], truth[rows]).items()})
    panels = [grey_panel(l_img[:, :w])]
    titles = ["left"]
    if truth is not None:
        panels.append(colorize(truth, cfg.disp_max))
        titles.append("ground truth")
    for name, d in maps.items():
        shown = np.full_like(d, np.nan)
        shown[rows] = d[rows]
        panels.append(colorize(shown, cfg.disp_max))
        titles.append(name)
    write_png(os.path.join(stage, "compare.png"), strip(panels, titles, columns=3))
    lines = ["| method | bad1 % | bad2 % | bad4 % | MAE px | density % | time s |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    for e in entries:
        cells = [e["method"]] + [str(e.get(k, "-")) for k in ("bad1", "bad2", "bad4", "mae", "density")]
        cells.append(str(e["time_s"]))
        lines.append("| " + " | ".join(cells) + " |")
    with open(os.path.join(stage, "compare.md"), "w") as f:
        f.write("\n".join(lines) + "\n")
    return entries
