"""How far the integer cost of golden.fitness departs from equation (7) as printed."""

import dataclasses

import numpy as np

from golden import preset
from golden.dp import solve
from golden.fitness import evaluate_parts, total
from golden.frame import matcher_lines
from golden.reference import cost_float
from golden.smoother import smooth_float

#: Measured on the motorcycle pair (every 40th line; the DP optimum and 5 random citizens per line),
#: integer minus float, relative to the float reference:
#:   matching term alone (nearest pixel against linear interpolation): -10 % .. +5 %;
#:   ordering and uniqueness alone: integer positions undercount violations where the real-valued
#:   disparity falls faster than one pixel per pixel (down to -90 % of a small count);
#:   whole cost: median -1.5 % (optimal citizens) and -2.5 % (random), worst -34 %.
BOUND_MATCH = 0.12
BOUND_MEDIAN = 0.05
BOUND_WORST = 0.40


def _relative(cfg, il, ir, genes):
    exact = total(il[None], ir[None], genes[None], cfg)[0]
    ref = cost_float(il, ir, genes, cfg)
    return (exact - ref) / np.maximum(ref, 1)


def test_reference_agrees_on_smooth_fields():
    cfg = preset("paper")
    x = np.arange(cfg.width)
    ir = (128 + 100 * np.sin(x / 9.0)).round().astype(int)
    il = np.roll(ir, 5)  # a pure shift of 5: integer disparities read exact pixels
    genes = np.full((1, cfg.n_genes), 5)
    exact = total(il[None], ir[None], genes[None], cfg)[0, 0]
    ref = cost_float(il, ir, genes, cfg)[0]
    assert abs(exact - ref) < 1e-6


def test_reference_bound_on_real_lines(demo):
    left, right, _ = demo
    cfg = preset("paper")
    match_only = dataclasses.replace(cfg, w2=0, w3=0)
    il, ir = matcher_lines(left, right, cfg)
    rng = np.random.default_rng(0)
    whole, match = [], []
    for y in range(20, 480, 40):
        g, _ = solve(il[y], ir[y], cfg)
        citizens = np.concatenate([g[None], rng.integers(cfg.disp_min, cfg.disp_max + 1, (5, cfg.n_genes))])
        whole.extend(_relative(cfg, il[y], ir[y], citizens))
        match.extend(_relative(match_only, il[y], ir[y], citizens))
    whole, match = np.abs(whole), np.abs(match)
    print(f"relative departure: whole cost median {np.median(whole):.3f} max {whole.max():.3f}; "
          f"matching term max {match.max():.3f}")
    assert match.max() < BOUND_MATCH
    assert np.median(whole) < BOUND_MEDIAN
    assert whole.max() < BOUND_WORST


def test_float_smoothing_changes_little(demo):
    left, right, _ = demo
    cfg = preset("paper")
    il, ir = matcher_lines(left, right, cfg)
    ilf, irf = smooth_float(right)[:, ::-1], smooth_float(left)[:, ::-1]
    for y in (100, 300):
        g, _ = solve(il[y], ir[y], cfg)
        a = cost_float(il[y], ir[y], g, cfg)[0]
        b = cost_float(ilf[y], irf[y], g, cfg)[0]
        assert abs(a - b) / a < 0.05


def test_uniqueness_is_exact_for_monotone_positions():
    cfg = preset("paper")
    z = np.zeros(cfg.width, int)
    genes = np.linspace(40, 10, cfg.n_genes).round().astype(int)  # falls slowly: Y non-decreasing
    _, o, u = evaluate_parts(z[None], z[None], genes[None, None], cfg)
    d = np.interp(np.arange(cfg.width), np.arange(cfg.n_genes) * cfg.spacing, genes)
    y = np.floor(np.arange(cfg.width) + d + 0.5)
    assert o.sum() == 0
    assert u.sum() == cfg.width - len(np.unique(y))
