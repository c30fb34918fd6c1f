"""Every RTL block's Verilog passes ``verilator --lint-only -Wall`` with only the waivers listed (with
their reasons) in :data:`sim.hdl.LINT_WAIVERS`, and ``iverilog -g2001 -Wall`` with none: no output at
all from either. Adding a block is one line in :data:`BLOCKS`."""

from __future__ import annotations

from functools import partial

import pytest

from golden.config import Config, preset
from golden.haptic import HapticConfig
from rtl.board import Board
from rtl.census import Census
from rtl.control import Control
from rtl.fitness import Fitness
from rtl.gene_bank import GeneBank
from rtl.haptic import Haptic
from rtl.line_engine import LineEngine
from rtl.line_memory import LeftLineMemory, RightLineMemory
from rtl.operators import CreateGene, Crossover, Mutation
from rtl.rng import RandomSource
from rtl.smoother import Smoother
from rtl.top import Top
from sim.hdl import BUILD, SIMULATORS, lint, write_verilog

#: (top-level name, a function of the Config returning the component)
BLOCKS = [
    ("smoother", Smoother),
    ("random_source", RandomSource),
    ("left_line_memory", LeftLineMemory),
    ("left_line_memory_1_lane", partial(LeftLineMemory, lanes=1)),
    ("left_line_memory_5_lanes", partial(LeftLineMemory, lanes=5)),
    ("right_line_memory", RightLineMemory),
    ("right_line_memory_1_lane", partial(RightLineMemory, lanes=1)),
    ("gene_bank", GeneBank),
    ("fitness", Fitness),
    ("fitness_segment", lambda cfg: Fitness(preset("segment"))),  # census_ssd: 16-bit words
    ("census_segment", lambda cfg: Census(preset("segment"))),
    ("create_gene", CreateGene),
    ("crossover", Crossover),
    ("mutation", Mutation),
    ("control", lambda cfg: Control()),
    ("line_engine", LineEngine),
    ("line_engine_segment", lambda cfg: LineEngine(preset("segment"))),
    ("line_engine_banked", lambda cfg: LineEngine(cfg, banks=2, camera_order=True)),
    ("top", Top),
    ("top_segment", lambda cfg: Top(preset("segment"))),
    ("board", Board),
    ("haptic", lambda cfg: Haptic(HapticConfig())),
]


@pytest.mark.parametrize("name,make", BLOCKS, ids=[name for name, _ in BLOCKS])
def test_lint(name, make):
    """One elaboration of the block (seconds for the Top and the board), linted by both front ends."""
    path = write_verilog(make(Config()), name, BUILD / "lint" / name)
    for sim in SIMULATORS:
        res = lint(path, name, sim)
        out = (res.stdout + res.stderr).strip()
        assert res.returncode == 0, f"{sim}: {out}"
        assert out == "", f"{sim}: {out}"


@pytest.mark.parametrize("sim", SIMULATORS)
def test_lint_reports_a_warning(sim, tmp_path):
    """The check above means something: an implicit net, which both front ends warn about, fails it."""
    bad = tmp_path / "bad.v"
    bad.write_text("module bad(input [3:0] a, output [3:0] y);\n  assign w = a[0];\n"
                   "  assign y = {a[3:1], w};\nendmodule\n")
    res = lint(bad, "bad", sim)
    assert "implicit" in (res.stdout + res.stderr).lower()
