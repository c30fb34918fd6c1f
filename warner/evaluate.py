"""Evaluation of the warning chain on generated scenes with ground truth (``seeing-eye warn --evaluate``).

Every scene of :data:`warner.scenes.SCENES` is rendered at each frame rate, matched by each matcher,
and run through detection, tracking and the warning policy; the warnings are then held against the
scene's hazard tracks. Definitions (per in-path hazard, i.e. not the walls beside the path):

* a warning is *on* a hazard when its track's latest region has at least 30 % of its pixels on the
  hazard's surfaces (the renderer's surface ids); any other warning is a *false warning*;
* **warned >= 2 s**: the warning on the hazard that lasts to the end of the sequence (gaps of up to
  0.3 s bridged, also at the end) began while the true time to impact was at least 2 s (the sequence
  ends at 0.5 s before impact); the true TTI at that onset is the *lead time*;
* **TTI error**: |estimated - true| / true over the frames of that warning, pooled, median;
* **side correct**: a warned frame's bearing is right when it has the true bearing's sign, or both lie
  within +-5 degrees of straight ahead;
* **false warnings per minute**: onsets of false-warning runs (gaps up to 0.3 s bridged) per minute of
  sequence, on the clear corridor (the target) and over all scenes;
* **drop-offs / overhangs caught**: warned >= 2 s and with the right kind.

Rendered frames and disparity maps are cached (``cache`` folder), keyed by scene, seed, frame rate,
line step and matcher, so the detector can be re-run without re-matching. ``progress(total, desc)``
(for instance :func:`cli.common.progress_bar`) gives the bars of the rendering and the matching.
"""

from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass

import numpy as np

from accuracy.anchors import run_anchor
from golden.config import preset
from golden.frame import match_frame

from .camera import Camera
from .obstacles import DetectorParams
from .scenes import SCENES, make_scene, render, truth
from .warning import WarningChain

__all__ = ["EVAL_SCENES", "EVAL_FPS", "MATCHERS", "Sequence", "load_sequence", "disparity_maps", "run_chain",
           "score", "evaluate", "match_rows", "summary_table", "detail_table", "tag"]

EVAL_SCENES = tuple(SCENES)
EVAL_FPS = (10.0, 30.0)
#: Sequence lengths other than the scene's own: the clear corridor is 20 s at 10 fps but 10 s at
#: 30 fps (900 golden-model frames would take hours on the project's 2-core machines).
EVAL_DURATIONS = {("corridor", 30.0): 10.0}
MATCHERS = ("paper", "segment", "bm", "sgbm", "truth")
GAP_S = 0.3
LEAD_S = 2.0


class _NoBar:
    """What ``progress`` returns when no bar is wanted."""

    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def _no_bar(total, desc, unit="frame"):
    return _NoBar()


@dataclass
class Sequence:
    scene: object
    rows: np.ndarray
    left: np.ndarray
    right: np.ndarray
    gt: np.ndarray
    ids: np.ndarray
    truth: list

    @property
    def key(self) -> str:
        s = self.scene
        return f"{s.name}-s{s.seed}-f{s.fps:g}-r{len(self.rows)}"


def _seq_seed(seed: int, fps_index: int) -> int:
    return int(seed) * 10 + fps_index


def load_sequence(name: str, seed: int, fps: float, line_step: int, cache: str | None = None,
                  camera: Camera | None = None, max_frames: int | None = None,
                  duration_s: float | None = None, progress=None) -> Sequence:
    """Render (or load from ``cache``) every frame of a scene, rows ``0, line_step, ...`` only."""
    scene = make_scene(name, seed, fps, camera=camera, duration_s=duration_s)
    cam = scene.camera
    rows = np.arange(0, cam.height, line_step)
    n = scene.n_frames if max_frames is None else min(scene.n_frames, max_frames)
    path = None
    if cache:
        os.makedirs(cache, exist_ok=True)
        key = f"{name}-s{seed}-f{fps:g}-r{line_step}-{cam.width}x{cam.height}-n{n}"
        path = os.path.join(cache, f"frames-{key}.npz")
        if os.path.exists(path):
            with np.load(path) as z:
                return Sequence(scene, rows, z["left"], z["right"], z["gt"].astype(np.float32), z["ids"],
                                json.loads(str(z["truth"])))
    L = np.zeros((n, len(rows), cam.width), np.uint8)
    R = np.zeros_like(L)
    G = np.zeros((n, len(rows), cam.width), np.float32)
    ids = np.zeros((n, len(rows), cam.width), np.int16)
    tr = []
    bar = (progress or _no_bar)(n, f"render {name} {fps:g} fps", unit="frame")
    for k in range(n):
        fr = render(scene, k, rows)
        L[k], R[k], G[k], ids[k] = fr.left, fr.right, fr.disparity, fr.ids
        tr.append(truth(scene, k, fr.ids))
        bar.update()
    bar.close()
    if path:
        np.savez(path + ".tmp.npz", left=L, right=R, gt=G.astype(np.float16), ids=ids, truth=json.dumps(tr))
        os.replace(path + ".tmp.npz", path)
    return Sequence(scene, rows, L, R, G, ids, tr)


