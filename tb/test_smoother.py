"""Smoother (rtl/smoother.py) against golden.smoother.smooth, on Verilator and Icarus."""

from __future__ import annotations

import numpy as np
import pytest

from common import SIMULATORS, BlockTB, checked_scoreboard, pack, random_pause, run_block, unpack
from golden.config import Config
from golden.smoother import smooth
from rtl.smoother import Smoother, pixel_layout

# ---- cocotb side ----------------------------------------------------------------------------
try:
    import cocotb
    from cocotb.triggers import ReadOnly, RisingEdge
    from cocotb_bus.monitors import Monitor
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


def sample_lines(rng, cfg, shortest=3):
    """Directed and random lines: extremes, steps, line lengths ``shortest`` .. width."""
    top = cfg.max_pixel
    w = cfg.width
    lines = [np.zeros(w, int), np.full(w, top), np.tile([0, top], w // 2), np.arange(w) % (top + 1),
             np.array([top, 0, top]), np.array([0, 0, top]), np.array([7, 200, 13, 255]),
             np.array([9, 9, 3, 250, 9, 9, 200, 9, 1, 9, 9])]
    lines = [ln for ln in lines if len(ln) >= shortest]
    lines += [rng.integers(0, top + 1, rng.integers(shortest, 40)) for _ in range(6)]
    lines += [rng.integers(0, top + 1, w) for _ in range(3)]
    return lines


class _LineMonitor(Monitor if cocotb else object):
    """Collects each output line (first .. last) and the cycle of every output pixel; a reset
    drops a line cut off in the middle."""

    def __init__(self, dut, layout):
        self.dut, self.layout = dut, layout
        self.name = "line output"
        self.cycle = 0
        self.out_cycles = []
        super().__init__()

    async def _monitor_recv(self):
        line = None
        cycles = []
        while True:
            await RisingEdge(self.dut.clk)
            await ReadOnly()
            self.cycle += 1
            if int(self.dut.rst.value):
                line, cycles = None, []
                continue
            if not int(self.dut.o__valid.value):
                continue
            px = unpack(self.layout, int(self.dut.o__payload.value))
            if px["first"]:
                assert line is None, "first mark inside a line"
                line = []
            assert line is not None, "output pixel outside a line"
            line.append(px["pixel"])
            cycles.append(self.cycle)
            if px["last"]:
                self.out_cycles += cycles
                self._recv(tuple(line))
                line, cycles = None, []


class SmootherTB(BlockTB):
    """Clock, reset, the pixel source (driver :meth:`drive`, idle cycles before each pixel from
    :attr:`idle`), and the line monitor on the output with its in-order scoreboard against
    golden.smoother.smooth. :attr:`in_cycles` and the monitor's ``out_cycles`` give the latency."""

    #: what the block must give for a line, and the name of its output lines in messages
    what = "smoothed line"

    def model(self, line) -> tuple:
        return tuple(int(v) for v in smooth(np.asarray(line)[None], self.cfg.pixel_bits)[0])

    def output_layout(self):
        """The layout of the block's output flow (the smoother's: the input's)."""
        return pixel_layout(self.cfg)

    def __init__(self, dut):
        super().__init__(dut)
        self.layout = pixel_layout(self.cfg)
        self.dut.i__valid.value = 0
        self.monitor = _LineMonitor(dut, self.output_layout())
        self.expected = []
        self.board = checked_scoreboard(dut, self.what)
        self.board.add_interface(self.monitor, self.expected)
        self.in_cycles = []

    async def drive(self, lines):
        """Send every pixel of ``lines`` with its first and last marks."""
        dut = self.dut
        for line in lines:
            for x, p in enumerate(line):
                for _ in range(next(self.idle)):
                    dut.i__valid.value = 0
                    await RisingEdge(dut.clk)
                dut.i__valid.value = 1
                dut.i__payload.value = pack(self.layout, pixel=int(p), first=int(x == 0),
                                            last=int(x == len(line) - 1))
                self.in_cycles.append(self.monitor.cycle)
                await RisingEdge(dut.clk)
            dut.i__valid.value = 0

    async def run(self, lines, corrupt=False):
        """Expect each line smoothed (``corrupt``: one bit of one pixel of line 1 wrong), drive them,
        let the pipeline drain, check that every line came out and matched."""
        expected = [self.model(line) for line in lines]
        if corrupt:
            wrong = list(expected[1])
            wrong[len(wrong) // 2] ^= 1
            expected[1] = tuple(wrong)
        before = self.board.count
        self.expected.extend(expected)
        await self.drive(lines)
        await self.cycles(8)
        got = self.board.count - before
        assert got == len(lines), f"{got} lines came out, {len(lines)} went in"
        self.board.result  # noqa: B018 - raises if anything is left or wrong

    def check_latency(self, lines, reach: int, latency: int):
        """Each output pixel x leaves exactly ``latency`` cycles after input pixel x + ``reach`` came
        in (past a line's end: one cycle per pixel after its last input)."""
        cin, cout = self.in_cycles, self.monitor.out_cycles
        k = base = 0
        for line in lines:
            n = len(line)
            for x in range(n):
                src = cin[base + min(x + reach, n - 1)] + max(0, x + reach - (n - 1))
                assert cout[k] - src == latency, \
                    f"line pixel {x}: output {cout[k] - src} cycles after its input, not {latency}"
                k += 1
            base += n


if cocotb:

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_back_to_back(dut):
        """Lines of every kind back to back, no idle cycle; latency exactly 3 after pixel x+2."""
        tb = SmootherTB(dut)
        await tb.reset()
        lines = sample_lines(tb.rng, tb.cfg)
        await tb.run(lines)
        tb.check_latency(lines, reach=2, latency=3)

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_idle_cycles(dut):
        """Random idle cycles between pixels (40 % of cycles)."""
        tb = SmootherTB(dut)
        tb.set_idle_generator(random_pause(tb.rng, 0.4))
        await tb.reset()
        await tb.run(sample_lines(tb.rng, tb.cfg))

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_reset_mid_line(dut):
        """Reset in the middle of a line: nothing of it comes out, the next lines are exact."""
        tb = SmootherTB(dut)
        await tb.reset()
        for x in range(10):
            dut.i__valid.value = 1
            dut.i__payload.value = pack(tb.layout, pixel=100 + x, first=int(x == 0))
            await RisingEdge(dut.clk)
        dut.i__valid.value = 0
        await tb.reset()
        for _ in range(5):
            await ReadOnly()
            assert not int(dut.o__valid.value), "output after reset"
            await RisingEdge(dut.clk)
        await tb.run(sample_lines(tb.rng, tb.cfg))

    @cocotb.test(timeout_time=20, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one bit of one pixel) must fail the scoreboard."""
        tb = SmootherTB(dut)
        await tb.reset()
        await tb.run(sample_lines(tb.rng, tb.cfg), corrupt=True)


# ---- pytest side ----------------------------------------------------------------------------
@pytest.mark.parametrize("sim", SIMULATORS)
def test_smoother(sim, request):
    cfg = Config()
    run_block(sim, request, Smoother(cfg), "smoother", "test_smoother", cfg)
