"""Smoother (rtl/smoother.py) against golden.smoother.smooth, on Verilator and Icarus."""

from __future__ import annotations

import numpy as np
import pytest

from common import SIMULATORS, Clocked, checked_scoreboard, env_config, env_seed, pack, run_block, unpack
from golden.config import Config
from golden.smoother import smooth

# ---- cocotb side ----------------------------------------------------------------------------
try:
    import cocotb
    from cocotb.triggers import ReadOnly, RisingEdge
    from cocotb_bus.monitors import Monitor
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


def _lines(rng, cfg):
    """Directed and random lines: extremes, steps, line lengths 3 .. width."""
    top = cfg.max_pixel
    w = cfg.width
    lines = [np.zeros(w, int), np.full(w, top), np.tile([0, top], w // 2), np.arange(w) % (top + 1),
             np.array([top, 0, top]), np.array([0, 0, top]), np.array([7, 200, 13, 255])]
    lines += [rng.integers(0, top + 1, rng.integers(3, 40)) for _ in range(6)]
    lines += [rng.integers(0, top + 1, w) for _ in range(3)]
    return lines


class _LineMonitor(Monitor if cocotb else object):
    """Collects each output line (first .. last) and the cycle of every output pixel."""

    def __init__(self, dut, layout):
        self.dut, self.layout = dut, layout
        self.name = "smoother output"
        self.cycle = 0
        self.out_cycles = []
        super().__init__()

    async def _monitor_recv(self):
        line = None
        while True:
            await RisingEdge(self.dut.clk)
            await ReadOnly()
            self.cycle += 1
            if not int(self.dut.o__valid.value):
                continue
            px = unpack(self.layout, int(self.dut.o__payload.value))
            self.out_cycles.append(self.cycle)
            if px["first"]:
                assert line is None, "first mark inside a line"
                line = []
            assert line is not None, "output pixel outside a line"
            line.append(px["pixel"])
            if px["last"]:
                self._recv(tuple(line))
                line = None


async def _drive(dut, tb, layout, lines, rng, idle, mon, in_cycles):
    for line in lines:
        for x, p in enumerate(line):
            while rng.random() < idle:
                dut.i__valid.value = 0
                await RisingEdge(dut.clk)
            dut.i__valid.value = 1
            dut.i__payload.value = pack(layout, pixel=int(p), first=int(x == 0), last=int(x == len(line) - 1))
            in_cycles.append(mon.cycle)
            await RisingEdge(dut.clk)
        dut.i__valid.value = 0
    for _ in range(8):
        await RisingEdge(dut.clk)


async def _run(dut, corrupt=False, idle=0.0):
    from rtl.smoother import pixel_layout

    cfg = env_config()
    rng = np.random.default_rng(env_seed())
    layout = pixel_layout(cfg)
    tb = Clocked(dut)
    dut.i__valid.value = 0
    await tb.reset()
    lines = _lines(rng, cfg)
    expected = [tuple(int(v) for v in smooth(np.asarray(line)[None], cfg.pixel_bits)[0]) for line in lines]
    if corrupt:
        wrong = list(expected[1])
        wrong[len(wrong) // 2] ^= 1
        expected[1] = tuple(wrong)
    board = checked_scoreboard(dut, "smoothed line")
    mon = _LineMonitor(dut, layout)
    board.add_interface(mon, expected)
    in_cycles = []
    await _drive(dut, tb, layout, lines, rng, idle, mon, in_cycles)
    assert board.count == len(lines), f"{board.count} lines came out, {len(lines)} went in"
    board.result  # noqa: B018 - raises if anything is left or wrong
    return lines, in_cycles, mon.out_cycles


if cocotb:

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_back_to_back(dut):
        """Lines of every kind back to back, no idle cycle; latency exactly 3 after pixel x+2."""
        lines, cin, cout = await _run(dut)
        k = 0
        base = 0
        for line in lines:
            n = len(line)
            for x in range(n):
                src = cin[base + min(x + 2, n - 1)] + max(0, x + 2 - (n - 1))
                assert cout[k] - src == 3, f"line pixel {x}: output {cout[k] - src} cycles after its input"
                k += 1
            base += n

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_idle_cycles(dut):
        """Random idle cycles between pixels (40 % of cycles)."""
        await _run(dut, idle=0.4)

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_reset_mid_line(dut):
        """Reset in the middle of a line: nothing of it comes out, the next lines are exact."""
        from rtl.smoother import pixel_layout

        cfg = env_config()
        layout = pixel_layout(cfg)
        tb = Clocked(dut)
        dut.i__valid.value = 0
        await tb.reset()
        for x in range(10):
            dut.i__valid.value = 1
            dut.i__payload.value = pack(layout, pixel=100 + x, first=int(x == 0))
            await RisingEdge(dut.clk)
        dut.i__valid.value = 0
        await tb.reset()
        for _ in range(5):
            await ReadOnly()
            assert not int(dut.o__valid.value), "output after reset"
            await RisingEdge(dut.clk)
        await _run(dut)

    @cocotb.test(timeout_time=20, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one bit of one pixel) must fail the scoreboard."""
        await _run(dut, corrupt=True)


# ---- pytest side ----------------------------------------------------------------------------
@pytest.mark.parametrize("sim", SIMULATORS)
def test_smoother(sim, request):
    from rtl.smoother import Smoother

    cfg = Config()
    run_block(sim, request, Smoother(cfg), "smoother", "test_smoother", cfg)
