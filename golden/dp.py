"""The exact optimum of the integer cost over the same spline, by dynamic programming.

A reference for the evaluation only, not a hardware mode. Segment i's cost S_i depends on genes i and
i + 1 alone (:mod:`golden.fitness`), so the cost of a citizen is a chain, and the Viterbi algorithm
over the disparity levels of each gene finds its minimum exactly:
``A_0(v) = 0``, ``A_(i+1)(v') = min_v A_i(v) + S_i(v, v')``, and the last segment, which depends on
gene n-1 alone, is added at the end. The accumulation runs in float64 (the costs are integers below
2**53, so it is exact).

A coupled line (``couple_weight`` > 0, :func:`golden.fitness.coupling`) adds to gene i the term
``min(couple_weight * |v - p_i|, couple_cap)`` of its prior p (the seed): a cost of gene i alone, so
the chain stays a chain and ``solve(..., prior=p)`` is the exact optimum of the coupled cost.
"""

from __future__ import annotations

import numpy as np

from .config import Config
from .fitness import matching_term
from .spline import round_table

__all__ = ["pair_penalties", "cost_volume", "segment_tables", "prior_terms", "solve", "solve_volume"]


def _lane_disparity(cfg: Config) -> np.ndarray:
    """d[a, b, r]: lane r's integer disparity in a segment whose genes are levels a and b."""
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    q = round_table(cfg)  # (m, 2R+1)
    delta = lv[None, :] - lv[:, None] + cfg.disp_levels - 1
    return lv[:, None, None] + q.T[delta]


def pair_penalties(cfg: Config) -> np.ndarray:
    """w2 * O + w3 * U of a non-last segment with genes (a, b); it does not depend on the pixels."""
    d = _lane_disparity(cfg)
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    nxt = np.broadcast_to(lv[None, :, None], d.shape[:2] + (1,))
    step = np.diff(np.concatenate([d, nxt], axis=-1), axis=-1)  # d(x+1) - d(x)
    return cfg.w2 * (step < -1).sum(-1) + cfg.w3 * (step == -1).sum(-1)


def cost_volume(il: np.ndarray, ir: np.ndarray, cfg: Config) -> np.ndarray:
    """vol[x, v] = w1 x the matching term of pixel x at disparity level v (the clamped read)."""
    il = np.asarray(il, dtype=np.int64)
    ir = np.asarray(ir, dtype=np.int64)
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    x = np.arange(cfg.width)
    left = il[np.clip(x[:, None] + lv[None, :], 0, cfg.width - 1)]  # (W, levels)
    return cfg.w1 * matching_term(left, np.broadcast_to(ir[:, None], left.shape), cfg).astype(np.int64)


def segment_tables(il: np.ndarray, ir: np.ndarray, cfg: Config, vol: np.ndarray | None = None):
    """S[i, a, b] for segments 0 .. n-2 and S_last[a] for the last one, on one line pair.

    ``vol`` replaces the matching term by another cost volume (W, levels), for studies of
    matching terms the hardware does not have."""
    m, n = cfg.spacing, cfg.n_genes
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    vol = cost_volume(il, ir, cfg) if vol is None else vol
    d = _lane_disparity(cfg) - cfg.disp_min  # (a, b, r) level index
    pen = pair_penalties(cfg)
    r = np.arange(m)
    tables = np.empty((n - 1, len(lv), len(lv)), dtype=np.int64)
    for i in range(n - 1):
        tables[i] = vol[i * m + r, d].sum(-1) + pen
    last = vol[(n - 1) * m + r][:, :].sum(0)  # constant disparity, no penalty inside
    return tables, last


def prior_terms(prior, cfg: Config) -> np.ndarray:
    """unary[i, v] = min(couple_weight * |level v - p_i|, couple_cap) of the prior genes ``prior`` (n,),
    zeros without a prior or without coupling."""
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    if prior is None or not cfg.couple_weight:
        return np.zeros((cfg.n_genes, len(lv)), dtype=np.int64)
    diff = np.abs(lv[None, :] - np.asarray(prior, dtype=np.int64)[:, None])
    return np.minimum(cfg.couple_weight * diff, cfg.couple_cap)


def solve(il: np.ndarray, ir: np.ndarray, cfg: Config, prior=None) -> tuple[np.ndarray, int]:
    """(genes, cost) of the exact minimum of the integer cost on one line pair (coupled to the genes
    ``prior`` when given and ``cfg.couple_weight`` > 0)."""
    return solve_volume(cost_volume(il, ir, cfg), cfg, prior)


def solve_volume(vol: np.ndarray, cfg: Config, prior=None) -> tuple[np.ndarray, int]:
    """(genes, cost) of the exact minimum over the spline of a given matching-cost volume (coupled to
    ``prior``, see :func:`prior_terms`)."""
    tables, last = segment_tables(None, None, cfg, vol)
    n, lv = cfg.n_genes, np.arange(cfg.disp_min, cfg.disp_max + 1)
    unary = prior_terms(prior, cfg)
    acc = unary[0].astype(np.float64)
    back = np.zeros((n, len(lv)), dtype=np.int64)
    for i in range(n - 1):
        tot = acc[:, None] + tables[i]
        back[i + 1] = tot.argmin(0)
        acc = tot.min(0) + unary[i + 1]
    acc = acc + last
    g = np.zeros(n, dtype=np.int64)
    g[-1] = acc.argmin()
    for i in range(n - 1, 0, -1):
        g[i - 1] = back[i, g[i]]
    return lv[g].astype(np.int16), int(acc.min())
