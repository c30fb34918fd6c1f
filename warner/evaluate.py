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
* **drop-offs / overhangs caught**: warned >= 2 s and with the right kind;
* **ground error**: per frame |estimated - true| pitch (degrees) and camera height (cm) of the
  ground estimate (:mod:`warner.ground`) against the rendered head pose, median and 95th percentile
  over all frames, and the share of frames whose ground was measured (not a fallback or the prior).

Every scene is run with each head motion of :data:`warner.scenes.HEAD_MOTIONS` (``heads``); the
chain is given the camera's focal length, baseline and image size only, never the head's pose
(``ground="estimate"``), or the default glasses camera's fixed pose (``ground="fixed"``, the warner
before the ground estimate).

Rendered frames and disparity maps are cached (``cache`` folder), keyed by scene, seed, frame rate,
line step and matcher, so the detector can be re-run without re-matching. ``progress(total, desc)``
(for instance :func:`cli.common.progress_bar`) gives the bars of the rendering and the matching.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import time
import uuid
from dataclasses import dataclass

import numpy as np

from accuracy.anchors import run_anchor
from golden.config import Config, preset
from golden.frame import match_frame

from .camera import Camera
from .ground import GroundParams
from .obstacles import DetectorParams
from .scenes import HEAD_MOTIONS, SCENES, head_truth, make_scene, render, truth
from .warning import WarningChain

__all__ = ["EVAL_SCENES", "EVAL_FPS", "EVAL_HEADS", "MATCHERS", "Sequence", "load_sequence", "disparity_maps",
           "run_chain",
           "score", "evaluate", "match_rows", "summary_table", "detail_table", "tag"]

EVAL_SCENES = tuple(SCENES)
EVAL_FPS = (10.0, 30.0)
EVAL_HEADS = tuple(HEAD_MOTIONS)
#: Sequence lengths other than the scene's own: the clear corridor is 20 s at 10 fps but 10 s at
#: 30 fps (900 golden-model frames would take hours on the project's 2-core machines).
EVAL_DURATIONS = {("corridor", 30.0): 10.0}
MATCHERS = ("paper", "segment", "bm", "sgbm", "truth")
GAP_S = 0.3
LEAD_S = 2.0
GROUNDS = ("estimate", "fixed", "true")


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
    heads: list | None = None   # the true ground per frame (warner.scenes.head_truth)

    @property
    def key(self) -> str:
        s = self.scene
        head = f"-{s.head}" if s.head else ""
        return f"{s.name}{head}-s{s.seed}-f{s.fps:g}-r{len(self.rows)}"


def _seq_seed(seed: int, fps_index: int) -> int:
    return int(seed) * 10 + fps_index


def load_sequence(name: str, seed: int, fps: float, line_step: int, cache: str | None = None,
                  camera: Camera | None = None, max_frames: int | None = None,
                  duration_s: float | None = None, head: str | None = None, images: bool = True,
                  progress=None) -> Sequence:
    """Render (or load from ``cache``) every frame of a scene, rows ``0, line_step, ...`` only;
    ``images=False``: the ground truth only (enough for the ``truth`` matcher; left and right None)."""
    scene = make_scene(name, seed, fps, camera=camera, duration_s=duration_s, head=head)
    cam = scene.camera
    rows = np.arange(0, cam.height, line_step)
    n = scene.n_frames if max_frames is None else min(scene.n_frames, max_frames)
    heads = [head_truth(scene, k) for k in range(n)]
    path = None
    if cache:
        os.makedirs(cache, exist_ok=True)
        hk = f"-{head}" if head else ""
        gt = "" if images else "-gt"
        key = f"{name}{hk}-s{seed}-f{fps:g}-r{line_step}-{cam.width}x{cam.height}-n{n}{gt}"
        path = os.path.join(cache, f"frames-{key}.npz")
        if os.path.exists(path):
            with np.load(path) as z:
                lr = (z["left"], z["right"]) if images else (None, None)
                return Sequence(scene, rows, *lr, z["gt"].astype(np.float32), z["ids"],
                                json.loads(str(z["truth"])), heads)
    L = np.zeros((n, len(rows), cam.width), np.uint8)
    R = np.zeros_like(L)
    G = np.zeros((n, len(rows), cam.width), np.float32)
    ids = np.zeros((n, len(rows), cam.width), np.int16)
    tr = []
    bar = (progress or _no_bar)(n, f"render {name} {fps:g} fps", unit="frame")
    for k in range(n):
        fr = render(scene, k, rows, images=images)
        L[k], R[k], G[k], ids[k] = fr.left, fr.right, fr.disparity, fr.ids
        tr.append(truth(scene, k, fr.ids))
        bar.update()
    bar.close()
    if not images:
        L = R = np.zeros((0,), np.uint8)
    G = G.astype(np.float16).astype(np.float32)   # as the cache keeps it: the same results either way
    if path:
        _save_npz(path, left=L, right=R, gt=G.astype(np.float16), ids=ids, truth=json.dumps(tr))
    return Sequence(scene, rows, L if images else None, R if images else None, G, ids, tr, heads)


