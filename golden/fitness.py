"""The cost of a citizen, equation (7), in integers, and its per-segment parts.

For a citizen with genes d_0 .. d_(n-1) on the line pair (I_l, I_r) of width W:

``cost = sum over segments i of S_i``, ``S_i = w1 * E_i + w2 * O_i + w3 * U_i`` where, over the
pixels x of segment i (see :mod:`golden.spline` for d(x) and Y(x) = x + d(x)):

* ``E_i = sum (I_l(clamp(Y(x))) - I_r(x))**2`` (``match="sad"``: the absolute difference;
  ``match="census"``: the lines hold census codes, :mod:`golden.census`, and the term is the Hamming
  distance ``popcount(I_l(clamp(Y(x))) ^ I_r(x))``; ``match="census_ssd"``: the lines hold words of a
  pixel p and its code c, :func:`golden.census.pack`, and the term is
  ``census_weight * popcount(c_l ^ c_r) + min(|p_l - p_r|, ssd_clip)**2``, the squared difference
  truncated at ``ssd_clip**2``);
* ``O_i = sum [Y(x + 1) < Y(x)]`` over the pixel pairs (x, x + 1) with x in the segment and
  x + 1 < W: the ordering constraint is violated where two neighbours swap order;
* ``U_i = sum [Y(x + 1) == Y(x)]`` over the same pairs: two neighbours matched to one pixel.

The pair (last pixel of segment i, first pixel of segment i + 1) belongs to segment i. Since
``Y(m*(i+1)) = m*(i+1) + d_(i+1)``, S_i depends on genes i and i + 1 only; this is what lets the
segment GA recombine genes exactly (:mod:`golden.ga`).

Relation to the paper's terms (equations 8-10). The ordering term is the paper's sum of O_x with the
violation tested between neighbouring pixels. The paper's uniqueness term sums, over every integer
position y between min(Y) and max(Y), the hits C_y(Y) beyond the first, which is
``W - (number of distinct values of Y)``. Counting adjacent duplicates instead needs one comparator
per lane and gives exactly the paper's count whenever Y is non-decreasing (no ordering violation);
when Y is not monotone it is a lower bound, because a position hit k times can contribute at most
k - 1 adjacent equal pairs. ``golden.reference`` computes the paper's count for comparison.

Coupling to the line before (``couple_weight`` > 0, the segment GA, issue 19). A line seeded by the
previous line's result p_0 .. p_(n-1) (:mod:`golden.frame`) adds to each segment the term of its
left gene, ``C_i = min(couple_weight * |d_i - p_i|, couple_cap)``, so ``S_i`` still depends on genes
i and i + 1 only (the last segment on gene n-1 only) and the segment GA's recombination stays exact.
It is the truncated linear smoothness term of semi-global matching, between a control point and
the same control point one line up: without it every line is solved alone and the map streaks.
An unseeded line (the first) has no coupling.

Widths: one pixel costs at most ``w1 * 255**2 + max(w2, w3)`` (a pair is either out of order or a
duplicate, never both), so a segment needs ``cfg.segment_cost_bits`` and a citizen ``cfg.cost_bits``
unsigned bits (26 for the paper configuration), and the coupling adds at most ``cfg.max_couple`` per
segment; nothing can overflow them.
"""

from __future__ import annotations

import numpy as np

from .census import unpack
from .config import Config
from .spline import round_table

__all__ = ["popcount", "matching_term", "coupling", "evaluate", "evaluate_parts", "total"]


def _popcount_loop(v: np.ndarray) -> np.ndarray:
    v = np.asarray(v, dtype=np.int32)
    return sum((v >> k) & 1 for k in range(16)).astype(np.int32)


#: popcount of every 16-bit value (a table, for speed: the GA counts every pixel of every citizen)
_POPCOUNT16 = _popcount_loop(np.arange(1 << 16))


def popcount(v: np.ndarray) -> np.ndarray:
    """The number of set bits of each (non-negative, at most 16-bit) integer, as int32."""
    return _POPCOUNT16[np.asarray(v, dtype=np.int32)]


