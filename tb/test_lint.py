"""Every RTL block's Verilog passes ``verilator --lint-only -Wall`` with only the waivers listed (with
their reasons) in :data:`sim.hdl.LINT_WAIVERS`. Adding a block is one line in :data:`BLOCKS`."""

from __future__ import annotations

from functools import partial

import pytest

from golden.config import Config
from rtl.board import Board
from rtl.gene_bank import GeneBank
from rtl.line_memory import LeftLineMemory, RightLineMemory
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
    ("top", Top),
    ("board", Board),
]


@pytest.mark.parametrize("name,make", BLOCKS, ids=[name for name, _ in BLOCKS])
def test_lint(name, make):
    path = write_verilog(make(Config()), name, BUILD / "lint" / name)
    res = lint(path, name)
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert "%Warning" not in out and "%Error" not in out, out
