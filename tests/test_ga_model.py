import dataclasses
import itertools

import numpy as np
import pytest

from golden import Config, preset
from golden.dp import solve
from golden.fitness import evaluate, total
from golden.frame import match_frame
from golden.ga import (
    create,
    create_table,
    crossover,
    local_costs,
    match_lines,
    max_bytes,
    mutate,
    mutate_table,
    step,
    step_table,
)
from golden.rng import RND10, RND32, RND100, RND256


def test_create_table_reads_signed_bytes():
    cfg = Config()
    t = create_table(cfg)
    # 0x80 is -128 -> disp_min; 0x7F is +127 -> disp_max; 0x00 is 0 -> the middle of the range
    assert (t[0x80], t[0x7F], t[0x00], t[0xFF]) == (0, 63, 32, 31)
    assert np.bincount(t - cfg.disp_min).tolist() == [4] * 64


def test_mutate_table_reads_unsigned_bytes():
    t = mutate_table(Config())
    assert (t[0], t[3], t[4], t[255]) == (0, 0, 1, 63)


def test_step_table():
    cfg = Config()
    t = step_table(cfg)
    assert t[0] == cfg.steps[0] and t[7] == cfg.steps[0] and t[8] == cfg.steps[1] and t[255] == cfg.steps[31]
    g = np.array([0, 63, 30])
    assert step(g, np.array([0, 255, 128]), cfg).tolist() == [0, 63, 30 + cfg.steps[16]]


def test_operators_hand_worked():
    cfg = Config(width=100, spacing=20)
    a, b = np.array([1, 2, 3, 4, 5]), np.array([9, 8, 7, 6, 5])
    assert crossover(a, b, 2).tolist() == [1, 2, 7, 6, 5]
    assert crossover(a, b, 0).tolist() == b.tolist()
    assert mutate(a, 3, 255, cfg).tolist() == [1, 2, 3, 63, 5]
    assert create(np.array([0x80, 0x7F]), cfg).tolist() == [0, 63]


def test_local_costs():
    s = np.array([[1, 2, 3, 4]])
    assert local_costs(s).tolist() == [[1, 3, 5, 7]]


def test_paper_ga_follows_figure3_by_hand(rng):
    """Replay the paper GA draw by draw in plain Python against the vectorised model."""
    # random lines cost about 2 x 256**2 / 12 = 10923 per pixel: this threshold keeps about half
    cfg = Config(width=100, height=1, generations=4, good_cost_per_pixel=10900)
    il = rng.integers(0, 256, (1, 100))
    ir = rng.integers(0, 256, (1, 100))
    res = match_lines(il, ir, cfg, frame_seed=9, trace=True)
    trace = iter(res.trace[0])

    def draw(kind):
        k, raw, _ = next(trace)
        assert k == kind
        return raw

    t100 = lambda b: (b * 100) >> 8  # noqa: E731
    pop = [[int(create_table(cfg)[draw(RND256)]) for _ in range(cfg.n_genes)] for _ in range(10)]
    for gen in range(cfg.generations):
        costs = total(il, ir, np.array([pop]), cfg)[0]
        assert costs.tolist() == res.citizen_costs[0, gen].tolist()
        if costs.min() < cfg.stop_threshold or gen == cfg.generations - 1:
            break
        for c in range(10):
            if costs[c] <= cfg.good_threshold:
                continue
            if t100(draw(RND100)) < cfg.p_crossover:
                partner = (draw(RND10) * 10) >> 8
                start = (draw(RND32) * cfg.n_genes) >> 8
                pop[c] = pop[c][:start] + pop[partner][start:]
            elif t100(draw(RND100)) < cfg.p_mutation:
                src = (draw(RND10) * 10) >> 8
                pos = (draw(RND32) * cfg.n_genes) >> 8
                pop[c] = list(pop[src])
                pop[c][pos] = int(mutate_table(cfg)[draw(RND256)])
            else:
                pop[c] = [int(create_table(cfg)[draw(RND256)]) for _ in range(cfg.n_genes)]
    assert next(trace, None) is None
    best = int(np.argmin(costs))
    assert res.genes[0].tolist() == pop[best]
    assert res.bytes_consumed[0] == 4 + len(res.trace[0])


def test_deterministic_and_seed_sensitive(demo_lines):
    il, ir = demo_lines
    ys = np.array([10, 250, 400])
    for mode in ("paper", "segment"):
        cfg = preset(mode)
        a = match_lines(il[ys], ir[ys], cfg, 5, ys)
        b = match_lines(il[ys], ir[ys], cfg, 5, ys)
        c = match_lines(il[ys], ir[ys], cfg, 6, ys)
        assert np.array_equal(a.genes, b.genes) and np.array_equal(a.history, b.history)
        assert np.array_equal(a.bytes_consumed, b.bytes_consumed)
        assert not np.array_equal(a.genes, c.genes)


