"""The cycle model (golden/cycles.py) and the segment mode's guaranteed frame rate (issue 17).

The model itself is checked against the RTL on Verilator: every line of the engine test
(``tb/test_line_engine.py``) and the co-simulation's lines and frame count (``tb/test_cosim.py``).
Here the golden model runs adversarial pairs through the cycle model: every line stays within the
line bound and every frame within the frame bound, so the recommended mode keeps 30 frames per
second at 100 MHz whatever the cameras see.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from accuracy.io import demo_pair
from golden import preset
from golden.config import SEGMENT_GENERATION_CAP, Config
from golden.cycles import (
    cap_for_rate,
    frame_cycle_bound,
    frame_cycles,
    frame_fps_bound,
    generation_cycles,
    line_cycle_bound,
    line_cycles,
    sweep_levels,
)
from golden.frame import match_frame

CFG = preset("segment")


def test_cap_is_in_the_preset_and_paper_keeps_100():
    assert CFG.generations == SEGMENT_GENERATION_CAP == 14
    assert preset("paper").generations == 100


def test_closed_formula_of_the_docstring():
    """The bound as Config's docstring and docs/throughput.md state it."""
    for over in ({}, {"generations": 7, "sweep_step": 2}, {"generations": 100}, {"disp_max": 127},
                 {"lanes": 10}, {"population": 6}):
        cfg = preset("segment", **over)
        ii, d, a, t = cfg.width // cfg.lanes, cfg.fitness_depth, (cfg.n_genes + 1) // 2, 3
        gen_max = a + 1 + (cfg.population - 2) * max(ii, a + 2) + ii + d + 1 + t + 2
        fixed = 1 + (sweep_levels(cfg) + 1) * ii + 2 * (d + 1) + cfg.width // cfg.lanes + 4
        line = fixed + cfg.generations * gen_max
        assert line_cycle_bound(cfg) == line, over
        lead = 8 + (cfg.pixel_bits // 2 + 1 if cfg.match in ("census", "census_ssd") else 0)  # census blocks
        assert frame_cycle_bound(cfg) == lead + cfg.width + cfg.height * line, over
    assert generation_cycles(CFG, 5, False) == 322
    assert line_cycle_bound(CFG) == 2141 + 322 * 14 == 6649
    assert frame_cycle_bound(CFG) == 3_192_173
    assert frame_cycle_bound(dataclasses.replace(CFG, match="ssd")) == 3_192_168


def test_guaranteed_30_fps_at_100_mhz():
    assert frame_fps_bound(CFG, 100e6) >= 30.0
    # the next cap would break it: the cap is the largest that keeps 30 fps
    assert frame_fps_bound(dataclasses.replace(CFG, generations=CFG.generations + 1), 100e6) < 30.0
    assert cap_for_rate(CFG, 30.0, 100e6) == CFG.generations
    # a wider disparity range lengthens the sweep: 30 fps then needs a lower cap
    wide = preset("segment", disp_max=127)
    capped = dataclasses.replace(wide, generations=cap_for_rate(wide))
    assert frame_fps_bound(wide) < 30.0 <= frame_fps_bound(capped)
    # the stretch configuration of docs/throughput.md: 60 fps
    assert frame_fps_bound(preset("segment", sweep_step=2, generations=7), 100e6) >= 60.0


def test_model_grows_with_the_work():
    """More generations never cost fewer cycles; a seeded start never costs more."""
    for g in range(CFG.generations):
        assert line_cycles(CFG, g + 1, True) > line_cycles(CFG, g, True)
        assert line_cycles(CFG, g, True) <= line_cycles(CFG, g, False)
    assert line_cycles(CFG, CFG.generations, False) == line_cycle_bound(CFG)


def test_paper_mode_is_not_modelled():
    with pytest.raises(ValueError, match="segment GA"):
        line_cycles(Config(), 100, False)


def adversarial(name: str):
    """A pair of 640x480 grey images no camera of a working rig should send."""
    rng = np.random.default_rng(17)
    h, w = CFG.height, CFG.width
    if name == "uniform noise":
        return rng.integers(0, 256, (h, w), dtype=np.uint8), rng.integers(0, 256, (h, w), dtype=np.uint8)
    if name == "flat grey":
        return np.full((h, w), 128, np.uint8), np.full((h, w), 128, np.uint8)
    if name == "saturated white":
        return np.full((h, w), 255, np.uint8), np.full((h, w), 255, np.uint8)
    if name == "vertical stripes":
        stripes = np.where((np.arange(w) // 4) % 2, 255, 0).astype(np.uint8)
        return np.tile(stripes, (h, 1)), np.tile(np.roll(stripes, 3), (h, 1))
    left, right, _, _ = demo_pair(CFG)
    if name == "nothing in common":  # the left camera's scene against another scene upside down
        return left, np.ascontiguousarray(right[::-1, ::-1])
    if name == "cameras swapped":  # every disparity negative: outside the limit
        return right, left
    raise KeyError(name)


PAIRS = ["uniform noise", "flat grey", "saturated white", "vertical stripes", "nothing in common",
         "cameras swapped"]


def line_cycles_of(frame, cfg) -> np.ndarray:
    gens = frame.per_line("generations")
    assert gens.max() <= cfg.generations
    return np.array([line_cycles(cfg, int(g), j > 0) for j, g in enumerate(gens)])


@pytest.mark.parametrize("name", PAIRS)
def test_adversarial_lines_within_the_bound(name):
    """Every 20th line of the pair (seeded in a chain, as the engine runs a subset)."""
    left, right = adversarial(name)
    per_line = line_cycles_of(match_frame(left, right, CFG, 0, np.arange(0, CFG.height, 20)), CFG)
    assert per_line.max() <= line_cycle_bound(CFG)
    print(f"{name}: lines of {per_line.min()} to {per_line.max()} cycles, bound {line_cycle_bound(CFG)}")


@pytest.mark.slow
@pytest.mark.parametrize("name", PAIRS)
def test_adversarial_frames_within_the_bound(name):
    """Whole frames: every line within the line bound, the frame within the frame bound."""
    left, right = adversarial(name)
    per_line = line_cycles_of(match_frame(left, right, CFG, 0), CFG)
    assert per_line.max() <= line_cycle_bound(CFG)
    frame = frame_cycles(CFG, per_line)
    assert frame <= frame_cycle_bound(CFG)
    print(f"{name}: {frame} cycles per frame ({1e8 / frame:.1f} fps), bound {frame_cycle_bound(CFG)}")


def test_uniform_noise_reaches_the_cap():
    """The bound is not loose for noise: its lines run into the cap (the issue's pair needed up to 33
    generations), so the cap is what bounds them."""
    left, right = adversarial("uniform noise")
    frame = match_frame(left, right, CFG, 0, np.arange(0, 40))
    assert frame.per_line("generations").max() == CFG.generations
