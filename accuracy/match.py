"""``seeing-eye match``: a stereo pair through the golden model, with pictures and a report.

The command-line layer (:mod:`sim.cli`) only parses arguments; the work and every check of the
user's input are here, so scripts and tests call the same code.
"""

from __future__ import annotations

import json
import os
import shutil
import sys
import tempfile
import time
from contextlib import contextmanager

import numpy as np

from .anchors import ANCHORS, run_anchor
from .config import MODES, Config, ConfigError, preset
from .frame import match_frame
from .images import colorize, grey_panel, strip, write_png
from .io import InputError, demo_pair, fit_pair, load_image, load_truth
from .metrics import metrics

__all__ = ["parse_lines", "parse_mode", "output_folder", "load_inputs", "run_match", "progress_bar"]


def parse_lines(text: str | None, height: int) -> range:
    """``START:STOP:STEP`` (Python slice rules, each part optional) -> the selected line indices."""
    if text is None:
        return range(height)
    parts = text.split(":")
    if len(parts) > 3:
        raise InputError(f"--lines {text!r}: expected START:STOP:STEP")
    try:
        nums = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise InputError(f"--lines {text!r}: START, STOP and STEP must be integers") from None
    start, stop, stp = (nums + [None, None, None])[:3]
    if len(parts) == 1:
        stop = start + 1 if start is not None else None
    start = 0 if start is None else start
    stop = height if stop is None else stop
    stp = 1 if stp is None else stp
    if stp < 1:
        raise InputError(f"--lines {text!r}: STEP must be at least 1")
    if not (0 <= start < height) or not (start < stop <= height):
        raise InputError(f"--lines {text!r}: need 0 <= START < STOP <= {height} (the image height)")
    return range(start, stop, stp)


def parse_mode(mode: str, **overrides) -> Config:
    try:
        return preset(mode, **overrides)
    except ConfigError as exc:
        raise InputError(str(exc)) from None