def _save_npz(path: str, **arrays) -> None:
    """Write a cache file whole or not at all: into a temporary file of its own beside it (two runs
    filling one cache never share it), then renamed into place."""
    tmp = f"{path}.{os.getpid()}-{uuid.uuid4().hex[:8]}.tmp.npz"
    try:
        with open(tmp, "xb") as f:
            np.savez(f, **arrays)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def match_rows(left, right, rows, cam: Camera, matcher: str, frame_seed: int, config: Config | None = None):
    """Disparity of the given rows of a pair (arrays hold those rows only), float32 with NaN.
    ``config`` (default the preset of ``matcher``) is the golden matcher's configuration and gives the
    OpenCV matchers their range; its size is the camera's."""
    if matcher in ("paper", "segment"):
        cfg = dataclasses.replace(config or preset(matcher), width=cam.width, height=cam.height)
        full_l = np.zeros((cam.height, cam.width), np.uint8)
        full_r = np.zeros_like(full_l)
        full_l[rows], full_r[rows] = left, right
        return match_frame(full_l, full_r, cfg, frame_seed, rows).disparity[rows]
    if matcher in ("bm", "sgbm"):
        cfg = config or preset("paper")  # the range only; OpenCV takes any width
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
    if seq.left is None:
        raise ValueError(f"the {matcher!r} matcher needs the images: load the sequence with images=True")
    out = np.zeros(seq.gt.shape, np.float32)
    bar = (progress or _no_bar)(len(seq.left), f"{matcher} {seq.scene.name} {seq.scene.fps:g} fps",
                                unit="frame")
    t0 = time.perf_counter()
    for k in range(len(seq.left)):
        out[k] = match_rows(seq.left[k], seq.right[k], seq.rows, seq.scene.camera, matcher, k)
        bar.update()
    bar.close()
    secs = (time.perf_counter() - t0) / max(1, len(seq.left))
    # rounded as the cache keeps them, so the run that fills the cache and every later run that
    # reads it score the same maps
    out = out.astype(np.float16)
    if path:
        _save_npz(path, disparity=out, seconds=secs)
    return out.astype(np.float32), secs


def tag(seq: Sequence, k: int, fd) -> None:
    """Tag each detection of frame ``k`` with the hazard whose surfaces hold at least 30 % of its
    pixels (in the walking corridor where it reaches into it), or None."""
    ids = seq.ids[k]
    labels, corridor = fd.full("labels"), fd.full("corridor")
    for det in fd.detections:
        sel = labels == det.label
        if det.in_path and corridor is not None and (sel & corridor).any():
            sel = sel & corridor  # what the walker would run into
        got = ids[sel]
        best, share = None, 0.3
        for h in seq.scene.hazards:
            s = float(np.isin(got, h.oids).mean()) if got.size else 0.0
            if s >= share:
                best, share = h.name, s
        det.tag = best


