"""A whole stereo pair through the matcher: smoothing, mirroring, the lines, the disparity map.

Orientation. The paper's equation (1), ``I_l(x + d(x)) = I_r(x)``, defines the disparity on the
grid of ``I_r`` and finds the match to its right. A canonical rig sees a scene point at
``x_left = x_right + d``, so taken literally the map lies on the right camera's grid. Users (and
OpenCV, and Middlebury's ground truth) want it on the left camera's grid, so the matcher is fed the
mirrored pair: ``I_r = mirror(left camera)`` and ``I_l = mirror(right camera)``. Pixel x of the
mirrored line is left-camera pixel ``W - 1 - x``, and its match ``x + d`` is right-camera pixel
``W - 1 - x - d = x_left - d``, so d is the usual left-view disparity. The hardware does the same by
writing each camera line into its line memory at address ``W - 1 - x``. Smoothing commutes with the
mirror (its edge rule is symmetric), so it runs on the camera's own pixel order.

Lines and seeding. In the paper GA every line is independent. In the segment GA a line is seeded
by the best citizen of the line ``cfg.seed_lag`` places earlier in the processing order (the
selected lines, top to bottom): with the default lag of 1 each line seeds from the line before it.
Up to ``seed_lag`` engines can therefore work on consecutive lines at once. A line's result is a
deterministic function of the configuration, the frame seed, its index and the pixel lines of the
lines it descends from.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from .census import census, pack
from .config import Config
from .ga import LineResults, match_lines, max_bytes
from .rng import Streams
from .smoother import smooth

__all__ = ["FrameResult", "matcher_lines", "match_frame"]


@dataclass
class FrameResult:
    cfg: Config
    frame_seed: int
    lines: np.ndarray
    disparity: np.ndarray  # (H, W) float32, left-camera grid, NaN on lines not computed
    results: list  # LineResults batches in processing order
    time_s: float

    def line_result(self, y: int) -> tuple[LineResults, int]:
        """(batch, row) holding line y."""
        for res in self.results:
            hit = np.flatnonzero(res.lines == y)
            if len(hit):
                return res, int(hit[0])
        raise KeyError(f"line {y} was not computed")

    def per_line(self, name: str) -> np.ndarray:
        """A per-line field (``cost``, ``generations``, ``evaluations``, ...) in line order."""
        out = {}
        for res in self.results:
            for k, y in enumerate(res.lines):
                out[int(y)] = getattr(res, name)[k]
        return np.array([out[y] for y in sorted(out)])


def matcher_lines(left: np.ndarray, right: np.ndarray, cfg: Config) -> tuple[np.ndarray, np.ndarray]:
    """(I_l, I_r) of every line: the smoothed, mirrored right and left camera images (with
    ``match="census"`` the census codes of the smoothed lines, :mod:`golden.census`, mirrored; with
    ``match="census_ssd"`` each smoothed pixel and its code in one word, :func:`golden.census.pack`)."""
    il = smooth(right, cfg.pixel_bits)
    ir = smooth(left, cfg.pixel_bits)
    if cfg.match == "census":
        il, ir = census(il, cfg.pixel_bits), census(ir, cfg.pixel_bits)
    elif cfg.match == "census_ssd":
        il, ir = (pack(v, census(v, cfg.pixel_bits), cfg.pixel_bits) for v in (il, ir))
    return np.ascontiguousarray(il[:, ::-1]), np.ascontiguousarray(ir[:, ::-1])


def match_frame(left: np.ndarray, right: np.ndarray, cfg: Config, frame_seed: int = 0, lines=None,
                progress=None, batch: int = 120) -> FrameResult:
    """Match a rectified grey pair (uint8, shape (height, width) of ``cfg``).

    ``lines`` selects scan lines (default all, top to bottom); ``progress(done, total)`` is called as
    lines finish.
    """
    t0 = time.perf_counter()
    h, w = cfg.height, cfg.width
    if left.shape != (h, w) or right.shape != (h, w):
        raise ValueError(f"images must be {w}x{h}, not {left.shape[::-1]} and {right.shape[::-1]}")
    sel = np.arange(h) if lines is None else np.asarray(lines, dtype=np.int64)
    il, ir = matcher_lines(left, right, cfg)
    out = np.full((h, w), np.nan, dtype=np.float32)
    results = []

    def finish(res: LineResults):
        results.append(res)
        out[res.lines] = (res.disparity / cfg.spacing)[:, ::-1]
        if progress:
            progress(sum(len(r.lines) for r in results), len(sel))

    if cfg.algorithm == "paper":
        for s in range(0, len(sel), batch):
            ys = sel[s:s + batch]
            finish(match_lines(il[ys], ir[ys], cfg, frame_seed, ys))
    else:
        e = cfg.seed_lag  # lines processed together: none depends on another
        streams = Streams(frame_seed, sel)
        streams.ensure(max_bytes(cfg))
        seeds, seeded = None, np.zeros(0, dtype=bool)
        for s in range(0, len(sel), e):
            ys = sel[s:s + e]
            if seeds is not None:
                seeds, seeded = seeds[:len(ys)], seeded[:len(ys)]
            res = match_lines(il[ys], ir[ys], cfg, frame_seed, ys, seeds=seeds, seeded=seeded,
                              streams=streams.rows(slice(s, s + e)))
            finish(res)
            if cfg.seed_prev_line:
                seeds, seeded = res.genes, np.ones(len(ys), dtype=bool)
    return FrameResult(cfg, frame_seed, sel, out, results, time.perf_counter() - t0)
