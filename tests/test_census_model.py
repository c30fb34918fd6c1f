"""The census matching term and the coupling to the seed (issue 19) in the golden model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from golden import preset
from golden.census import census, census_offsets
from golden.config import ConfigError
from golden.dp import solve
from golden.fitness import coupling, evaluate, popcount
from golden.frame import matcher_lines
from golden.ga import local_costs, match_lines


def test_census_known_answer():
    """Hand-worked codes of an 11-pixel line; bit k compares the neighbour at offset j_k."""
    line = np.array([9, 9, 3, 250, 9, 9, 200, 9, 1, 9, 9])
    assert census_offsets(8) == (-4, -3, -2, -1, 1, 2, 3, 4)
    code = census(line[None])[0]
    # pixel 3 (250): no neighbour is brighter
    assert code[3] == 0
    # pixel 2 (3): every neighbour is brighter: 9, 9, 9 (clamped to pixel 0), 9, 250, 9, 9, 200
    assert code[2] == 0xFF
    # pixel 8 (1): every neighbour is brighter; offsets +3, +4 clamp to pixel 10 (9)
    assert code[8] == 0xFF
    # pixel 0 (9): offsets -4..-1 clamp to itself (not brighter); +1 9 no, +2 3 no, +3 250 yes, +4 9 no
    assert code[0] == 1 << 6


def test_census_ignores_gain_and_offset():
    rng = np.random.default_rng(1)
    line = rng.integers(0, 120, (3, 64))
    assert np.array_equal(census(line), census(2 * line + 7))


def test_mirroring_keeps_hamming_distances():
    """The matcher mirrors the codes of both lines: bit order reverses, distances stay."""
    rng = np.random.default_rng(2)
    a, b = rng.integers(0, 256, (2, 1, 80))
    direct = popcount(census(a) ^ census(b))
    mirrored = popcount(census(a[:, ::-1]) ^ census(b[:, ::-1]))[:, ::-1]
    assert np.array_equal(direct, mirrored)


def test_census_cost_and_its_dp_optimum(demo):
    cfg = preset("segment")
    il, ir = matcher_lines(demo[0], demo[1], cfg)
    y = 240
    genes, cost = solve(il[y], ir[y], cfg)
    assert int(evaluate(il[y:y + 1], ir[y:y + 1], genes[None, None], cfg).sum()) == cost
    assert cfg.max_pixel_error == 8 and cfg.stop_threshold == 0


def test_coupling_term_and_exact_recombination(demo):
    """The coupling adds min(w |d_i - p_i|, cap) to segment i; a coupled line's elite cost is exact."""
    cfg = dataclasses.replace(preset("segment"), couple_weight=2, couple_cap=9, mode="custom")
    il, ir = matcher_lines(demo[0], demo[1], cfg)
    rng = np.random.default_rng(3)
    genes = rng.integers(cfg.disp_min, cfg.disp_max + 1, (1, 4, cfg.n_genes))
    prior = rng.integers(cfg.disp_min, cfg.disp_max + 1, (1, cfg.n_genes))
    plain = evaluate(il[:1], ir[:1], genes, cfg)
    coupled = evaluate(il[:1], ir[:1], genes, cfg, prior)
    want = np.minimum(2 * np.abs(genes - prior[:, None]), 9)
    assert np.array_equal(coupled - plain, want) and np.array_equal(coupling(genes, prior, cfg), want)
    assert np.array_equal(evaluate(il[:1], ir[:1], genes, cfg, prior, [False]), plain)
    # two lines, the second seeded (and so coupled) by the first: its reported cost is its elite's
    first = match_lines(il[100:101], ir[100:101], cfg, 0, [100])
    second = match_lines(il[101:102], ir[101:102], cfg, 0, [101], seeds=first.genes.astype(np.int16),
                         seeded=np.array([True]))
    seg = evaluate(il[101:102], ir[101:102], second.genes[:, None].astype(np.int16), cfg,
                   first.genes.astype(np.int16))[:, 0]
    assert np.array_equal(seg, second.seg_costs) and int(seg.sum()) == int(second.cost[0])
    assert local_costs(seg).shape == seg.shape


def test_coupling_needs_the_segment_ga_and_both_values():
    with pytest.raises(ConfigError, match="couple_weight needs the segment GA"):
        preset("paper", couple_weight=1, couple_cap=4)
    with pytest.raises(ConfigError, match="both 0 or both positive"):
        preset("segment", couple_weight=1)
    with pytest.raises(ConfigError, match="needs an even pixel_bits"):
        preset("segment", pixel_bits=7)