def test_paper_lines_are_independent(demo):
    left, right, _ = demo
    cfg = preset("paper")
    whole = match_frame(left, right, cfg, 3, np.arange(0, 480, 40))
    for y in (0, 200, 440):
        alone = match_frame(left, right, cfg, 3, [y])
        res, k = whole.line_result(y)
        assert np.array_equal(alone.results[0].genes[0], res.genes[k])
        assert np.array_equal(alone.disparity[y], whole.disparity[y])


def test_segment_lines_depend_only_on_their_chain(demo):
    left, right, _ = demo
    cfg = preset("segment")
    a = match_frame(left, right, cfg, 3, np.arange(100, 106))
    b = match_frame(left, right, cfg, 3, np.arange(100, 106))
    assert np.array_equal(a.disparity, b.disparity, equal_nan=True)
    # the first line of a chain has no seed: alone, it gives the same result
    c = match_frame(left, right, cfg, 3, [100])
    assert np.array_equal(a.disparity[100], c.disparity[100])
    lag2 = match_frame(left, right, dataclasses.replace(cfg, seed_lag=2), 3, np.arange(100, 106))
    # with a lag of 2, lines 100 and 101 both start unseeded
    assert np.array_equal(lag2.disparity[101], match_frame(left, right, cfg, 3, [101]).disparity[101])


def test_segment_elite_costs_are_exact_and_never_rise(demo_lines):
    il, ir = demo_lines
    cfg = preset("segment")
    ys = np.arange(150, 480, 60)
    res = match_lines(il[ys], ir[ys], cfg, 1, ys)
    again = evaluate(il[ys], ir[ys], res.genes[:, None].astype(int), cfg)[:, 0]
    assert np.array_equal(again, res.seg_costs)
    for k in range(len(ys)):
        h = res.history[k][res.history[k] >= 0]
        assert np.all(np.diff(h) <= 0)


def test_segment_seed_is_used():
    cfg = preset("segment", width=100, generations=4)
    il = np.tile(np.arange(100) * 2, (1, 1))
    ir = il.copy()
    seed = np.full((1, cfg.n_genes), 0)
    res = match_lines(il, ir, cfg, 0, seeds=seed, seeded=np.array([True]))
    assert res.cost[0] == 0 and np.all(res.genes == 0)


@pytest.mark.parametrize("mode", ["paper", "segment"])
def test_work_within_budget_and_bytes_bounded(mode, demo_lines):
    il, ir = demo_lines
    cfg = preset(mode)
    ys = np.arange(0, 480, 48)
    res = match_lines(il[ys], ir[ys], cfg, 2, ys)
    # the paper's budget of 10 citizens x 100 generations a line (the segment mode caps its own
    # generations lower, issue 17, and spends its sweep on top of them)
    paper = preset("paper")
    assert np.all(res.evaluations * cfg.width <= paper.population * paper.generations * cfg.width)
    if mode == "segment":  # the sweep, the elite, the mutants of every generation run
        levels = (cfg.disp_max - cfg.disp_min) // cfg.sweep_step + 1
        assert np.array_equal(res.evaluations, levels + 1 + res.generations * (cfg.population - 1))
    assert np.all(res.bytes_consumed <= max_bytes(cfg))
    assert np.all(res.generations <= cfg.generations)


def test_dp_is_the_exact_minimum():
    cfg = Config(width=60, spacing=20, disp_min=0, disp_max=7)
    rng = np.random.default_rng(7)
    for _ in range(3):
        il = rng.integers(0, 256, (1, 60))
        ir = np.roll(il, 2) // 2 + rng.integers(0, 40, (1, 60))
        genes, cost = solve(il[0], ir[0], cfg)
        allg = np.array(list(itertools.product(range(8), repeat=3)))
        brute = total(il, ir, allg[None], cfg)[0]
        assert cost == brute.min()
        assert total(il, ir, genes[None, None], cfg)[0, 0] == cost


def test_dp_with_a_prior_is_the_exact_minimum_of_the_coupled_cost():
    """solve(..., prior) minimises the cost plus the coupling to the prior genes (issue 19)."""
    cfg = Config(algorithm="segment", width=60, spacing=20, disp_min=0, disp_max=7, couple_weight=3,
                 couple_cap=10)
    rng = np.random.default_rng(8)
    allg = np.array(list(itertools.product(range(8), repeat=3)))
    for _ in range(3):
        il = rng.integers(0, 256, (1, 60))
        ir = np.roll(il, 2) // 2 + rng.integers(0, 40, (1, 60))
        prior = rng.integers(0, 8, (1, 3))
        genes, cost = solve(il[0], ir[0], cfg, prior[0])
        brute = total(il, ir, allg[None], cfg, prior)[0]
        assert cost == brute.min()
        assert total(il, ir, genes[None, None], cfg, prior)[0, 0] == cost
        assert solve(il[0], ir[0], cfg)[1] == total(il, ir, allg[None], cfg)[0].min()


def test_ga_never_beats_the_optimum(demo_lines):
    il, ir = demo_lines
    cfg = preset("segment")
    ys = np.array([60, 240, 420])
    res = match_lines(il[ys], ir[ys], cfg, 0, ys)
    for k, y in enumerate(ys):
        _, best = solve(il[y], ir[y], cfg)
        assert res.cost[k] >= best
