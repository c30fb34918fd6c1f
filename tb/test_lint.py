"""Every RTL block's Verilog passes ``verilator --lint-only -Wall`` with only the waivers listed (with
their reasons) in :data:`sim.hdl.LINT_WAIVERS`, and ``iverilog -g2001 -Wall`` with none: no output at
all from either. Every block of :data:`sim.flow.BLOCKS` is linted as the ``verilog`` command writes it;
a variant it does not write is one line in :data:`VARIANTS`."""

from __future__ import annotations

from functools import partial

import pytest

from golden.config import Config, preset
from rtl.census import Census
from rtl.fitness import Fitness
from rtl.line_engine import LineEngine
from rtl.line_memory import LeftLineMemory, RightLineMemory
from rtl.top import Top
from sim import flow
from sim.hdl import BUILD, SIMULATORS, lint, write_verilog

#: Variants of the blocks that ``seeing-eye verilog`` does not write (other lane counts, the segment
#: preset, the engine without the Top's output hold): (top-level name, a function of the Config
#: returning the component)
VARIANTS = [
    ("left_line_memory_1_lane", partial(LeftLineMemory, lanes=1)),
    ("left_line_memory_5_lanes", partial(LeftLineMemory, lanes=5)),
    ("right_line_memory_1_lane", partial(RightLineMemory, lanes=1)),
    ("fitness_segment", lambda cfg: Fitness(preset("segment"))),  # census_ssd: 16-bit words
    ("census_segment", lambda cfg: Census(preset("segment"))),
    ("line_engine_plain", LineEngine),
    ("line_engine_segment", lambda cfg: LineEngine(preset("segment"))),
    ("line_engine_banked", lambda cfg: LineEngine(cfg, banks=2, camera_order=True)),
    ("top_one_engine", Top),
    ("top_segment", lambda cfg: Top(preset("segment"))),
]


def _lint_clean(path, name):
    for sim in SIMULATORS:
        res = lint(path, name, sim)
        out = (res.stdout + res.stderr).strip()
        assert res.returncode == 0, f"{sim}: {out}"
        assert out == "", f"{sim}: {out}"


@pytest.mark.parametrize("name", [b.name for b in flow.BLOCKS])
def test_lint(name):
    """Each file ``seeing-eye verilog`` writes (the paper preset), linted by both front ends: the same
    text as the command's (sim.flow.block_verilog, elaborated once per design source)."""
    top = flow.module_name(name)
    folder = BUILD / "lint" / name
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{top}.v"
    path.write_text(flow.block_verilog(name, preset("paper")))
    _lint_clean(path, top)


@pytest.mark.parametrize("name,make", VARIANTS, ids=[name for name, _ in VARIANTS])
def test_lint_variant(name, make):
    """One elaboration of the variant (seconds for a Top), linted by both front ends."""
    _lint_clean(write_verilog(make(Config()), name, BUILD / "lint" / name), name)


@pytest.mark.parametrize("sim", SIMULATORS)
def test_lint_reports_a_warning(sim, tmp_path):
    """The check above means something: an implicit net, which both front ends warn about, fails it."""
    bad = tmp_path / "bad.v"
    bad.write_text("module bad(input [3:0] a, output [3:0] y);\n  assign w = a[0];\n"
                   "  assign y = {a[3:1], w};\nendmodule\n")
    res = lint(bad, "bad", sim)
    assert "implicit" in (res.stdout + res.stderr).lower()
