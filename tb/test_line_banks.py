"""LineBanks (rtl/line_banks.py), the scan-line engine's line memories, on Verilator and Icarus.

A harness elaborates the banks on their own: the engine's ports they use become the harness's
ports, the control unit's IDLE is an input (``idle``) and the fitness module's read ports are the
harness's ``left`` and ``right``. The testbench plays the camera and the engine:

* with two pairs, lines go into the pairs alternately, ``line_ready`` and ``lines_waiting`` follow
  the contract of the docstring after every step, ``start`` matches the oldest complete line and
  ``done`` frees its pair; a line is read back (every block, all lanes) while the next one is being
  written into the other pair;
* with one pair, ``line_ready`` is IDLE, ``lines_waiting`` is 0, and a line reads back as written.

Every read is compared with the line as the memories must hold it (pixel k at address W-1-k; the
left camera's line in the Right memory, the right camera's in the Left one).
"""

from __future__ import annotations

import types

import numpy as np
import pytest
from amaranth.hdl import Module
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from common import SIMULATORS, Clocked, env_config, env_json, env_seed, mismatch, pack, run_block, unpack
from golden.config import Config
from rtl.common import LINE_READ_LATENCY

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None

#: Lanes of the harness: fewer than the default 20 keep the Left memory's copies and the build small.
LANES = 4


def harness(cfg: Config, banks: int):
    from rtl.common import lane_read, strobe, word_read
    from rtl.line_banks import LineBanks
    from rtl.smoother import pixel_layout

    class BanksHarness(wiring.Component):
        def __init__(self):
            px = pixel_layout(cfg)
            super().__init__({
                "left_pixels": In(strobe(px)), "right_pixels": In(strobe(px)),
                "start": In(1), "done": In(1), "idle": In(1),
                "left": In(lane_read(cfg, cfg.lanes)), "right": In(word_read(cfg, cfg.lanes)),
                "left_written": Out(1), "right_written": Out(1), "line_ready": Out(1),
                "lines_waiting": Out(range(3)),
            })

        def elaborate(self, platform):
            m = Module()
            reader = types.SimpleNamespace(left=wiring.flipped(self.left), right=wiring.flipped(self.right))
            LineBanks(cfg, banks=banks).elaborate_into(m, self, reader, types.SimpleNamespace(IDLE=self.idle))
            return m

    return BanksHarness()


