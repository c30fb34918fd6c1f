import dataclasses

import numpy as np
import pytest

from golden import Config
from golden.fitness import evaluate, evaluate_parts, total
from golden.spline import disparity_float, disparity_int, numerator, round_table

SMALL = Config(width=60, spacing=20, disp_min=0, disp_max=15, mode="paper")  # 3 genes


def test_hand_worked_spline():
    g = np.array([0, 10, 4])
    n = numerator(g, SMALL)
    # segment 0: 0*20 + 10*r; segment 1: 10*20 + (4-10)*r; segment 2 holds gene 2
    assert n[:3].tolist() == [0, 10, 20] and n[19] == 190
    assert n[20] == 200 and n[21] == 194 and n[39] == 200 - 6 * 19
    assert np.all(n[40:] == 80)
    d = disparity_int(g, SMALL)
    assert d[:4].tolist() == [0, 1, 1, 2]  # 0, 0.5 -> 1 (halves up), 1.0, 1.5 -> 2
    assert d[21] == 10 and d[22] == 9  # 9.7 -> 10, 9.4 -> 9
    assert np.allclose(disparity_float(g, SMALL), n / 20)


def test_round_table_equals_formula():
    cfg = Config()
    q = round_table(cfg)
    r = np.arange(cfg.spacing)[:, None]
    big = cfg.disp_levels - 1
    dd = np.arange(-big, big + 1)[None, :]
    assert np.array_equal(q, np.floor((dd * r + 10) / 20).astype(int))


def test_disparity_stays_in_limit(rng):
    cfg = Config()
    g = rng.integers(cfg.disp_min, cfg.disp_max + 1, (50, cfg.n_genes))
    d = disparity_int(g, cfg)
    assert d.min() >= cfg.disp_min and d.max() <= cfg.disp_max


def line_pair(il, ir):
    return np.array([il]), np.array([ir])


def test_identical_lines_constant_zero_cost():
    il = np.arange(60) * 4
    assert total(*line_pair(il, il), np.zeros((1, 1, 3), int), SMALL)[0, 0] == 0


def test_matching_term_and_clamp():
    # I_l(x + 3) = I_r(x): disparity 3 matches wherever x + 3 is on the line (x <= 56);
    # x = 57..59 read the clamped end pixel I_l(59) = I_r(56)
    ir = (np.arange(60) * 7) % 256
    il = np.concatenate([[0, 0, 0], ir[:-3]])
    e, o, u = evaluate_parts(*line_pair(il, ir), np.full((1, 1, 3), 3), SMALL)
    tail = sum(int(ir[56] - ir[x]) ** 2 for x in (57, 58, 59))
    assert e[0, 0].tolist() == [0, 0, tail] and o.sum() == 0 and u.sum() == 0
    e2, _, _ = evaluate_parts(*line_pair(il, ir), np.full((1, 1, 3), 5), SMALL)
    assert e2.sum() > 0
    # clamped reads: disparity 15 at the last pixels reads il[59]
    e3, _, _ = evaluate_parts(*line_pair(np.full(60, 9), np.full(60, 2)), np.full((1, 1, 3), 15), SMALL)
    assert e3[0, 0].tolist() == [20 * 49] * 3
    sad = dataclasses.replace(SMALL, match="sad")
    e4, _, _ = evaluate_parts(*line_pair(np.full(60, 9), np.full(60, 2)), np.full((1, 1, 3), 15), sad)
    assert e4[0, 0].tolist() == [20 * 7] * 3


def test_ordering_and_uniqueness_counts():
    z = np.zeros(60, int)
    # genes 15 -> 0 over segment 0: d falls 15 in 20 pixels, 0.75 per pixel: Y steps by +1, 0, ...
    g = np.array([[[15, 0, 0]]])
    d = disparity_int(g[0, 0], SMALL)
    y = np.arange(60) + d
    steps = np.diff(y)
    e, o, u = evaluate_parts(*line_pair(z, z), g, SMALL)
    assert o[0, 0, 0] == np.sum(steps[:20] < 0) and u[0, 0, 0] == np.sum(steps[:20] == 0)
    assert u[0, 0, 0] == 15 and o[0, 0, 0] == 0  # 15 pixels land on an already used position
    # a steep fall between segments 0 and 1 (15 at x = 19 ... 0 at x = 20): Y drops by 14 once
    g2 = np.array([[[15, 15, 0]]])
    _, o2, u2 = evaluate_parts(*line_pair(z, z), g2, SMALL)
    assert o2[0, 0, 1] == np.sum(np.diff(np.arange(60) + disparity_int(g2[0, 0], SMALL))[20:40] < 0)
    g3 = np.array([[[15, 0, 0]]])
    cost = evaluate(*line_pair(z, z), g3, SMALL)
    assert cost[0, 0, 0] == SMALL.w3 * 15


def test_pair_at_segment_boundary_belongs_to_left_segment():
    z = np.zeros(60, int)
    g = np.array([[[5, 5, 0]]])  # d jumps 5 -> 0 inside segment 1 only
    _, o, _ = evaluate_parts(*line_pair(z, z), g, SMALL)
    assert o[0, 0, 0] == 0
    g = np.array([[[5, 0, 0]]])  # segment 0 ends at d(19) = round(5 * 1 / 20) = 0 -> 0 at x = 20
    _, o, u = evaluate_parts(*line_pair(z, z), g, SMALL)
    assert u[0, 0, 0] == 5 and o[0, 0, 0] == 0


def test_genes_outside_limit_refused():
    z = np.zeros((1, 60), int)
    with pytest.raises(ValueError, match="disparity limit"):
        evaluate(z, z, np.full((1, 1, 3), 16), SMALL)


def test_segment_cost_depends_only_on_its_two_genes(rng, demo_lines):
    cfg = Config()
    il, ir = demo_lines
    g = rng.integers(0, 64, (1, 2, cfg.n_genes))
    g[0, 1] = g[0, 0]
    g[0, 1, 10] = (g[0, 0, 10] + 7) % 64  # change gene 10: only segments 9 and 10 may change
    s = evaluate(il[200:201], ir[200:201], g, cfg)[0]
    changed = np.flatnonzero(s[0] != s[1])
    assert set(changed.tolist()) <= {9, 10}