def match_rows(left, right, rows, cam: Camera, matcher: str, frame_seed: int):
    """Disparity of the given rows of a pair (arrays hold those rows only), float32 with NaN."""
    if matcher in ("paper", "segment"):
        cfg = preset(matcher, width=cam.width, height=cam.height)
        full_l = np.zeros((cam.height, cam.width), np.uint8)
        full_r = np.zeros_like(full_l)
        full_l[rows], full_r[rows] = left, right
        return match_frame(full_l, full_r, cfg, frame_seed, rows).disparity[rows]
    if matcher in ("bm", "sgbm"):
        cfg = preset("paper", width=cam.width, height=cam.height)
        name = {"bm": "StereoBM", "sgbm": "StereoSGBM"}[matcher]
        return run_anchor(name, np.ascontiguousarray(left), np.ascontiguousarray(right), cfg)[0]
    raise ValueError(f"unknown matcher {matcher!r}; matchers are {', '.join(MATCHERS)}")


def disparity_maps(seq: Sequence, matcher: str, cache: str | None = None, progress=None):
    """(maps (n, rows, W) float32, matcher seconds per frame) of a sequence, cached."""
    if matcher == "truth":
        g = seq.gt.astype(np.float32).copy()
        g[g <= 0] = np.nan
        return g, 0.0
    path = None
    if cache:
        path = os.path.join(cache, f"disp-{seq.key}-{seq.scene.camera.width}-n{len(seq.left)}-{matcher}.npz")
        if os.path.exists(path):
            with np.load(path) as z:
                return z["disparity"].astype(np.float32), float(z["seconds"])
    out = np.zeros(seq.gt.shape, np.float32)
    bar = (progress or _no_bar)(len(seq.left), f"{matcher} {seq.scene.name} {seq.scene.fps:g} fps",
                                unit="frame")
    t0 = time.perf_counter()
    for k in range(len(seq.left)):
        out[k] = match_rows(seq.left[k], seq.right[k], seq.rows, seq.scene.camera, matcher, k)
        bar.update()
    bar.close()
    secs = (time.perf_counter() - t0) / max(1, len(seq.left))
    if path:
        np.savez(path + ".tmp.npz", disparity=out.astype(np.float16), seconds=secs)
        os.replace(path + ".tmp.npz", path)
    return out, secs


def tag(seq: Sequence, k: int, fd) -> None:
    """Tag each detection of frame ``k`` with the hazard whose surfaces hold at least 30 % of its
    pixels (in the walking corridor where it reaches into it), or None."""
    ids = seq.ids[k]
    for det in fd.detections:
        sel = fd.labels == det.label
        if det.in_path and fd.corridor is not None and (sel & fd.corridor).any():
            sel = sel & fd.corridor  # what the walker would run into
        got = ids[sel]
        best, share = None, 0.3
        for h in seq.scene.hazards:
            s = float(np.isin(got, h.oids).mean()) if got.size else 0.0
            if s >= share:
                best, share = h.name, s
        det.tag = best


def run_chain(seq: Sequence, maps: np.ndarray, detector: DetectorParams | None = None, policy=None):
    """Per-frame outputs of the warning chain on a sequence's maps, with detections tagged by truth."""
    chain = WarningChain(seq.scene.camera, seq.scene.fps, detector or DetectorParams(),
                         **({"policy": policy} if policy else {}))
    outs = []
    for k in range(len(maps)):
        o = chain.step(maps[k], seq.rows, k / seq.scene.fps, seq.left[k], seq.right[k],
                       tagger=lambda fd, k=k: tag(seq, k, fd))
        outs.append(o)
    return outs