def chain_camera(scene) -> Camera:
    """What the warner is told of a scene's camera: focal length, baseline, image size; the pose is
    the default glasses camera's (pitch, roll and height are for the ground estimate to find)."""
    cam = scene.camera
    base = Camera().scaled(cam.width, cam.height)
    return dataclasses.replace(base, focal_px=cam.focal_px, baseline_m=cam.baseline_m)


def run_chain(seq: Sequence, maps: np.ndarray, detector: DetectorParams | None = None, policy=None,
              ground: str = "estimate", ground_params: GroundParams | None = None, tracker=None):
    """Per-frame outputs of the warning chain on a sequence's maps, with detections tagged by truth.

    ``ground``: ``estimate`` (the ground from the maps, no pose given), ``fixed`` (the default
    glasses camera's pose, as the warner was before the ground estimate) or ``true`` (the scene's
    own nominal camera, fixed). ``ground_params``: the ground estimate's parameters (default
    :class:`warner.ground.GroundParams`); ``tracker``: the tracker's (default
    :class:`warner.tracking.TrackerParams`)."""
    if ground not in GROUNDS:
        raise ValueError(f"ground must be one of {', '.join(GROUNDS)}, not {ground!r}")
    cam = seq.scene.camera if ground == "true" else chain_camera(seq.scene)
    chain = WarningChain(cam, seq.scene.fps, detector or DetectorParams(),
                         estimate_ground=ground == "estimate", **({"policy": policy} if policy else {}),
                         **({"ground": ground_params} if ground_params else {}),
                         **({"tracker": tracker} if tracker else {}))
    outs = []
    for k in range(len(maps)):
        left = None if seq.left is None else seq.left[k]
        right = None if seq.right is None else seq.right[k]
        o = chain.step(maps[k], seq.rows, k / seq.scene.fps, left, right,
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
    pe, he, measured = [], [], 0
    for k, o in enumerate(outs):
        g = getattr(o, "ground", None)
        if g is None or seq.heads is None:
            continue
        pe.append(abs(g.pitch_deg - seq.heads[k]["pitch_deg"]))
        he.append(100 * abs(g.height_m - seq.heads[k]["height_m"]))
        measured += g.source == "measured"
    res["ground"] = None if not pe else {
        "pitch_err_deg": [round(float(v), 4) for v in pe], "height_err_cm": [round(float(v), 3) for v in he],
        "measured": measured / len(pe)}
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
    pe = [e for r in results if r.get("ground") for e in r["ground"]["pitch_err_deg"]]
    he = [e for r in results if r.get("ground") for e in r["ground"]["height_err_cm"]]
    ms = [r["ground"]["measured"] * len(r["ground"]["pitch_err_deg"]) for r in results if r.get("ground")]
    return {
        "ground_pitch_err_deg": float(np.median(pe)) if pe else None,
        "ground_pitch_err_p95_deg": float(np.percentile(pe, 95)) if pe else None,
        "ground_height_err_cm": float(np.median(he)) if he else None,
        "ground_height_err_p95_cm": float(np.percentile(he, 95)) if he else None,
        "ground_measured": sum(ms) / len(pe) if pe else None,
        "min_lead_s": float(min(leads)) if leads and len(leads) == len(hz) else None,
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
    """The summary, one row per (matcher, detector, fps, head motion); the ground's columns when the
    ground was estimated (pitch and height error: median / 95th percentile over all frames)."""
    ground = any(r["pooled"].get("ground_pitch_err_deg") is not None for r in rows)
    heads = any(r.get("head") for r in rows)
    head = ("| matcher | detector | fps | " + ("head | " if heads else "") + "in-path warned >= 2 s | "
            "median lead s | median TTI error | side correct | false warnings/min, corridor | "
            "false/min, all scenes | drop-offs | overhangs | matcher s/frame |"
            + (" ground pitch error deg | ground height error cm | ground measured |" if ground else ""))
    lines = [head, "|" + " --- |" * (12 + heads + 3 * ground)]
    for r in rows:
        p = r["pooled"]
        extra = []
        if ground:
            if p.get("ground_pitch_err_deg") is None:
                extra = ["-", "-", "-"]
            else:
                extra = [f"{p['ground_pitch_err_deg']:.2f} / {p['ground_pitch_err_p95_deg']:.2f}",
                         f"{p['ground_height_err_cm']:.1f} / {p['ground_height_err_p95_cm']:.1f}",
                         f"{100 * p['ground_measured']:.0f} %"]
        lines.append("| " + " | ".join([
            r["matcher"], r["rule"], f"{r['fps']:g}"] + ([r.get("head") or "-"] if heads else []) + [
            f"{p['warned_2s']}/{p['in_path']}",
            _fmt(p["median_lead_s"], ".2f"),
            "-" if p["median_tti_err"] is None else f"{100 * p['median_tti_err']:.1f} %",
            "-" if p["side_correct"] is None else f"{100 * p['side_correct']:.1f} % of {p['warned_frames']}",
            _fmt(p["corridor_false_per_min"], ".1f"), _fmt(p["all_false_per_min"], ".1f"),
            p["drop_offs"], p["overhangs"], _fmt(r["seconds_per_frame"], ".2f")] + extra) + " |")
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
             max_frames: int | None = None, log=print, heads=EVAL_HEADS, ground: str = "estimate",
             progress=None) -> list:
    """Run the evaluation; returns one row per (matcher, rule, fps, head motion) with pooled and
    per-sequence results. ``heads`` are names of :data:`warner.scenes.HEAD_MOTIONS`, or None for the
    scene's own camera pose (13.4 degrees down by default) and gait."""
    for m in matchers:
        if m not in MATCHERS:
            raise ValueError(f"unknown matcher {m!r}; matchers are {', '.join(MATCHERS)}")
    for h in heads:
        if h is not None and h not in HEAD_MOTIONS:
            raise ValueError(f"unknown head motion {h!r}; head motions are {', '.join(HEAD_MOTIONS)}")
    out_rows = []
    seqs = []
    for head in heads:
        for fi, fps in enumerate(fps_list):
            for name in scenes:
                seqs.append((name, _seq_seed(seed, fi), fps, head))
    images = any(m != "truth" for m in matchers)
    per = {}
    for name, s, fps, head in seqs:
        seq = load_sequence(name, s, fps, line_step, cache, camera, max_frames,
                            EVAL_DURATIONS.get((name, float(fps))), head=head, images=images,
                            progress=progress)
        for m in matchers:
            maps, secs = disparity_maps(seq, m, cache, progress=progress)
            for rule in rules:
                outs = run_chain(seq, maps, DetectorParams(rule=rule), ground=ground)
                r = score(seq, outs)
                per.setdefault((m, rule, fps, head), {"secs": [], "seqs": []})
                per[(m, rule, fps, head)]["seqs"].append(r)
                per[(m, rule, fps, head)]["secs"].append(secs)
            if log:
                log(f"{seq.key} {m}: {secs:.2f} s/frame")
    for (m, rule, fps, head), v in per.items():
        out_rows.append({"matcher": m, "rule": rule, "fps": fps, "head": head, "ground": ground,
                         "seconds_per_frame": float(np.mean(v["secs"])),
                         "sequences": v["seqs"], "pooled": _pool(v["seqs"])})
    order = {m: i for i, m in enumerate(matchers)}
    rorder = {r: i for i, r in enumerate(rules)}
    horder = {h: i for i, h in enumerate(heads)}
    out_rows.sort(key=lambda r: (order[r["matcher"]], rorder[r["rule"]], horder[r["head"]], r["fps"]))
    return out_rows