# ---- cocotb side ----------------------------------------------------------------------------
class BanksBench:
    """Clock, reset, the camera driver, the engine's start/done/idle and the read checker."""

    def __init__(self, dut, corrupt=False):
        from rtl.common import lane_read, word_read
        from rtl.smoother import pixel_layout

        self.dut = dut
        self.cfg = cfg = env_config()
        self.banks = env_json("LINE_BANKS")
        self.seed = env_seed()
        self.rng = np.random.default_rng(self.seed)
        self.corrupt = corrupt
        dut._log.info(f"{self.banks} line-memory pair(s), {cfg.lanes} lanes, seed {self.seed}")
        self.px = pixel_layout(cfg)
        self.addr_layout = lane_read(cfg, cfg.lanes).members["addr"].shape
        self.ldata_layout = lane_read(cfg, cfg.lanes).members["data"].shape
        self.rdata_layout = word_read(cfg, cfg.lanes).members["data"].shape
        self.clock = Clocked(dut)

    async def start(self):
        d = self.dut
        for s in (d.left_pixels__valid, d.right_pixels__valid, d.start, d.done, d.left__addr, d.right__addr):
            s.value = 0
        d.idle.value = 1
        await self.clock.reset()

    def new_line(self):
        return [self.rng.integers(0, self.cfg.max_pixel + 1, self.cfg.width) for _ in range(2)]

    async def load(self, line):
        """Both cameras' pixels of ``line`` (left, right), one per cycle; checks the written flags
        rise together one cycle after the last pixel."""
        d, w = self.dut, self.cfg.width
        left, right = line
        for x in range(w):
            await FallingEdge(d.clk)
            d.left_pixels__payload.value = pack(self.px, pixel=int(left[x]), first=int(x == 0),
                                                last=int(x == w - 1))
            d.right_pixels__payload.value = pack(self.px, pixel=int(right[x]), first=int(x == 0),
                                                 last=int(x == w - 1))
            d.left_pixels__valid.value = 1
            d.right_pixels__valid.value = 1
        await FallingEdge(d.clk)
        d.left_pixels__valid.value = 0
        d.right_pixels__valid.value = 0
        await ReadOnly()
        got = (int(d.left_written.value), int(d.right_written.value))
        assert got == (1, 1), f"written flags (left, right) one cycle after the last pixel: {got}"

    async def pulse(self, name: str, idle_after: int):
        """One cycle of ``start`` or ``done``; then ``idle`` (the engine's IDLE) is ``idle_after``."""
        d = self.dut
        await FallingEdge(d.clk)
        getattr(d, name).value = 1
        await FallingEdge(d.clk)
        getattr(d, name).value = 0
        d.idle.value = idle_after

    async def expect_status(self, ready: int, waiting: int, what: str):
        d = self.dut
        await FallingEdge(d.clk)
        await ReadOnly()
        got = (int(d.line_ready.value), int(d.lines_waiting.value))
        exp = (ready, waiting)
        assert got == exp, f"{what}: (line_ready, lines_waiting) = {got}, expected {exp}"

    async def read_back(self, line, what: str):
        """Every block of the line through both read ports, compared with the memories' contents."""
        d, cfg = self.dut, self.cfg
        lanes, w = cfg.lanes, cfg.width
        left, right = line
        il = np.asarray(right)[::-1].copy()  # the Left memory holds the right camera's line, mirrored
        ir = np.asarray(left)[::-1].copy()
        if self.corrupt:
            il[w // 2] ^= 1
        got_l, got_r, exp_l, exp_r = [], [], [], []
        order = self.rng.permutation(w)  # every pixel once through the Left lanes, in random lanes
        for a in range(w // lanes):
            addrs = [int(v) for v in order[a * lanes:(a + 1) * lanes]]
            await FallingEdge(d.clk)
            d.left__addr.value = self.addr_layout.const(addrs).as_bits()
            d.right__addr.value = a
            for _ in range(LINE_READ_LATENCY):  # the addresses held until their data arrives
                await FallingEdge(d.clk)
            await ReadOnly()
            ld = unpack(self.ldata_layout, int(d.left__data.value))
            rd = unpack(self.rdata_layout, int(d.right__data.value))
            got_l += [ld[k] for k in range(lanes)]
            got_r += [rd[k] for k in range(lanes)]
            exp_l += [int(il[x]) for x in addrs]
            exp_r += [int(v) for v in ir[a * lanes:(a + 1) * lanes]]
        for msg in (mismatch(f"{what}, Left memory reads", got_l, exp_l),
                    mismatch(f"{what}, Right memory words", got_r, exp_r)):
            assert msg is None, msg


if cocotb is not None:

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_banks(dut):
        """Lines through the pair(s): claiming, waiting, matching the oldest, freeing with done."""
        b = BanksBench(dut)
        await b.start()
        if b.banks == 1:
            await b.expect_status(1, 0, "after reset")
            line = b.new_line()
            await b.load(line)
            await b.read_back(line, "the line")
            await b.pulse("start", idle_after=0)
            await b.expect_status(0, 0, "matching")
            await b.read_back(line, "the line while matched")
            await b.pulse("done", idle_after=1)
            await b.expect_status(1, 0, "after done")
            return
        lines = [b.new_line() for _ in range(3)]
        await b.expect_status(1, 0, "after reset")
        await b.load(lines[0])
        await b.expect_status(1, 1, "line 0 in pair 0")
        await b.load(lines[1])
        await b.expect_status(0, 2, "line 1 in pair 1, both pairs claimed")
        await b.pulse("start", idle_after=0)
        await b.expect_status(0, 1, "matching line 0")
        await b.read_back(lines[0], "line 0")
        await b.pulse("done", idle_after=1)
        await b.expect_status(1, 1, "line 0 done, pair 0 free")
        await b.pulse("start", idle_after=0)
        await b.expect_status(1, 0, "matching line 1")
        loading = cocotb.start_soon(b.load(lines[2]))  # line 2 into pair 0 while line 1 is read
        await b.read_back(lines[1], "line 1 while line 2 arrives")
        await loading
        await b.expect_status(0, 1, "line 2 in pair 0 while line 1 is matched")
        await b.pulse("done", idle_after=1)
        await b.expect_status(1, 1, "line 1 done")
        await b.pulse("start", idle_after=0)
        await b.read_back(lines[2], "line 2")
        await b.pulse("done", idle_after=1)
        await b.expect_status(1, 0, "all lines done")

    @cocotb.test(timeout_time=20, timeout_unit="ms", expect_fail=True)
    async def check_read_check_fails(dut):
        """A deliberately wrong expected line (one bit of one pixel) must fail the read check."""
        b = BanksBench(dut, corrupt=True)
        await b.start()
        line = b.new_line()
        await b.load(line)
        if b.banks == 2:
            await b.pulse("start", idle_after=0)
        await b.read_back(line, "the corrupted line")


# ---- pytest side ----------------------------------------------------------------------------
@pytest.mark.parametrize("sim", SIMULATORS)
@pytest.mark.parametrize("banks", [1, 2])
def test_line_banks(banks, sim, request):
    cfg = Config(lanes=LANES)
    run_block(sim, request, harness(cfg, banks), "line_banks", "test_line_banks", cfg, LINE_BANKS=banks)


def test_line_banks_refuses_bad_banks():
    from rtl.line_banks import LineBanks

    for bad in (0, 3, "2"):
        with pytest.raises(ValueError, match=rf"^banks must be 1 or 2, not {bad!r}$"):
            LineBanks(Config(), banks=bad)
