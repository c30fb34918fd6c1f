"""Floating-point reference of equation (7), exactly as printed, to measure the integer model against.

Differences from the integer cost of :mod:`golden.fitness`, all deliberate there:

* the disparity is the real spline value ``d(x) = sum_i d_i B_i(x)`` (no rounding), and
  ``I_l(x + d(x))`` is read by linear interpolation between the two nearest pixels (the position
  clamped to the line);
* the ordering indicator compares real positions of neighbours, ``O_x = [Y(x) < Y(x - 1)]``;
* the uniqueness term is the paper's ``sum_y C_y(Y) - K(C_y(Y))`` over integer positions y in
  [min Y, max Y], with each Y(x) counted at its nearest integer position (y in N, equation 9), i.e.
  W minus the number of distinct positions hit;
* the smoothed lines may be given in floating point (:func:`golden.smoother.smooth_float`).
"""

from __future__ import annotations

import numpy as np

from .config import Config

__all__ = ["cost_float"]


def cost_float(il: np.ndarray, ir: np.ndarray, genes: np.ndarray, cfg: Config) -> np.ndarray:
    """Equation (7) in float64 for citizens ``genes`` (..., n) on one line pair ``il``, ``ir`` (W,)."""
    il = np.asarray(il, dtype=np.float64)
    ir = np.asarray(ir, dtype=np.float64)
    genes = np.atleast_2d(np.asarray(genes, dtype=np.float64))
    w, m = cfg.width, cfg.spacing
    x = np.arange(w, dtype=np.float64)
    knots = np.arange(cfg.n_genes) * m
    out = np.empty(genes.shape[:-1])
    for idx in np.ndindex(genes.shape[:-1]):
        d = np.interp(x, knots, genes[idx])  # linear basis (3); constant past the last knot
        y = x + d
        err = np.interp(np.clip(y, 0, w - 1), x, il) - ir
        e = np.sum(err * err) if cfg.match == "ssd" else np.sum(np.abs(err))
        o = np.sum(y[1:] < y[:-1])
        hits = np.floor(y + 0.5).astype(np.int64)
        u = w - len(np.unique(hits))
        out[idx] = cfg.w1 * e + cfg.w2 * o + cfg.w3 * u
    return out
