"""The census matching term and the coupling to the seed (issue 19) in the golden model."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from golden import preset
from golden.census import census, census_offsets, pack, unpack
from golden.config import ConfigError
from golden.dp import cost_volume, solve
from golden.fitness import coupling, evaluate, matching_term, popcount
from golden.frame import matcher_lines
from golden.ga import local_costs, match_lines
from golden.smoother import smooth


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


@pytest.mark.parametrize("over", [dict(match="census", w2=4, w3=4), dict()], ids=["census", "preset"])
def test_census_cost_and_its_dp_optimum(demo, over):
    """The census cost alone and the segment preset's census_ssd: the GA's cost of the DP's genes is
    the DP's optimum."""
    cfg = preset("segment", **over)
    il, ir = matcher_lines(demo[0], demo[1], cfg)
    y = 240
    genes, cost = solve(il[y], ir[y], cfg)
    assert int(evaluate(il[y:y + 1], ir[y:y + 1], genes[None, None], cfg).sum()) == cost
    assert cfg.max_pixel_error == (8 if over else 64 * 8 + 22 * 22) and cfg.stop_threshold == 0
    assert cfg.match == ("census" if over else "census_ssd")


def test_popcount_table():
    v = np.array([0, 1, 0xFF, 0x100, 0xFFFF, 0x5555, 0x8001])
    assert popcount(v).tolist() == [0, 1, 8, 1, 16, 8, 2]


def test_census_ssd_known_answer():
    """census_ssd: census_weight x Hamming distance + min(|pixel difference|, ssd_clip)**2, on words that
    hold the pixel below its code."""
    cfg = preset("segment", match="census_ssd", census_weight=64, ssd_clip=32)
    assert cfg.word_bits == 16 and cfg.max_pixel_error == 64 * 8 + 32 * 32
    left = pack(np.array([100, 100, 0, 255]), np.array([0b1011, 0, 0xFF, 0]))
    right = pack(np.array([90, 140, 255, 0]), np.array([0b0001, 0, 0, 0xFF]))
    assert left.tolist() == [0b1011 << 8 | 100, 100, 0xFF00, 255]
    assert [v.tolist() for v in unpack(left)] == [[100, 100, 0, 255], [0b1011, 0, 0xFF, 0]]
    # 2 bits x 64 + 10**2; 0 + min(40, 32)**2; 8 x 64 + 32**2 (both ways)
    assert matching_term(left, right, cfg).tolist() == [228, 1024, 1536, 1536]
    other = dataclasses.replace(cfg, census_weight=3, ssd_clip=5, mode="custom")
    assert matching_term(left, right, other).tolist() == [6 + 25, 25, 24 + 25, 24 + 25]


def test_census_ssd_lines_and_cost_volume(demo):
    """The matcher's lines pack the smoothed pixels with their codes; the DP's cost volume and the GA's
    segment costs agree with the term written out pixel by pixel."""
    cfg = preset("segment", match="census_ssd", census_weight=48, ssd_clip=20, w2=256, w3=256)
    il, ir = matcher_lines(demo[0], demo[1], cfg)
    sl, sr = smooth(demo[1]), smooth(demo[0])
    assert np.array_equal(il, pack(sl, census(sl))[:, ::-1])
    assert np.array_equal(ir, pack(sr, census(sr))[:, ::-1])
    y = 200
    vol = cost_volume(il[y], ir[y], cfg)
    (pl, cl), (pr, cr) = unpack(il[y]), unpack(ir[y])
    for x in (0, 17, 333, cfg.width - 1):
        for v in (cfg.disp_min, 9, cfg.disp_max):
            xl = min(max(x + v, 0), cfg.width - 1)
            ham = bin(int(cl[xl]) ^ int(cr[x])).count("1")
            want = 48 * ham + min(abs(int(pl[xl]) - int(pr[x])), 20) ** 2
            assert vol[x, v - cfg.disp_min] == want
    genes, cost = solve(il[y], ir[y], cfg)
    assert int(evaluate(il[y:y + 1], ir[y:y + 1], genes[None, None], cfg).sum()) == cost


def test_census_ssd_checks():
    with pytest.raises(ConfigError, match="ssd_clip must be 1..255"):
        preset("segment", match="census_ssd", ssd_clip=0)
    with pytest.raises(ConfigError, match="ssd_clip must be 1..255"):
        preset("segment", match="census_ssd", ssd_clip=256)
    with pytest.raises(ConfigError, match="census_weight must be a non-negative integer"):
        preset("segment", match="census_ssd", census_weight=-1)
    with pytest.raises(ConfigError, match="needs an even pixel_bits"):
        preset("segment", match="census_ssd", pixel_bits=7)
    assert preset("paper").word_bits == 8 and not preset("paper").uses_census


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
        preset("segment", couple_weight=0)
    with pytest.raises(ConfigError, match="both 0 or both positive"):
        preset("segment", couple_cap=0)
    seg = preset("segment")  # the recommended mode couples each gene to the line before
    assert (seg.couple_weight, seg.couple_cap) == (128, 2048) and seg.max_couple == 2048
    with pytest.raises(ConfigError, match="needs an even pixel_bits"):
        preset("segment", pixel_bits=7)
