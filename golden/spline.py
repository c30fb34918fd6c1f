"""The disparity spline, equations (3)-(6), in fixed point.

Control point i sits on pixel ``x_i = m * i`` (m = ``spacing``, equation 5), so segment i is the
pixels ``m*i .. m*i + m - 1`` and uses genes i and i + 1. The last segment has no gene to its right;
it holds gene n-1 (``d_n := d_(n-1)``), so the disparity is constant over the last m pixels.

For pixel ``x = m*i + r`` (0 <= r < m), with ``D = d_(i+1) - d_i``:

* the exact linear-spline value, in units of 1/m pixel, is ``N(x) = d_i * m + D * r``;
  ``N / m`` is the disparity the matcher reports (a float map, exact to 1/m pixel);
* the integer disparity used to read the other line is ``d(x) = d_i + q_r(D)`` with
  ``q_r(D) = floor((D * r + m // 2) / m)``, i.e. ``floor((N + m // 2) / m)``, N / m rounded to the
  nearest integer, halves rounded up. ``q_r`` is a table of 2 x (levels - 1) + 1 entries per lane r,
  so the hardware needs no divider.

The matched position is ``Y(x) = x + d(x)`` (equation 8). Reading ``I_l(Y)`` clamps ``Y`` to the
line, ``I_l(min(max(Y, 0), W - 1))``: a position past either end reads the end pixel, as OpenCV's
BORDER_REPLICATE does. Genes are kept inside the disparity limit by the operators that write them, so
``d(x)`` always lies in ``disp_min .. disp_max`` (it is a rounded convex combination of two genes).
"""

from __future__ import annotations

import numpy as np

from .config import Config

__all__ = ["round_table", "segment_index", "numerator", "disparity_int", "disparity_float"]


def round_table(cfg: Config) -> np.ndarray:
    """``q[r, D + R]`` = floor((D * r + m // 2) / m) for lanes r < m and gene differences |D| <= R."""
    m, big_r = cfg.spacing, cfg.disp_levels - 1
    d = np.arange(-big_r, big_r + 1, dtype=np.int64)
    r = np.arange(m, dtype=np.int64)
    return ((d[None, :] * r[:, None] + m // 2) // m).astype(np.int32)


def segment_index(cfg: Config):
    """(i, r) of every pixel: its segment and its offset inside the segment."""
    x = np.arange(cfg.width)
    return x // cfg.spacing, x % cfg.spacing


def _extended(genes: np.ndarray) -> np.ndarray:
    g = np.asarray(genes, dtype=np.int32)
    return np.concatenate([g, g[..., -1:]], axis=-1)


def numerator(genes: np.ndarray, cfg: Config) -> np.ndarray:
    """N(x) = d_i * m + (d_(i+1) - d_i) * r for every pixel; shape ``genes.shape[:-1] + (W,)``."""
    g = _extended(genes)
    i, r = segment_index(cfg)
    return g[..., i] * cfg.spacing + (g[..., i + 1] - g[..., i]) * r


def disparity_int(genes: np.ndarray, cfg: Config) -> np.ndarray:
    """The integer disparity d(x) used to read I_l, for every pixel."""
    return (numerator(genes, cfg) + cfg.spacing // 2) // cfg.spacing


def disparity_float(genes: np.ndarray, cfg: Config) -> np.ndarray:
    """N(x) / m as float32: the dense disparity the matcher reports."""
    return (numerator(genes, cfg) / cfg.spacing).astype(np.float32)