def matching_term(left: np.ndarray, right: np.ndarray, cfg: Config) -> np.ndarray:
    """The matching term of pixels ``left`` (I_l at the clamped Y) and ``right`` (I_r) of the same
    shape, before the weight w1 (int32): ``cfg.match``'s term of the line-memory words."""
    left = np.asarray(left, dtype=np.int32)
    right = np.asarray(right, dtype=np.int32)
    if cfg.match == "census":  # the Hamming distance of the two codes
        return popcount(left ^ right)
    if cfg.match == "census_ssd":  # weighted Hamming distance + the clipped squared difference
        (pl, cl), (pr, cr) = unpack(left, cfg.pixel_bits), unpack(right, cfg.pixel_bits)
        clipped = np.minimum(np.abs(pl - pr), cfg.ssd_clip)
        return cfg.census_weight * popcount(cl ^ cr) + clipped * clipped
    diff = left - right
    return diff * diff if cfg.match == "ssd" else np.abs(diff)


def evaluate_parts(il: np.ndarray, ir: np.ndarray, genes: np.ndarray, cfg: Config):
    """(E, O, U) per segment for citizens ``genes`` (shape ``(B, P, n)``) on lines ``il``, ``ir``
    (shape ``(B, W)``). Each part has shape ``(B, P, n)``.

    Pixels are handled as (segment, lane) pairs, shape ``(..., n, m)``, the way the hardware
    handles them: lane r of segment i has d = d_i + q_r(d_(i+1) - d_i) from the rounding table.
    """
    il = np.asarray(il, dtype=np.int32)
    ir = np.asarray(ir, dtype=np.int32)
    genes = np.asarray(genes, dtype=np.int16)
    b, p, n = genes.shape
    w, m = cfg.width, cfg.spacing
    if il.shape != (b, w) or ir.shape != (b, w):
        raise ValueError(f"lines must have shape ({b}, {w}), not {il.shape} and {ir.shape}")
    if genes.size and (genes.min() < cfg.disp_min or genes.max() > cfg.disp_max):
        raise ValueError(f"genes must lie in the disparity limit {cfg.disp_min}..{cfg.disp_max}")
    right_gene = np.concatenate([genes[..., 1:], genes[..., -1:]], axis=-1)
    q = round_table(cfg).T.astype(np.int16)  # q[D + R, r]
    d = genes[..., None] + q[right_gene - genes + cfg.disp_levels - 1]  # (B, P, n, m)
    x = np.arange(w, dtype=np.int16).reshape(n, m)
    y = (x + d).reshape(b, p * w)
    left = np.take_along_axis(il, np.clip(y, 0, w - 1), axis=1).reshape(b, p, n, m)
    right = ir.reshape(b, 1, n, m)
    e = matching_term(left, right, cfg)
    # Y(x+1) - Y(x) = 1 + d(x+1) - d(x): out of order below 0, a duplicate at 0
    step = np.zeros((b, p, w), dtype=np.int16)
    step[..., :-1] = np.diff(d.reshape(b, p, w), axis=-1)
    step[..., -1] = 0  # the last pixel has no right neighbour
    step = step.reshape(b, p, n, m)
    return e.sum(-1), (step < -1).sum(-1), (step == -1).sum(-1)


def coupling(genes: np.ndarray, prior: np.ndarray, cfg: Config) -> np.ndarray:
    """C_i = min(couple_weight * |d_i - p_i|, couple_cap) of citizens ``genes`` (B, P, n) against the
    prior genes ``prior`` (B, n); shape ``(B, P, n)`` int64."""
    diff = np.asarray(genes, dtype=np.int64) - np.asarray(prior, dtype=np.int64)[:, None, :]
    return np.minimum(cfg.couple_weight * np.abs(diff), cfg.couple_cap)


def evaluate(il: np.ndarray, ir: np.ndarray, genes: np.ndarray, cfg: Config, prior=None,
             coupled=None) -> np.ndarray:
    """Segment costs S_i, shape ``(B, P, n)`` int64, of citizens ``genes`` ``(B, P, n)``.

    With ``cfg.couple_weight`` > 0 and ``prior`` (B, n) given, the lines whose boolean ``coupled``
    (B,) is set (default all) add the coupling term :func:`coupling` to each segment."""
    e, o, u = evaluate_parts(il, ir, genes, cfg)
    seg = cfg.w1 * e + cfg.w2 * o + cfg.w3 * u
    if cfg.couple_weight and prior is not None:
        c = coupling(genes, prior, cfg)
        if coupled is not None:
            c *= np.asarray(coupled, dtype=bool)[:, None, None]
        seg = seg + c
    return seg


def total(il, ir, genes, cfg: Config, prior=None, coupled=None) -> np.ndarray:
    """Total cost of each citizen, shape ``(B, P)``."""
    return evaluate(il, ir, genes, cfg, prior, coupled).sum(-1)
