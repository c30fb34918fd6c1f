"""The warning chain over a stereo sequence and what a person looks at: each frame matched, detected,
tracked and warned (:func:`process`), annotated (:func:`annotate`: the left image and the disparity
with the obstacle boxes, distance and time to impact, the two channels as bars), written as
``annotated.mp4`` (``annotated.gif`` where no MP4 encoder is available), ``strip.png`` (four
annotated frames) and ``warnings.wav`` (the same warnings as stereo taps).

``seeing-eye warn`` (:mod:`cli.warn`) reads and checks the input and stages the output folder.
"""

from __future__ import annotations

import dataclasses
import math
import os

import cv2
import numpy as np

from accuracy.match import range_note
from accuracy.pictures import colorize
from golden.config import preset

from .evaluate import match_rows
from .obstacles import DetectorParams
from .warning import Policy, WarningChain, render_wav

__all__ = ["annotate", "process"]


# ---- pictures ----------------------------------------------------------------------------------
_KIND_BGR = {"obstacle": (0, 0, 255), "overhang": (255, 0, 255), "drop-off": (255, 128, 0)}


def _expand(rows_img: np.ndarray, rows: np.ndarray, height: int) -> np.ndarray:
    """A full-height picture from its computed rows (each row repeated down to the next)."""
    idx = np.clip(np.searchsorted(rows, np.arange(height), side="right") - 1, 0, len(rows) - 1)
    return rows_img[idx]


def annotate(left_rows, disp_rows, rows, out, cam, vmax: float = 40.0) -> np.ndarray:
    """One annotated frame (BGR): left image | disparity, obstacle boxes with distance and time to
    impact, and the two channels as bars underneath."""
    h, w = cam.height, cam.width
    left = cv2.cvtColor(_expand(np.asarray(left_rows, np.uint8), rows, h), cv2.COLOR_GRAY2BGR)
    disp = colorize(_expand(disp_rows, rows, h), vmax)
    warned = {wn.track for wn in out.warning.warnings}
    scale = max(0.4, w / 1100.0)
    for tr in out.tracks:
        if not tr.confirmed or tr.box is None:
            continue
        hot = tr.id in warned
        if not (hot or tr.in_path):
            continue
        col = _KIND_BGR.get(tr.kind, (0, 255, 255)) if hot else (0, 220, 220)
        u0, v0, u1, v1 = tr.box
        tti = "-" if not math.isfinite(tr.tti_s) else f"{tr.tti_s:.1f}s"
        label = f"{tr.kind} {tr.distance_m:.1f}m {tti}"
        for img in (left, disp):
            cv2.rectangle(img, (u0, v0), (u1, v1), col, 3 if hot else 1)
            cv2.putText(img, label, (u0, max(12, v0 - 5)), cv2.FONT_HERSHEY_SIMPLEX, scale, col, 1,
                        cv2.LINE_AA)
    bar_h = int(40 * max(1.0, w / 640))
    bars = np.full((bar_h, 2 * w, 3), 30, np.uint8)
    for k, (name, cmd, kind) in enumerate((("L", out.warning.left, out.warning.left_kind),
                                           ("R", out.warning.right, out.warning.right_kind))):
        x0 = k * w + 10
        full = w - 20
        cv2.rectangle(bars, (x0, 8), (x0 + full, bar_h - 8), (90, 90, 90), 1)
        if cmd.rate_hz > 0:
            cv2.rectangle(bars, (x0, 8), (x0 + int(full * cmd.intensity), bar_h - 8),
                          _KIND_BGR.get(kind, (0, 0, 255)), -1)
            text = f"{name} {cmd.rate_hz:.1f} Hz x{cmd.taps} {kind}"
        else:
            text = f"{name} silent"
        cv2.putText(bars, text, (x0 + 6, bar_h - 14), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                    cv2.LINE_AA)
    g = getattr(out, "ground", None)
    if g is not None:
        # the estimated horizon, tilted by the roll; green when measured in this frame, grey otherwise
        slope = math.tan(math.radians(g.roll_deg))
        y0 = g.horizon_row - slope * (0 - cam.cx)
        y1 = g.horizon_row - slope * (w - 1 - cam.cx)
        col = (0, 200, 0) if g.source == "measured" else (160, 160, 160)
        if -h < y0 < 2 * h and -h < y1 < 2 * h:
            cv2.line(left, (0, int(round(y0))), (w - 1, int(round(y1))), col, 1, cv2.LINE_AA)
        text = f"ground {g.source}: pitch {g.pitch_deg:.1f} roll {g.roll_deg:+.1f} h {g.height_m:.2f} m"
        cv2.putText(left, text, (8, 16), cv2.FONT_HERSHEY_SIMPLEX, scale, col, 1, cv2.LINE_AA)
    top = np.hstack([left, disp])
    cv2.putText(top, f"t = {out.t_s:.1f} s", (8, h - 10), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1,
                cv2.LINE_AA)
    return np.vstack([top, bars])


