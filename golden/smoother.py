"""Inline 5-pixel smoother (section 3.3, figure 5).

Each output is the average of five adjacent pixels, computed the way the hardware does it:

1. cycle 1: a 3-operand sum ``a3 = p[x-2] + p[x-1] + p[x]`` and a 2-operand sum ``a2 = p[x+1] + p[x+2]``;
2. cycle 2: ``s = a3 + a2`` (0 .. 5 x 255 = 1275);
3. cycle 3: ``DIV5[s]``, a 1276-entry lookup table holding ``(s + 2) // 5``, the nearest integer
   to s / 5 (s / 5 is never exactly halfway, so no tie rule is needed).

Line ends: pixels beyond either end of the line repeat the end pixel (``p[-2] = p[-1] = p[0]`` and
``p[W] = p[W+1] = p[W-1]``). The rule is symmetric, so smoothing commutes with mirroring a line,
which the frame wrapper relies on (:mod:`golden.frame`).
"""

from __future__ import annotations

import numpy as np

__all__ = ["TAPS", "div5_table", "smooth", "smooth_float"]

TAPS = 5


def div5_table(pixel_bits: int = 8) -> np.ndarray:
    """The divide-by-5 ROM: entry s holds round(s / 5) for s = 0 .. 5 x max pixel."""
    s = np.arange(TAPS * ((1 << pixel_bits) - 1) + 1, dtype=np.int64)
    return ((s + 2) // 5).astype(np.uint16 if pixel_bits > 8 else np.uint8)


def _padded(lines: np.ndarray) -> np.ndarray:
    return np.pad(np.asarray(lines, dtype=np.int32), [(0, 0)] * (lines.ndim - 1) + [(2, 2)], mode="edge")


def smooth(lines: np.ndarray, pixel_bits: int = 8) -> np.ndarray:
    """Smooth every row of ``lines`` (shape ``(..., W)``, integers 0 .. 2**pixel_bits - 1)."""
    lines = np.asarray(lines)
    if lines.shape[-1] < 1:
        raise ValueError("a line needs at least one pixel")
    p = _padded(lines)
    w = lines.shape[-1]
    a3 = p[..., 0:w] + p[..., 1:w + 1] + p[..., 2:w + 2]
    a2 = p[..., 3:w + 3] + p[..., 4:w + 4]
    return div5_table(pixel_bits)[a3 + a2]


def smooth_float(lines: np.ndarray) -> np.ndarray:
    """The same average in floating point, without the table's rounding (for the float reference)."""
    p = _padded(lines).astype(np.float64)
    w = lines.shape[-1]
    return sum(p[..., k:k + w] for k in range(TAPS)) / TAPS