def _runs(flags: np.ndarray, fps: float) -> list:
    """(start, stop) frame runs of True, gaps of up to GAP_S bridged; stop exclusive."""
    idx = np.flatnonzero(flags)
    if not len(idx):
        return []
    gap = int(math.floor(GAP_S * fps + 1e-9))
    runs = []
    a = b = int(idx[0])
    for i in idx[1:]:
        if i - b - 1 <= gap:
            b = int(i)
        else:
            runs.append((a, b + 1))
            a = b = int(i)
    runs.append((a, b + 1))
    return runs


def _side_ok(est: float, true: float) -> bool:
    if abs(true) <= 5 and abs(est) <= 5:
        return True
    return (est > 0) == (true > 0)


def score(seq: Sequence, outs: list) -> dict:
    """Metrics of one sequence (see the module's docstring)."""
    fps = seq.scene.fps
    n = len(outs)
    hazards = [h for h in seq.scene.hazards if h.near is not None and not h.clutter]
    res = {"sequence": seq.key, "scene": seq.scene.name, "fps": fps, "frames": n, "seconds": n / fps,
           "description": seq.scene.description, "hazards": []}
    false_flags = np.zeros(n, bool)
    warned = {h.name: np.zeros(n, bool) for h in hazards}
    best = {h.name: [None] * n for h in hazards}
    for k, o in enumerate(outs):
        tracks = {tr.id: tr for tr in o.tracks}
        for w in o.warning.warnings:
            tr = tracks.get(w.track)
            tag = tr.tag if tr is not None else None
            if tag in warned:
                warned[tag][k] = True
                if best[tag][k] is None or w.tti_s < best[tag][k].tti_s:
                    best[tag][k] = w
            else:
                false_flags[k] = True
    for h in hazards:
        hi = [i for i, hh in enumerate(seq.scene.hazards) if hh.name == h.name][0]
        ttis = np.array([seq.truth[k][hi]["tti_s"] for k in range(n)], dtype=np.float64)
        bearings = np.array([seq.truth[k][hi]["bearing_deg"] for k in range(n)], dtype=np.float64)
        runs = _runs(warned[h.name], fps)
        gap = int(math.floor(GAP_S * fps + 1e-9))
        lead, run = None, None
        if runs and n - runs[-1][1] <= gap:
            run = runs[-1]
            lead = float(ttis[run[0]])
        first = float(ttis[np.flatnonzero(warned[h.name])[0]]) if warned[h.name].any() else None
        errs, sides, kinds = [], [], []
        for k in np.flatnonzero(warned[h.name]):
            w = best[h.name][k]
            if ttis[k] > 0:
                errs.append(abs(w.tti_s - ttis[k]) / ttis[k])
            sides.append(_side_ok(w.bearing_deg, bearings[k]))
            kinds.append(w.kind == h.kind)
        res["hazards"].append({
            "name": h.name, "kind": h.kind, "lead_s": lead, "first_warning_tti_s": first,
            "warned_2s": lead is not None and lead >= LEAD_S,
            "kind_ok": bool(kinds) and float(np.mean(kinds)) >= 0.5,
            "warned_frames": int(warned[h.name].sum()), "tti_errors": [float(e) for e in errs],
            "side_ok": [bool(s) for s in sides]})
    false_runs = _runs(false_flags, fps)
    res["false_warnings"] = len(false_runs)
    res["false_warning_frames"] = int(false_flags.sum())
    res["false_per_min"] = len(false_runs) / (n / fps / 60.0)
    return res


def _pool(results: list) -> dict:
    hz = [h for r in results for h in r["hazards"]]
    errs = [e for h in hz for e in h["tti_errors"]]
    sides = [s for h in hz for s in h["side_ok"]]
    leads = [h["lead_s"] for h in hz if h["lead_s"] is not None]
    corridor = [r for r in results if r["scene"] == "corridor"]
    c_min = sum(r["seconds"] for r in corridor) / 60.0
    a_min = sum(r["seconds"] for r in results) / 60.0
    drops = [h for h in hz if h["kind"] == "drop-off"]
    overs = [h for h in hz if h["kind"] == "overhang"]
    return {
        "in_path": len(hz), "warned_2s": sum(h["warned_2s"] for h in hz),
        "median_lead_s": float(np.median(leads)) if leads else None,
        "median_tti_err": float(np.median(errs)) if errs else None,
        "side_correct": float(np.mean(sides)) if sides else None, "warned_frames": len(sides),
        "corridor_false_per_min": (sum(r["false_warnings"] for r in corridor) / c_min) if c_min else None,
        "corridor_minutes": c_min,
        "all_false_per_min": sum(r["false_warnings"] for r in results) / a_min if a_min else None,
        "drop_offs": f"{sum(h['warned_2s'] and h['kind_ok'] for h in drops)}/{len(drops)}",
        "overhangs": f"{sum(h['warned_2s'] and h['kind_ok'] for h in overs)}/{len(overs)}",
    }


