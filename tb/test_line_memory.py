"""LeftLineMemory and RightLineMemory (rtl/line_memory.py), on Verilator and Icarus.

Two checkers:

* the line check: after a line's ``written`` pulse the testbench reads the whole memory and
  compares it with the golden model's line, :func:`golden.frame.matcher_lines` (the smoothed camera
  line, mirrored; with ``match="census_ssd"`` each word the smoothed pixel and its census code);
* the read scoreboard: every cycle's reads (random addresses, also while a line is being written)
  against a reference memory that applies the block's contract: pixel k of a line at ``W - 1 - k``,
  read-first reads with their data ``rtl.common.LINE_READ_LATENCY`` (2) cycles after the address, in
  a write cycle Left's even lanes return the pixel at the write address, and ``written`` one cycle
  after the ``last`` pixel.
"""

from __future__ import annotations

import os
from collections import deque

import numpy as np
import pytest

from common import (
    SIMULATORS,
    BlockTB,
    checked_scoreboard,
    mismatch,
    no_pause,
    pack,
    random_pause,
    run_block,
    unpack,
)
from golden.census import census
from golden.census import pack as pack_words
from golden.config import Config
from golden.frame import matcher_lines
from golden.smoother import smooth
from rtl.common import LINE_READ_LATENCY
from rtl.smoother import word_layout

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly
    from cocotb_bus.monitors import Monitor
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


# ---- reference of the contract ----------------------------------------------------------------
class LineMemoryModel:
    """The memory as the block's docstring defines it, one cycle at a time."""

    def __init__(self, cfg: Config, kind: str, lanes: int):
        self.cfg, self.kind, self.lanes = cfg, kind, lanes
        self.mem = np.zeros(cfg.width, dtype=np.int64)
        self.reset()

    def reset(self):
        self.in_line, self.k = False, 0

    def write_address(self, pixel):
        """Address of a valid input pixel (pixel, first, last), or None if it is dropped."""
        _, first, _ = pixel
        k = 0 if first else self.k
        if not (first or self.in_line) or k >= self.cfg.width:
            return None
        return self.cfg.width - 1 - k

    def step(self, addrs, pixel):
        """One cycle: reads at ``addrs`` and the input ``pixel`` (None when idle); returns the data
        these reads give (``LINE_READ_LATENCY`` cycles later) and whether ``written`` is high in the
        next cycle."""
        w = self.cfg.width
        waddr = None if pixel is None else self.write_address(pixel)
        if self.kind == "left":
            data = [int(self.mem[a]) for a in addrs]
            if waddr is not None:  # port A of every copy is lent to the write
                for j in range(0, len(data), 2):
                    data[j] = int(self.mem[waddr])
        else:
            (a,) = addrs
            data = [int(v) for v in self.mem[a * self.lanes:(a + 1) * self.lanes]]
        written = False
        if pixel is not None:
            value, first, last = pixel
            if waddr is not None:
                self.mem[waddr] = value
            if first or self.in_line:
                written = bool(last)
                self.k = (0 if first else self.k) + 1
                self.in_line = not last
        assert len(self.mem) == w
        return data, written


# ---- cocotb side ----------------------------------------------------------------------------
class _ReadMonitor(Monitor if cocotb else object):
    """Each cycle: the input pixel and the read addresses of a cycle, with ``written`` of the cycle
    after it and the read data ``LINE_READ_LATENCY`` cycles after it, as
    ``(valid, pixel, first, last, *addrs, written, *data)``."""

    def __init__(self, bench):
        self.bench = bench
        self.name = "line memory reads"
        self.prev = None
        self.waiting = deque()  # cycles whose read data is still in the memory's pipeline
        super().__init__()

    async def _monitor_recv(self):
        b = self.bench
        dut = b.dut
        while True:
            await FallingEdge(dut.clk)
            await ReadOnly()
            if self.prev is not None:
                self.waiting.append((*self.prev, int(dut.written.value)))
            if len(self.waiting) == LINE_READ_LATENCY:
                self._recv((*self.waiting.popleft(), *b.sample_data()))
            if int(dut.rst.value) or not b.armed:  # reads are not reset; the line state is
                self.prev = None
                while self.waiting:  # the writes of cycles whose reads are still in flight
                    valid, pixel, first, last, *rest = self.waiting.popleft()
                    b.model.step(rest[:-1], (pixel, first, last) if valid else None)
                b.model.reset()
                continue
            p = unpack(b.layout, int(dut.i__payload.value))
            self.prev = (int(dut.i__valid.value), p["pixel"], p["first"], p["last"], *b.sample_addrs())


