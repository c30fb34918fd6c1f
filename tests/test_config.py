import dataclasses

import pytest

from golden.config import MODES, Config, ConfigError, preset


def test_paper_defaults():
    cfg = Config()
    assert (cfg.mode, cfg.algorithm) == ("paper", "paper")
    assert (cfg.width, cfg.height, cfg.pixel_bits) == (640, 480, 8)
    assert (cfg.spacing, cfg.n_genes, cfg.population, cfg.generations) == (20, 32, 10, 100)
    assert (cfg.p_crossover, cfg.p_mutation, cfg.gene_bits) == (50, 50, 8)
    assert (cfg.fitness_depth, cfg.lanes) == (11, 20)
    assert cfg.fifo_depth >= 8000
    assert cfg.budget_pixel_evaluations == 307_200_000


def test_widths_cover_worst_case():
    cfg = Config()
    assert cfg.max_pixel_cost == 255 * 255 + 256
    assert cfg.max_cost < 2 ** cfg.cost_bits <= 2 * cfg.max_cost
    assert cfg.cost_bits == 26
    assert cfg.max_segment_cost < 2 ** cfg.segment_cost_bits
    # N = d * m ranges over 0 .. 63 * 20
    assert 2 ** (cfg.disparity_bits - 1) > cfg.disp_max * cfg.spacing


def test_modes_listed_paper_first():
    assert list(MODES)[:2] == ["paper", "segment"]
    seg = preset("segment")
    assert seg.algorithm == "segment" and seg.init_sweep and seg.seed_prev_line


@pytest.mark.parametrize("field,value,message", [
    ("width", 650, "multiple of the control-point spacing"),
    ("spacing", 0, "spacing must be a positive integer"),
    ("disp_max", 200, "signed 8-bit gene range"),
    ("disp_min", 10, "disparity limit 10..5"),
    ("match", "ncc", "match must be"),
    ("fifo_depth", 4096, "at least 8000"),
    ("p_crossover", 101, "percentages"),
    ("mode", "fast", "unknown mode"),
    ("lanes", 3, "lanes 3 must divide the spacing 20 \\(20, 10, 5, 4, 2, 1\\)"),
    ("lanes", 40, "lanes 40 must divide the spacing"),
])
def test_bad_parameters_are_refused(field, value, message):
    kw = {field: value}
    if field == "disp_min":
        kw["disp_max"] = 5
    with pytest.raises(ConfigError, match=message):
        Config(**kw)


def test_config_is_frozen():
    with pytest.raises(dataclasses.FrozenInstanceError):
        Config().width = 320


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown mode"):
        preset("nope")
