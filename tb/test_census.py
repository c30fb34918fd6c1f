"""Census (rtl/census.py) against golden.census.census, on Verilator and Icarus (with
``match="census_ssd"``: each code above its pixel, golden.census.pack).

The testbench is the smoother's (:class:`test_smoother.SmootherTB`: pixel source with idle cycles,
line monitor, in-order scoreboard) with the census as the model; lines of 2R + 1 pixels or more.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from test_smoother import SmootherTB, sample_lines

from common import SIMULATORS, pack, random_pause, run_block
from golden.census import census
from golden.census import pack as pack_words
from golden.config import Config
from rtl.census import Census
from rtl.smoother import word_layout

try:
    import cocotb
    from cocotb.triggers import ReadOnly, RisingEdge
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


class CensusTB(SmootherTB):
    """The smoother's testbench with the census codes as the expected lines."""

    what = "census line"

    def output_layout(self):
        return word_layout(self.cfg)

    def model(self, line) -> tuple:
        pixels = np.asarray(line)[None]
        codes = census(pixels, self.cfg.pixel_bits)
        if self.cfg.match == "census_ssd":
            codes = pack_words(pixels, codes, self.cfg.pixel_bits)
        return tuple(int(v) for v in codes[0])


def _lines(tb):
    return sample_lines(tb.rng, tb.cfg, shortest=tb.cfg.pixel_bits + 1)


if cocotb:

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_back_to_back(dut):
        """Lines of every kind back to back, no idle cycle; the code of pixel x leaves 1 cycle after
        input x + R (the last R codes of a line: one a cycle after the last pixel)."""
        tb = CensusTB(dut)
        await tb.reset()
        lines = _lines(tb)
        await tb.run(lines)
        tb.check_latency(lines, reach=tb.cfg.pixel_bits // 2, latency=1)

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_idle_cycles(dut):
        """Random idle cycles between pixels (40 % of cycles)."""
        tb = CensusTB(dut)
        tb.set_idle_generator(random_pause(tb.rng, 0.4))
        await tb.reset()
        await tb.run(_lines(tb))

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_reset_mid_line(dut):
        """Reset in the middle of a line and in its tail: nothing of it comes out, the next lines are
        exact."""
        tb = CensusTB(dut)
        await tb.reset()
        for cut in (12, 20):
            for x in range(cut):
                dut.i__valid.value = 1
                dut.i__payload.value = pack(tb.layout, pixel=100 + 7 * x, first=int(x == 0),
                                            last=int(x == 19))
                await RisingEdge(dut.clk)
            dut.i__valid.value = 0
            await tb.reset()
            for _ in range(6):
                await ReadOnly()
                assert not int(dut.o__valid.value), "output after reset"
                await RisingEdge(dut.clk)
        await tb.run(_lines(tb))

    @cocotb.test(timeout_time=20, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one bit of one code) must fail the scoreboard."""
        tb = CensusTB(dut)
        await tb.reset()
        await tb.run(_lines(tb), corrupt=True)


# ---- pytest side ----------------------------------------------------------------------------
def _cases():
    """census_ssd (the segment preset's words) on both simulators; the census codes alone (the same
    comparators, without the pixel) in the slow suite, so ``make test`` runs this block twice."""
    for sim in SIMULATORS:
        for match in ("census_ssd", "census"):
            slow = match == "census"
            yield pytest.param(sim, match, id=f"{match}-{sim}", marks=[pytest.mark.slow] if slow else [])


@pytest.mark.parametrize("sim, match", list(_cases()))
def test_census(sim, match, request):
    cfg = dataclasses.replace(Config(), width=80, match=match)
    run_block(sim, request, Census(cfg), "census", "test_census", cfg)