class LineMemoryTB(BlockTB):
    """Clock, reset, the pixel and read-address drivers, the read monitor and its scoreboard."""

    def __init__(self, dut, corrupt_model=False):
        super().__init__(dut)
        cfg = self.cfg
        self.kind = os.environ["LINE_MEMORY"]
        self.lanes = int(os.environ["LINE_MEMORY_LANES"])
        dut._log.info(f"{self.kind} line memory, {self.lanes} lanes")
        self.layout = word_layout(cfg)
        self.xb, self.pb = cfg.x_bits, cfg.word_bits
        self.n_addr = self.lanes if self.kind == "left" else 1
        self.words = cfg.width // self.lanes
        self.idle_inputs()
        self.drive_addrs([0] * self.n_addr)
        self.model = LineMemoryModel(cfg, self.kind, self.lanes)
        self.armed = False
        self.corrupt_at = 700 if corrupt_model else None
        self.checked = 0
        self.mon = _ReadMonitor(self)
        self.board = checked_scoreboard(dut, f"{self.kind} memory cycle")
        self.board.add_interface(self.mon, self.expect)

    async def start(self) -> np.ndarray:
        """Reset, then take the memory's contents (left by an earlier test) as the model's start."""
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        await self.clock.reset()
        snapshot = await self.read_line()
        self.model.mem[:] = snapshot
        self.armed = True
        return snapshot

    async def reset(self):
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        await self.clock.reset()

    # -- the ports
    def sample_addrs(self) -> list[int]:
        v = int(self.dut.r__addr.value)
        return [(v >> (k * self.xb)) & ((1 << self.xb) - 1) for k in range(self.n_addr)]

    def sample_data(self) -> list[int]:
        v = int(self.dut.r__data.value)
        return [(v >> (k * self.pb)) & ((1 << self.pb) - 1) for k in range(self.lanes)]

    def drive_addrs(self, addrs):
        self.dut.r__addr.value = sum(int(a) << (k * self.xb) for k, a in enumerate(addrs))

    def idle_inputs(self):
        self.dut.i__valid.value = 0
        self.dut.i__payload.value = 0

    def expect(self, got):
        """The scoreboard's expectation for one monitored cycle, from the reference model."""
        inputs = got[:4 + self.n_addr]
        valid, pixel, first, last = inputs[:4]
        data, written = self.model.step(list(inputs[4:]), (pixel, first, last) if valid else None)
        exp = (*inputs, int(written), *data)
        self.checked += 1
        if self.checked == self.corrupt_at:
            exp = exp[:-1] + (exp[-1] ^ 1,)
        return exp

    def random_addrs(self, ev):
        """Random reads; while a pixel is written some of them aim at it."""
        waddr = None if ev is None else self.model.write_address(ev)
        if self.kind == "right":
            if waddr is not None and self.rng.random() < 0.3:
                return [waddr // self.lanes]
            return [int(self.rng.integers(0, self.words))]
        addrs = [int(a) for a in self.rng.integers(0, self.cfg.width, self.lanes)]
        if waddr is not None:
            for k in range(self.lanes):
                if self.rng.random() < 0.15:
                    addrs[k] = waddr
        return addrs

    async def cycle(self, ev=None, addrs=None):
        """One cycle (from the falling edge): input pixel ``ev`` = ``(pixel, first, last)`` or None,
        read addresses ``addrs`` or random ones."""
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        if ev is not None:
            value, first, last = ev
            self.dut.i__valid.value = 1
            self.dut.i__payload.value = pack(self.layout, pixel=int(value), first=int(first), last=int(last))
        self.drive_addrs(self.random_addrs(ev) if addrs is None else addrs)

    async def run(self, events):
        for ev in events:
            await self.cycle(ev)

    async def read_line(self) -> np.ndarray:
        """The whole memory, read through the read port(s)."""
        if self.kind == "right":
            reads = [[a] for a in range(self.words)]
        else:
            reads = [list(range(c * self.lanes, (c + 1) * self.lanes)) for c in range(self.words)]
        out = np.zeros(self.cfg.width, dtype=np.int64)
        lat = LINE_READ_LATENCY
        for c in range(len(reads) + lat):
            await self.cycle(None, reads[c] if c < len(reads) else None)
            if c >= lat:
                await ReadOnly()
                prev = reads[c - lat]
                if self.kind == "right":
                    out[prev[0] * self.lanes:(prev[0] + 1) * self.lanes] = self.sample_data()
                else:
                    out[prev] = self.sample_data()
        return out

    def finish(self):
        assert self.checked > 0, "the read scoreboard saw no cycle"
        self.board.result  # noqa: B018 - raises on recorded errors


def line_events(line, idle=None):
    """The input events of one line (smoother output: first on pixel 0, last on the final one),
    with ``next(idle)`` idle cycles (None events) before each pixel (``idle`` None: back to back)."""
    idle = no_pause() if idle is None else idle
    ev = []
    n = len(line)
    for x, p in enumerate(line):
        ev += [None] * next(idle)
        ev.append((int(p), x == 0, x == n - 1))
    return ev


def front_end(cam_line, cfg: Config) -> np.ndarray:
    """The words the Top writes for a camera line: the smoothed pixels, with the census codes
    (``match="census"``) or each pixel with its code (``"census_ssd"``) instead."""
    pixels = smooth(np.asarray(cam_line)[None], cfg.pixel_bits)
    if cfg.match == "census":
        pixels = census(pixels, cfg.pixel_bits)
    elif cfg.match == "census_ssd":
        pixels = pack_words(pixels, census(pixels, cfg.pixel_bits), cfg.pixel_bits)
    return pixels[0]


def word_max(cfg: Config) -> int:
    return (1 << cfg.word_bits) - 1


def golden_row(cam_line, cfg: Config, kind: str) -> np.ndarray:
    """What the memory must hold after ``front_end(cam_line)`` was written: the matcher's line."""
    cam = np.asarray(cam_line)[None]
    il, ir = matcher_lines(cam, cam, cfg)  # I_l from the right camera, I_r from the left one
    return (il if kind == "left" else ir)[0].astype(np.int64)


def camera_lines(rng, cfg: Config):
    top, w = cfg.max_pixel, cfg.width
    return [np.zeros(w, int), np.full(w, top), np.tile([0, top], w // 2), np.arange(w) % (top + 1)] + [
        rng.integers(0, top + 1, w) for _ in range(3)]


async def _lines(dut, corrupt_model=False, corrupt_line=False):
    b = LineMemoryTB(dut, corrupt_model=corrupt_model)
    await b.start()
    for n, cam in enumerate(camera_lines(b.rng, b.cfg)):
        pixels = front_end(cam, b.cfg)
        events = line_events(pixels, random_pause(b.rng, (0.0, 0.3)[n % 2]))
        if n % 3 != 2:  # every third line follows the previous one back to back
            events = [None] * 2 + events
        await b.run(events)
        got = await b.read_line()
        exp = golden_row(cam, b.cfg, b.kind)
        if corrupt_line and n == 3:
            exp[7] ^= 1
        msg = mismatch(f"line {n} in the memory", got, exp)
        assert msg is None, msg
    b.finish()


if cocotb:

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_lines(dut):
        """Lines of 0, 255, alternating, ramps and random pixels, with and without idle cycles and
        back to back; random reads all the time, also at the pixel being written; each line then
        read whole and compared with golden.frame.matcher_lines."""
        await _lines(dut)

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_written_pulse(dut):
        """written: one cycle, right after the last pixel; a read issued in that cycle sees the new
        line at both of its ends."""
        b = LineMemoryTB(dut)
        await b.start()
        cfg, w = b.cfg, b.cfg.width
        cam = b.rng.integers(0, cfg.max_pixel + 1, w)
        exp = golden_row(cam, cfg, b.kind)
        await b.run(line_events(front_end(cam, cfg)))
        ends = [0, b.words - 1] if b.kind == "right" else [0, w - 1] * (b.lanes // 2) + [0] * (b.lanes % 2)
        await b.cycle(None, ends[:b.n_addr])
        await ReadOnly()
        assert int(dut.written.value) == 1, "no written pulse in the cycle after the last pixel"
        await b.cycle(None)
        await ReadOnly()
        assert int(dut.written.value) == 0, "written longer than one cycle"
        for _ in range(LINE_READ_LATENCY - 1):  # the reads' data
            await b.cycle(None)
            await ReadOnly()
        if b.kind == "right":
            want = exp[:b.lanes]
        else:
            want = exp[ends]
        msg = mismatch("reads issued with written", b.sample_data(), want)
        assert msg is None, msg
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_malformed_lines(dut):
        """Pixels before any first are dropped; a line of W + 5 pixels writes only W of them (no
        wrap) and still pulses written; a short line leaves the rest of the previous line."""
        b = LineMemoryTB(dut)
        before = await b.start()
        cfg, w = b.cfg, b.cfg.width
        await b.run([(77, 0, 0), (78, 0, 1)] + [None] * 3)
        msg = mismatch("pixels without a first", await b.read_line(), before)
        assert msg is None, msg
        long = b.rng.integers(0, word_max(cfg) + 1, w + 5)
        await b.run(line_events(long))
        got = await b.read_line()
        exp = np.asarray(long[:w])[::-1].copy()
        msg = mismatch("overlong line", got, exp)
        assert msg is None, msg
        short = b.rng.integers(0, word_max(cfg) + 1, 100)
        await b.run(line_events(short))
        exp[w - 100:] = short[::-1]
        msg = mismatch("short line over the previous one", await b.read_line(), exp)
        assert msg is None, msg
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_reset_mid_line(dut):
        """Reset in the middle of a line: what was written stays, the rest of that line (no first)
        is dropped, and the next line is written whole."""
        b = LineMemoryTB(dut)
        before = await b.start()
        cfg, w = b.cfg, b.cfg.width
        cam = [b.rng.integers(0, cfg.max_pixel + 1, w) for _ in range(2)]
        pixels = front_end(cam[0], cfg)
        ev = line_events(pixels)
        await b.run(ev[:300])
        await b.reset()
        await b.run(ev[300:])
        exp = before.copy()
        exp[w - 300:] = pixels[:300][::-1]
        msg = mismatch("after a reset mid-line", await b.read_line(), exp)
        assert msg is None, msg
        await b.run(line_events(front_end(cam[1], cfg), random_pause(b.rng, 0.2)))
        msg = mismatch("line after reset", await b.read_line(), golden_row(cam[1], cfg, b.kind))
        assert msg is None, msg
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong read expectation (one bit of one pixel) must fail the scoreboard."""
        await _lines(dut, corrupt_model=True)

    @cocotb.test(timeout_time=10, timeout_unit="ms", expect_fail=True)
    async def check_line_check_fails(dut):
        """A deliberately wrong golden line (one bit of one pixel) must fail the line check."""
        await _lines(dut, corrupt_line=True)


# ---- pytest side ----------------------------------------------------------------------------
def _cases():
    """8-bit words on both simulators; 16-bit words (census_ssd: a pixel and its code) in the slow suite
    (in ``make test`` the segment engine's Verilator case writes and reads them)."""
    for match in ("ssd", "census_ssd"):
        for kind in ("left", "right"):
            for sim in SIMULATORS:
                slow = match == "census_ssd"
                ident = f"{kind}-{sim}" if match == "ssd" else f"{kind}-{sim}-{match}"
                yield pytest.param(kind, sim, match, id=ident, marks=[pytest.mark.slow] if slow else [])


@pytest.mark.parametrize("kind, sim, match", list(_cases()))
def test_line_memory(kind, sim, match, request):
    from rtl.line_memory import LeftLineMemory, RightLineMemory

    cfg = Config(match=match)
    cls = LeftLineMemory if kind == "left" else RightLineMemory
    run_block(sim, request, cls(cfg), f"{kind}_line_memory", "test_line_memory", cfg,
              LINE_MEMORY=kind, LINE_MEMORY_LANES=str(cfg.lanes))


def test_line_memory_refuses_bad_parameters():
    from rtl.line_memory import LeftLineMemory, RightLineMemory

    cfg = Config()
    for cls in (LeftLineMemory, RightLineMemory):
        assert cls(cfg).lanes == cfg.lanes
        for bad in (0, -2, True, 2.0):
            with pytest.raises(ValueError, match=rf"^lanes must be a positive integer, not {bad!r}$"):
                cls(cfg, lanes=bad)
        with pytest.raises(TypeError):
            cls(cfg, 4)  # lanes is keyword-only
    with pytest.raises(ValueError, match=r"^lanes 7 must divide the line width 640$"):
        RightLineMemory(cfg, lanes=7)
    assert LeftLineMemory(cfg, lanes=7).copies == 4