def _fmt(v, spec, none="-"):
    return none if v is None else format(v, spec)


def summary_table(rows: list) -> str:
    head = ("| matcher | detector | fps | in-path warned >= 2 s | median lead s | median TTI error | "
            "side correct | false warnings/min, corridor | false/min, all scenes | drop-offs | overhangs | "
            "matcher s/frame |")
    lines = [head, "|" + " --- |" * 12]
    for r in rows:
        p = r["pooled"]
        lines.append("| " + " | ".join([
            r["matcher"], r["rule"], f"{r['fps']:g}", f"{p['warned_2s']}/{p['in_path']}",
            _fmt(p["median_lead_s"], ".2f"),
            "-" if p["median_tti_err"] is None else f"{100 * p['median_tti_err']:.1f} %",
            "-" if p["side_correct"] is None else f"{100 * p['side_correct']:.1f} % of {p['warned_frames']}",
            _fmt(p["corridor_false_per_min"], ".1f"), _fmt(p["all_false_per_min"], ".1f"),
            p["drop_offs"], p["overhangs"], _fmt(r["seconds_per_frame"], ".2f")]) + " |")
    return "\n".join(lines) + "\n"


def detail_table(rows: list) -> str:
    lines = ["| matcher | detector | sequence | hazard | lead s (2 s needed) | warned frames | "
             "TTI error median % | side correct % | false warnings |", "|" + " --- |" * 9]
    for r in rows:
        for s in r["sequences"]:
            hz = s["hazards"] or [None]
            for h in hz:
                if h is None:
                    cells = ["-", "-", "-", "-", "-"]
                else:
                    e = h["tti_errors"]
                    cells = [h["name"] + ("" if h["kind_ok"] or not h["warned_frames"] else " (wrong kind)"),
                             _fmt(h["lead_s"], ".2f"), str(h["warned_frames"]),
                             _fmt(100 * float(np.median(e)) if e else None, ".1f"),
                             _fmt(100 * float(np.mean(h["side_ok"])) if h["side_ok"] else None, ".0f")]
                lines.append("| " + " | ".join([r["matcher"], r["rule"], s["sequence"]] + cells
                                               + [f"{s['false_warnings']} in {s['seconds']:.1f} s"]) + " |")
    return "\n".join(lines) + "\n"


def evaluate(matchers=("paper", "segment"), rules=("robust", "paper"), scenes=EVAL_SCENES, fps_list=EVAL_FPS,
             seed: int = 1, line_step: int = 4, cache: str | None = "build/warn-cache", camera=None,
             max_frames: int | None = None, log=print, progress=None) -> list:
    """Run the evaluation; returns one row per (matcher, rule, fps) with pooled and per-sequence results."""
    for m in matchers:
        if m not in MATCHERS:
            raise ValueError(f"unknown matcher {m!r}; matchers are {', '.join(MATCHERS)}")
    out_rows = []
    seqs = []
    for fi, fps in enumerate(fps_list):
        for name in scenes:
            seqs.append((name, _seq_seed(seed, fi), fps))
    per = {}
    for name, s, fps in seqs:
        seq = load_sequence(name, s, fps, line_step, cache, camera, max_frames,
                            EVAL_DURATIONS.get((name, float(fps))), progress=progress)
        for m in matchers:
            maps, secs = disparity_maps(seq, m, cache, progress=progress)
            for rule in rules:
                outs = run_chain(seq, maps, DetectorParams(rule=rule))
                r = score(seq, outs)
                per.setdefault((m, rule, fps), {"secs": [], "seqs": []})
                per[(m, rule, fps)]["seqs"].append(r)
                per[(m, rule, fps)]["secs"].append(secs)
            if log:
                log(f"{seq.key} {m}: {secs:.2f} s/frame")
    for (m, rule, fps), v in per.items():
        out_rows.append({"matcher": m, "rule": rule, "fps": fps,
                         "seconds_per_frame": float(np.mean(v["secs"])),
                         "sequences": v["seqs"], "pooled": _pool(v["seqs"])})
    order = {m: i for i, m in enumerate(matchers)}
    rorder = {r: i for i, r in enumerate(rules)}
    out_rows.sort(key=lambda r: (order[r["matcher"]], rorder[r["rule"]], r["fps"]))
    return out_rows