@contextmanager
def output_folder(path: str):
    """Yield a staging folder; on success move its files into ``path``, on failure leave nothing.

    The folder is created (with its parents) if needed; if it cannot be written, InputError.
    """
    created = []
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        created.append(probe)
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise InputError(f"output folder {path}: {probe} is not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        stage = tempfile.mkdtemp(prefix=".seeing-eye-", dir=path)
    except OSError as exc:
        for c in created:
            shutil.rmtree(c, ignore_errors=True)
        raise InputError(f"output folder {path}: cannot write ({exc.strerror or exc})") from None
    ok = False
    try:
        yield stage
        ok = True
    finally:
        if ok:
            for name in sorted(os.listdir(stage)):
                target = os.path.join(path, name)
                if os.path.isdir(target) and not os.path.islink(target):
                    shutil.rmtree(target)  # an output folder of a previous run: replaced whole
                os.replace(os.path.join(stage, name), target)
        shutil.rmtree(stage, ignore_errors=True)
        if not ok:
            for c in created:
                shutil.rmtree(c, ignore_errors=True)


def load_inputs(left: str | None, right: str | None, gt: str | None, cfg: Config):
    """(left, right, truth, info) at the configured size; the demo pair when left is None."""
    if left is None and right is None:
        if gt is not None:
            raise InputError("--gt needs LEFT and RIGHT (the demo pair has its own ground truth)")
        l_img, r_img, truth, note = demo_pair(cfg)
        info = {"input": "demo: Middlebury 2014 motorcycle (scikit-image stereo_motorcycle)"}
    elif left is None or right is None:
        raise InputError("give both LEFT and RIGHT images, or neither for the demo pair")
    else:
        l_img = load_image(left, "left image")
        r_img = load_image(right, "right image")
        truth = load_truth(gt) if gt else None
        l_img, r_img, truth, note = fit_pair(l_img, r_img, truth, cfg,
                                             (f"left image {left}", f"right image {right}",
                                              f"ground truth {gt}"))
        info = {"input": {"left": left, "right": right, "gt": gt}}
    if note:
        info["resized"] = note
    return l_img, r_img, truth, info


def progress_bar(total: int, desc: str):
    """A tqdm bar on stderr; returns a callback(done, total)."""
    from tqdm import tqdm

    bar = tqdm(total=total, desc=desc, unit="line", file=sys.stderr, leave=False,
               disable=os.environ.get("SEEING_EYE_PROGRESS", "1") == "0")
    state = {"n": 0}

    def update(done, _total):
        bar.update(done - state["n"])
        state["n"] = done
        if done >= total:
            bar.close()

    return update


def _stats(values) -> dict:
    v = np.asarray(values)
    return {"min": int(v.min()), "median": float(np.median(v)), "max": int(v.max()), "mean": float(v.mean())}


def run_match(left=None, right=None, gt=None, mode="paper", seed=0, lines=None, out="build/match",
              compare=False, cfg: Config | None = None, quiet=False) -> dict:
    """Run the golden model (and with ``compare`` the OpenCV anchors) and write the outputs."""
    cfg = cfg or parse_mode(mode)
    if not 0 <= int(seed) < 2**32:
        raise InputError(f"--seed {seed}: must be 0 .. 2**32 - 1")
    sel = parse_lines(lines, cfg.height)
    l_img, r_img, truth, info = load_inputs(left, right, gt, cfg)
    with output_folder(out) as stage:
        res = match_frame(l_img, r_img, cfg, int(seed), np.array(sel),
                          progress=None if quiet else progress_bar(len(sel), f"golden {cfg.mode}"))
        disp = res.disparity
        np.save(os.path.join(stage, "disparity.npy"), disp)
        write_png(os.path.join(stage, "disparity.png"), colorize(disp, cfg.disp_max))
        pix = res.per_line("evaluations") * cfg.width
        report = {
            "mode": cfg.mode, "seed": int(seed), "width": cfg.width, "height": cfg.height,
            "lines": {"selection": lines or f"0:{cfg.height}:1", "count": len(sel)},
            "grid": "left camera (the matcher runs on the mirrored pair; see golden/frame.py)",
            "time_s": round(res.time_s, 3),
            "generations": _stats(res.per_line("generations")),
            "pixel_evaluations": {"total": int(pix.sum()),
                                  "per_frame_equivalent": int(pix.mean() * cfg.height),
                                  "paper_budget_per_frame": cfg.budget_pixel_evaluations},
            "random_bytes_per_line": _stats(res.per_line("bytes_consumed")),
            "config": cfg.describe(),
            **info,
        }
        rows = np.array(sel)
        if truth is not None:
            report["metrics"] = metrics(disp[rows], truth[rows])
        if compare:
            report["compare"] = _compare(stage, l_img, r_img, truth, rows, cfg, disp, res.time_s, int(seed))
        with open(os.path.join(stage, "report.json"), "w") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    return report


def _compare(stage, l_img, r_img, truth, rows, cfg, disp, disp_time, seed) -> list:
    """Anchors and the other named modes on the same pair: table files and a side-by-side PNG."""
    entries = []
    maps = {}
    for name in ANCHORS:
        d, secs = run_anchor(name, l_img, r_img, cfg)
        maps[name] = d
        entries.append({"method": name, "time_s": round(secs, 3)})
    for mode in MODES:
        if mode == cfg.mode:
            d, secs = disp, disp_time
        else:
            t0 = time.perf_counter()
            d = match_frame(l_img, r_img, preset(mode), seed, rows).disparity
            secs = time.perf_counter() - t0
        maps[f"golden {mode}"] = d
        entries.append({"method": f"golden {mode}", "time_s": round(secs, 3)})
    for e in entries:
        d = maps[e["method"]]
        if truth is not None:
            e.update({k: round(v, 2) for k, v in metrics(d[rows], truth[rows]).items()})
    panels = [grey_panel(l_img)]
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
