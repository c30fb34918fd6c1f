"""Every RTL block's Verilog passes ``verilator --lint-only -Wall`` with only the waivers listed (with
their reasons) in :data:`sim.hdl.LINT_WAIVERS`. Adding a block is one line in :data:`BLOCKS`."""

from __future__ import annotations

from functools import partial

import pytest

from golden.config import Config, preset
from golden.haptic import HapticConfig
from rtl.board import Board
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
from sim.hdl import BUILD, lint, write_verilog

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
    path = write_verilog(make(Config()), name, BUILD / "lint" / name)
    res = lint(path, name)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert "%Warning" not in out and "%Error" not in out, out
