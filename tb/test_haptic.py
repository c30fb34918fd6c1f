"""Haptic driver (rtl/haptic.py) against golden.haptic.waveform, on Verilator and Icarus.

The monitor turns the two outputs into transactions, one per edge where either output changes:
``(edge, left, right)``, edges counted from the first rising edge after reset. The golden model
gives the same list from the register writes; a cocotb-bus scoreboard checks them in order.
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest

from common import SIMULATORS, Clocked, checked_scoreboard, env_seed, run_block
from golden.config import Config
from golden.haptic import (
    CTRL,
    ChannelCommand,
    HapticConfig,
    channel_base,
    frame_writes,
    pack_level,
    pack_tap,
    waveform,
)

# ---- cocotb side ----------------------------------------------------------------------------
try:
    import cocotb
    from cocotb.triggers import ClockCycles, ReadOnly, RisingEdge
    from cocotb_bus.monitors import Monitor
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


def env_haptic() -> HapticConfig:
    return HapticConfig(**json.loads(os.environ["HAPTIC_CONFIG"]))


def transitions(out: np.ndarray) -> list:
    """(edge, left, right) at every edge where an output changes (from 0, 0 after reset)."""
    prev = np.concatenate([np.zeros((2, 1), out.dtype), out[:, :-1]], axis=1)
    edges = np.flatnonzero((out != prev).any(axis=0))
    return [(int(e), int(out[0, e]), int(out[1, e])) for e in edges]


def random_writes(rng, n: int, h: HapticConfig, density: float = 0.03) -> list:
    """Random register writes (periods including 0 and 1, taps longer than the period, any duty,
    enable and disable at any time), at most one per edge."""
    on_max, gap_max = (1 << h.on_bits) - 1, (1 << h.gap_bits) - 1
    writes = []
    for e in range(n):
        if rng.random() >= density:
            continue
        c = int(rng.integers(0, 2))
        kind = rng.choice(4, p=[0.3, 0.3, 0.2, 0.2])
        if kind == 0:
            writes.append((e, CTRL, int(rng.integers(0, 4))))
        elif kind == 1:
            short = int(rng.integers(0, 3 * (on_max // 4 + gap_max // 4 + 2)))
            choice = [0, 1, short, short, int(rng.integers(0, 1 << 8))]
            writes.append((e, channel_base(c), int(rng.choice(choice))))
        elif kind == 2:
            writes.append((e, channel_base(c) + 1, pack_tap(rng.integers(0, on_max // 4 + 2),
                                                            rng.integers(0, gap_max // 4 + 2), h)))
        else:
            writes.append((e, channel_base(c) + 2, pack_level(rng.integers(0, h.pwm_levels + 1),
                                                              rng.integers(0, h.max_count + 1), h)))
    return writes


def warning_writes(h: HapticConfig, frames: int = 8, frame_ms: float = 100.0) -> tuple:
    """An obstacle approaching from the right and crossing to the left, then a drop-off, then silence."""
    cmds = []
    for k in range(frames):
        tti = 3.5 - 0.4 * k
        p = np.clip(0.8 - 0.25 * k, -1, 1)
        kind_taps = 1 if k < frames - 3 else 2
        rate = float(np.clip(4 / tti, 1, 8))
        cmds.append((ChannelCommand(rate, min(1, 1 - p), kind_taps),
                     ChannelCommand(rate, min(1, 1 + p), kind_taps)))
    cmds.append((ChannelCommand(), ChannelCommand()))
    edges = [int(k * frame_ms * 1e-3 * h.clock_hz) for k in range(len(cmds))]
    n = edges[-1] + int(0.1 * h.clock_hz)
    return frame_writes(cmds, edges, h), n


class _OutputMonitor(Monitor if cocotb else object):
    """Emits (edge, left, right) whenever an output changes; edge 0 is the first edge after reset."""

    def __init__(self, dut):
        self.dut = dut
        self.name = "haptic outputs"
        self.edge = -1
        self.prev = (0, 0)
        super().__init__()

    async def _monitor_recv(self):
        while True:
            await RisingEdge(self.dut.clk)
            await ReadOnly()
            self.edge += 1
            now = (int(self.dut.vib_left.value), int(self.dut.vib_right.value))
            if now != self.prev:
                self.prev = now
                self._recv((self.edge, *now))


class HapticTB:
    """Clock, reset, the register-bus driver and the output monitor of one Haptic."""

    def __init__(self, dut):
        self.dut = dut
        self.h = env_haptic()
        self.clock = Clocked(dut)
        self.idle()

    def idle(self):
        self.dut.bus__we.value = 0
        self.dut.bus__addr.value = 0
        self.dut.bus__data.value = 0

    async def play(self, writes: list, n: int, corrupt: bool = False) -> None:
        """Reset, drive ``writes`` (edge, addr, data) at their edges for ``n`` edges, check the outputs."""
        self.idle()
        await self.clock.reset()
        expected = transitions(waveform(writes, n, self.h))
        if corrupt:
            e, left, right = expected[len(expected) // 2]
            expected[len(expected) // 2] = (e + 1, left, right)
        n_expected = len(expected)  # the scoreboard consumes the list
        board = checked_scoreboard(self.dut, "output change")
        mon = _OutputMonitor(self.dut)
        board.add_interface(mon, expected)
        cur = 0
        for e, addr, value in sorted(writes):
            if e >= n:
                break
            if e > cur:
                self.idle()
                await ClockCycles(self.dut.clk, e - cur)
                cur = e
            self.dut.bus__we.value = 1
            self.dut.bus__addr.value = addr
            self.dut.bus__data.value = value
            await RisingEdge(self.dut.clk)
            cur += 1
        self.idle()
        if n > cur:
            await ClockCycles(self.dut.clk, n - cur)
        await ReadOnly()
        await RisingEdge(self.dut.clk)  # let the monitor see edge n - 1
        mon.kill()
        assert board.count == n_expected, f"{board.count} output changes seen, {n_expected} expected"
        board.result  # noqa: B018 - raises if anything is left or wrong


if cocotb:

    @cocotb.test(timeout_time=200, timeout_unit="ms")
    async def check_random_schedules(dut):
        """Random register traffic, three times from reset: every output edge exactly as the model."""
        tb = HapticTB(dut)
        rng = np.random.default_rng(env_seed())
        for _ in range(3):
            await tb.play(random_writes(rng, 1500, tb.h), 1500)

    @cocotb.test(timeout_time=200, timeout_unit="ms")
    async def check_warning_sequence(dut):
        """The processor's writes for a warning that changes rate, side and kind, then silence."""
        tb = HapticTB(dut)
        writes, n = warning_writes(tb.h)
        await tb.play(writes, n)

    @cocotb.test(timeout_time=200, timeout_unit="ms")
    async def check_directed_corners(dut):
        """Enable on a tick edge, disable on a period's last tick, changes mid-period, full duty."""
        tb = HapticTB(dut)
        h = tb.h
        t0 = 2 * h.tick_div - 1
        writes = [(0, channel_base(0), 5), (1, channel_base(0) + 1, pack_tap(2, 1, h)),
                  (2, channel_base(0) + 2, pack_level(h.pwm_levels, 2, h)), (t0, CTRL, 1),
                  (t0 + 3, channel_base(0), 3), (t0 + 5 * h.tick_div, CTRL, 0),
                  (t0 + 6 * h.tick_div, CTRL, 3),
                  (t0 + 6 * h.tick_div + 1, CTRL, 3), (t0 + 20 * h.tick_div, channel_base(1), 0)]
        await tb.play(writes, t0 + 40 * h.tick_div)

    @cocotb.test(timeout_time=200, timeout_unit="ms")
    async def check_reset_mid_tap(dut):
        """Reset in the middle of a tap: outputs drop at once and stay low; the next run is exact."""
        tb = HapticTB(dut)
        h = tb.h
        tb.idle()
        await tb.clock.reset()
        setup = ((channel_base(0), h.max_period), (channel_base(0) + 1, pack_tap((1 << h.on_bits) - 1, 1, h)),
                 (channel_base(0) + 2, pack_level(h.pwm_levels, 1, h)),
                 (channel_base(1) + 1, pack_tap(1, 1, h)), (channel_base(1) + 2, pack_level(1, 1, h)),
                 (CTRL, 3))
        for addr, value in setup:
            dut.bus__we.value, dut.bus__addr.value, dut.bus__data.value = 1, addr, value
            await RisingEdge(dut.clk)
        tb.idle()
        await ClockCycles(dut.clk, 3)
        await ReadOnly()
        assert int(dut.vib_left.value) == 1, "left channel not tapping before the reset"
        await RisingEdge(dut.clk)
        dut.rst.value = 1
        for _ in range(3):
            await RisingEdge(dut.clk)
            await ReadOnly()
            assert (int(dut.vib_left.value), int(dut.vib_right.value)) == (0, 0), "output high in reset"
        await RisingEdge(dut.clk)
        dut.rst.value = 0
        for _ in range(4 * h.tick_div + 4):
            await RisingEdge(dut.clk)
            await ReadOnly()
            assert (int(dut.vib_left.value), int(dut.vib_right.value)) == (0, 0), "tapping after reset"
        await RisingEdge(dut.clk)
        rng = np.random.default_rng(env_seed() + 1)
        await tb.play(random_writes(rng, 800, h), 800)

    @cocotb.test(timeout_time=200, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one output edge one cycle late) must fail the scoreboard."""
        tb = HapticTB(dut)
        writes, n = warning_writes(tb.h)
        await tb.play(writes, n, corrupt=True)


# ---- pytest side ----------------------------------------------------------------------------
#: Test configurations: tiny counters so that many periods fit in a short run, and 1 ms ticks at a
#: 3 kHz clock with the default field widths (the registers the warning policy writes).
CONFIGS = {
    "tiny": HapticConfig(clock_hz=1000, tick_div=3, pwm_div=2, pwm_bits=3, period_bits=8, on_bits=4,
                         gap_bits=4, count_bits=2),
    "ms": HapticConfig(clock_hz=3000, tick_div=3, pwm_div=1, pwm_bits=2),
}


@pytest.mark.parametrize("name", sorted(CONFIGS))
@pytest.mark.parametrize("sim", SIMULATORS)
def test_haptic(sim, name, request):
    from rtl.haptic import Haptic

    h = CONFIGS[name]
    run_block(sim, request, Haptic(h), "haptic", "test_haptic", Config(),
              HAPTIC_CONFIG=json.dumps(dataclasses.asdict(h)))


@pytest.mark.parametrize("name", ["default"] + sorted(CONFIGS))
def test_haptic_lints_clean(name, request):
    """verilator --lint-only -Wall with the project's waivers, the 100 MHz default included."""
    from common import build_dir
    from rtl.haptic import Haptic
    from sim.hdl import lint, write_verilog

    h = CONFIGS.get(name, HapticConfig())
    path = write_verilog(Haptic(h), "haptic", build_dir(request))
    res = lint(path, "haptic")
    out = res.stdout + res.stderr
    assert res.returncode == 0, out
    assert "%Warning" not in out and "%Error" not in out, out


def test_haptic_refuses_a_bad_config():
    from rtl.haptic import Haptic

    with pytest.raises(TypeError, match="hcfg must be a HapticConfig"):
        Haptic(Config())
