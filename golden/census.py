"""Horizontal census transform of a smoothed line (``match="census"``, issue 19).

A matching term that does not care about the cameras' exposure or gain: each pixel is replaced by a
code of ``pixel_bits`` bits, one per neighbour on the same line at offsets ``j`` = -R .. -1, 1 .. R
(R = ``pixel_bits // 2``, 4 for 8-bit pixels), bit k set when that neighbour is brighter than the
pixel::

    code(x) = sum over k of [p(x + j_k) > p(x)] << k,   j = (-R, .., -1, 1, .., R)

Line ends: neighbours beyond either end repeat the end pixel (the smoother's rule). The code takes the place
of the pixel in the line memories (the same width), and the fitness module's matching term is the
Hamming distance of two codes, ``popcount(code_l(Y) ^ code_r(x))`` (:mod:`golden.fitness`).
Any monotone change of brightness (exposure, gain, offset) leaves the codes unchanged.

With ``match="census_ssd"`` the line memories hold both, one word of ``2 * pixel_bits`` a pixel:
``pack(pixel, code) = code << pixel_bits | pixel`` (:func:`pack`, :func:`unpack`), and the matching term
adds the clipped squared difference of the pixels to the weighted Hamming distance of the codes.

It runs on the camera's pixel order after the smoother, like the RTL block ``rtl/census.py``. The
matcher mirrors the lines afterwards (:mod:`golden.frame`); mirroring reverses the bit order of every
code of both lines alike (the offsets are symmetric), which leaves every Hamming distance unchanged.
"""

from __future__ import annotations

import numpy as np

__all__ = ["census_offsets", "census", "pack", "unpack"]


def census_offsets(pixel_bits: int = 8) -> tuple[int, ...]:
    """The neighbour offset of each bit, bit 0 first: -R .. -1, 1 .. R with R = pixel_bits // 2."""
    r = pixel_bits // 2
    return tuple([*range(-r, 0), *range(1, r + 1)])


def census(lines: np.ndarray, pixel_bits: int = 8) -> np.ndarray:
    """Census codes of every row of ``lines`` (shape ``(..., W)``, integers 0 .. 2**pixel_bits - 1)."""
    lines = np.asarray(lines, dtype=np.int32)
    w = lines.shape[-1]
    if w < 1:
        raise ValueError("a line needs at least one pixel")
    x = np.arange(w)
    code = np.zeros(lines.shape, dtype=np.int32)
    for k, j in enumerate(census_offsets(pixel_bits)):
        code |= (lines[..., np.clip(x + j, 0, w - 1)] > lines).astype(np.int32) << k
    return code.astype(np.uint16 if pixel_bits > 8 else np.uint8)


def pack(pixels: np.ndarray, codes: np.ndarray, pixel_bits: int = 8) -> np.ndarray:
    """Line-memory words of ``match="census_ssd"``: ``code << pixel_bits | pixel`` (int32)."""
    return (np.asarray(codes, dtype=np.int32) << pixel_bits) | np.asarray(pixels, dtype=np.int32)


def unpack(words: np.ndarray, pixel_bits: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """(pixels, codes) of line-memory words made by :func:`pack` (int32 each)."""
    words = np.asarray(words, dtype=np.int32)
    return words & ((1 << pixel_bits) - 1), words >> pixel_bits