class _Video:
    """annotated.mp4 through cv2.VideoWriter; an animated GIF (cv2.imwriteanimation) if that fails."""

    def __init__(self, folder: str, fps: float):
        self.folder, self.fps = folder, fps
        self.writer = None
        self.frames = []
        self.name = None

    def add(self, img: np.ndarray):
        if self.writer is None and self.name is None:
            path = os.path.join(self.folder, "annotated.mp4")
            size = (img.shape[1], img.shape[0])
            wr = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), self.fps, size)
            if wr.isOpened():
                self.writer, self.name = wr, "annotated.mp4"
            else:
                self.name = "annotated.gif"
        if self.writer is not None:
            self.writer.write(img)
        else:
            self.frames.append(cv2.resize(img, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA))

    def close(self) -> str | None:
        if self.writer is not None:
            self.writer.release()
        elif self.frames:
            anim = cv2.Animation()
            anim.frames = self.frames
            anim.durations = [int(round(1000 / self.fps))] * len(self.frames)
            cv2.imwriteanimation(os.path.join(self.folder, self.name), anim)
        return self.name


def _strip(images: list, picks: int = 4) -> np.ndarray | None:
    if not images:
        return None
    idx = np.linspace(0, len(images) - 1, min(picks, len(images))).round().astype(int)
    tiles = [cv2.resize(images[i][1], None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA) for i in idx]
    return np.vstack(tiles)


# ---- the chain over a sequence ------------------------------------------------------------------
def process(pairs, total, cam, fps, matcher, line_step, detector, stage, tagger=None, crop=0,
            progress=None, ground: str = "estimate", prior_given: bool = False, config=None) -> dict:
    """Run the chain on (k, left, right) pairs; write the video, the strip and the WAV into ``stage``
    and return the per-frame results (``warnings.json`` is the caller's). ``progress(total, desc,
    unit=...)`` (or None) gives a bar with ``update()`` and ``close()``."""
    policy = Policy()
    chain = WarningChain(cam, fps, DetectorParams(rule=detector), policy=policy,
                         estimate_ground=ground == "estimate", prior_given=prior_given)
    rows = np.arange(0, cam.height, line_step)
    video = _Video(stage, fps)
    frames, warns, times, keep, outs, maps = [], [], [], [], [], []
    bar = progress(total, f"warn {matcher}", unit="frame") if progress else None
    n = 0
    for k, left, right in pairs:
        if crop:
            cols = slice(crop // 2, crop // 2 + cam.width)
            left, right = left[:, cols], right[:, cols]
        t = k / fps
        d = match_rows(left[rows], right[rows], rows, cam, matcher, k, config)
        maps.append(d)
        o = chain.step(d, rows, t, left[rows], right[rows],
                       tagger=(lambda fd, k=k: tagger(k, fd)) if tagger else None)
        frames.append(o.as_dict(k))
        warns.append(o.warning)
        outs.append(dataclasses.replace(o, detections=None))  # keep the tracks, drop the label maps
        times.append(t)
        img = annotate(left[rows], d, rows, o, cam)
        video.add(img)
        if n % max(1, int(round(fps / 2))) == 0:
            keep.append((k, img))
        n += 1
        if bar:
            bar.update()
    if bar:
        bar.close()
    if n == 0:
        raise ValueError("the sequence has no frames")
    name = video.close()
    duration = n / fps
    wav = render_wav(os.path.join(stage, "warnings.wav"), warns, times, duration, policy=policy)
    strip = _strip(keep)
    if strip is not None:
        cv2.imwrite(os.path.join(stage, "strip.png"), strip)
    ranged = config or preset(matcher if matcher in ("paper", "segment") else "paper")
    note = range_note(np.stack(maps), ranged)  # a map piled up at the top of the range
    return {"frames": frames, "video": name, "wav": wav, "outs": outs, "policy": dataclasses.asdict(policy),
            "range_note": note}


