"""Golden model of the two vibrator channels: register map, encoding of a warning, the pulse train.

The processor writes a small register file (:data:`REGISTERS`); the driver (``rtl/haptic.py``) turns
it into two PWM outputs, one per vibrator near each ear. Each channel taps in bursts: every
``period`` ticks a burst of ``count`` taps starts, each tap ``on`` ticks long and followed by ``gap``
ticks of rest; during a tap the output is a PWM wave of duty ``duty / (2**pwm_bits - 1)`` (the tap's
intensity). A tick is ``tick_div`` clock cycles (1 ms at the default 100 MHz), a PWM step
``pwm_div`` cycles (a 19.6 kHz PWM wave for an 8-bit duty).

Timing contract, edge by edge (edge 0 is the first rising clock edge after reset is released; every
register is 0 after reset):

* the tick prescaler and the PWM counter run freely from reset: edge ``e`` is a tick edge when
  ``e % tick_div == tick_div - 1``; the PWM counter after edge ``e`` is ``(e + 1) // pwm_div % M``,
  ``M = 2**pwm_bits - 1``;
* a bus write at edge ``e`` lands in the channel's *shadow* registers after that edge;
* writing CTRL with a channel's enable bit set, while the channel is stopped, starts it at that edge:
  it copies the shadow registers into its *active* ones and begins a period with phase 0 (tapping at
  once). Clearing the bit stops it at that edge. Setting it again while running changes nothing;
* a running channel advances its phase ``j`` (ticks into the period) on every tick edge. A tick
  ends the period when ``j + 1`` reaches the PERIOD register as it is at that moment (so a shorter
  period takes effect at once, a longer one stretches the current period) and the tap in progress,
  if any, would be complete after it; the channel then starts a new period, latching TAP, LEVEL and
  PERIOD from the shadow registers. Taps are never cut short; ``period = 0`` latched at a period's
  start keeps the channel silent for that period, which lasts one tick;
* phase ``j`` is tapping when the latched period is not 0, ``j // (on + gap) < count`` and
  ``j % (on + gap) < on`` (the tap index saturates at ``2**count_bits - 1``);
* the output is registered: after edge ``e`` it is ``tapping(state before e) and pwm(before e) <
  duty(before e)``. One cycle of latency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["HapticConfig", "REGISTERS", "CTRL", "channel_base", "pack_tap", "pack_level", "ChannelCommand",
           "encode", "frame_writes", "segments", "tapping", "waveform", "tap_intervals", "SILENT"]

#: Register addresses: CTRL, then PERIOD / TAP / LEVEL of the left (1..3) and right (5..7) channel.
REGISTERS = {"ctrl": 0, "left.period": 1, "left.tap": 2, "left.level": 3,
             "right.period": 5, "right.tap": 6, "right.level": 7}
CTRL = 0
CHANNELS = ("left", "right")


def channel_base(channel: int) -> int:
    return 1 + 4 * channel


@dataclass(frozen=True)
class HapticConfig:
    """Parameters of the haptic driver (the RTL reads these too).

    Parameters
    ----------
    clock_hz : system clock.
    tick_div : clock cycles per tick (the unit of period, on and gap).
    pwm_bits : width of the duty; ``2**pwm_bits - 1`` steps per PWM period, duty = max is always on.
    pwm_div : clock cycles per PWM step.
    period_bits, on_bits, gap_bits, count_bits : widths of the fields (see :func:`pack_tap`,
        :func:`pack_level`); ``on_bits + gap_bits`` and ``pwm_bits + count_bits`` must fit the
        16-bit data bus, as must ``period_bits``.
    tap_on_ms, tap_gap_ms : the tap shape :func:`encode` uses.
    """

    clock_hz: int = 100_000_000
    tick_div: int = 100_000
    pwm_bits: int = 8
    pwm_div: int = 20
    period_bits: int = 16
    on_bits: int = 8
    gap_bits: int = 8
    count_bits: int = 4
    tap_on_ms: float = 30.0
    tap_gap_ms: float = 40.0

    def __post_init__(self):
        for name in ("clock_hz", "tick_div", "pwm_bits", "pwm_div", "period_bits", "on_bits", "gap_bits",
                     "count_bits"):
            v = getattr(self, name)
            if not (isinstance(v, int) and not isinstance(v, bool) and v > 0):
                raise ValueError(f"{name} must be a positive integer, not {v!r}")
        if self.on_bits + self.gap_bits > 16:
            raise ValueError(f"on_bits + gap_bits must fit the 16-bit bus, not "
                             f"{self.on_bits + self.gap_bits}")
        if self.pwm_bits + self.count_bits > 16:
            raise ValueError(f"pwm_bits + count_bits must fit the 16-bit bus, not "
                             f"{self.pwm_bits + self.count_bits}")
        if self.period_bits > 16:
            raise ValueError(f"period_bits must be at most 16, not {self.period_bits}")
        if self.pwm_bits < 1 or self.pwm_bits > 12:
            raise ValueError(f"pwm_bits must be 1..12, not {self.pwm_bits}")

    @property
    def tick_hz(self) -> float:
        return self.clock_hz / self.tick_div

    @property
    def pwm_levels(self) -> int:
        """M: steps of a PWM period and the duty that means always on."""
        return (1 << self.pwm_bits) - 1

    @property
    def pwm_hz(self) -> float:
        return self.clock_hz / (self.pwm_div * self.pwm_levels)

    @property
    def max_period(self) -> int:
        return (1 << self.period_bits) - 1

    @property
    def max_count(self) -> int:
        return (1 << self.count_bits) - 1


def pack_tap(on: int, gap: int, hcfg: HapticConfig) -> int:
    """TAP register: ``on`` in the low ``on_bits``, ``gap`` above it."""
    return (int(on) & ((1 << hcfg.on_bits) - 1)) | ((int(gap) & ((1 << hcfg.gap_bits) - 1)) << hcfg.on_bits)


def pack_level(duty: int, count: int, hcfg: HapticConfig) -> int:
    """LEVEL register: ``duty`` in the low ``pwm_bits``, ``count`` above it."""
    return ((int(duty) & hcfg.pwm_levels) | ((int(count) & hcfg.max_count) << hcfg.pwm_bits))


def _unpack(shadow: dict, base: int, hcfg: HapticConfig) -> tuple:
    period = shadow.get(base, 0) & hcfg.max_period
    tap = shadow.get(base + 1, 0)
    level = shadow.get(base + 2, 0)
    on = tap & ((1 << hcfg.on_bits) - 1)
    gap = (tap >> hcfg.on_bits) & ((1 << hcfg.gap_bits) - 1)
    duty = level & hcfg.pwm_levels
    count = (level >> hcfg.pwm_bits) & hcfg.max_count
    return period, on, gap, count, duty


# ---- from a warning to register values -------------------------------------------------------------
@dataclass(frozen=True)
class ChannelCommand:
    """What one vibrator should do: ``rate_hz`` bursts a second (0: silent), ``intensity`` 0..1,
    ``taps`` per burst."""

    rate_hz: float = 0.0
    intensity: float = 0.0
    taps: int = 1


SILENT = ChannelCommand()


def encode(cmd: ChannelCommand, hcfg: HapticConfig) -> tuple:
    """(enable, period, tap, level) register values of a command."""
    if cmd.rate_hz <= 0 or cmd.intensity <= 0 or cmd.taps <= 0:
        return False, 0, 0, 0
    on = max(1, min(round(hcfg.tap_on_ms * 1e-3 * hcfg.tick_hz), (1 << hcfg.on_bits) - 1))
    gap = max(1, min(round(hcfg.tap_gap_ms * 1e-3 * hcfg.tick_hz), (1 << hcfg.gap_bits) - 1))
    taps = min(int(cmd.taps), hcfg.max_count)
    period = int(round(hcfg.tick_hz / cmd.rate_hz))
    period = max(period, taps * (on + gap))  # never cut a burst
    period = min(period, hcfg.max_period)
    duty = max(1, min(hcfg.pwm_levels, int(round(cmd.intensity * hcfg.pwm_levels))))
    return True, period, pack_tap(on, gap, hcfg), pack_level(duty, taps, hcfg)


def frame_writes(commands, frame_edges, hcfg: HapticConfig) -> list:
    """Bus writes (edge, addr, data) that play ``commands[k] = (left, right)`` from ``frame_edges[k]``.

    Only changed registers are written, one per edge, registers first and CTRL last; a channel that
    changes its period while running keeps tapping and picks up the change at its next period.
    """
    writes = []
    regs = {a: 0 for a in range(8)}
    for edge, pair in zip(frame_edges, commands):
        e = int(edge)
        if writes and e <= writes[-1][0]:
            e = writes[-1][0] + 1
        enables = 0
        todo = []
        for ch, cmd in enumerate(pair):
            en, period, tap, level = encode(cmd, hcfg)
            base = channel_base(ch)
            if en:
                enables |= 1 << ch
                for off, val in ((0, period), (1, tap), (2, level)):
                    if regs[base + off] != val:
                        todo.append((base + off, val))
        if regs[CTRL] != enables:
            todo.append((CTRL, enables))
        for addr, val in todo:
            writes.append((e, addr, val))
            regs[addr] = val
            e += 1
    return writes


# ---- the pulse train -------------------------------------------------------------------------------
def _ticks_between(s: int, e: np.ndarray, div: int) -> np.ndarray:
    """Tick edges in (s, e]."""
    return (e + 1) // div - (s + 1) // div


def _tick_number(s: int, j: int, div: int) -> int:
    """Edge of the j-th tick after edge s (j >= 1)."""
    first = ((s + 1) // div + 1) * div - 1
    return first + (j - 1) * div


def _state(j: int, on: int, gap: int, hcfg: HapticConfig) -> tuple:
    """(k, sp): tap index and position in its slot j ticks into a period."""
    slot = on + gap
    if slot == 0:
        return min(j, hcfg.max_count), 0
    return min(j // slot, hcfg.max_count), j % slot


def segments(writes, n_edges: int, hcfg: HapticConfig, channel: int) -> list:
    """(start, stop, period, on, gap, count, duty) spans of one channel's periods; stop exclusive.

    A span begins at the edge where the channel started a period (with the shape it latched) and
    holds the state after edges start .. stop-1; between spans the channel is stopped.
    """
    base = channel_base(channel)
    ws = sorted(writes, key=lambda w: w[0])
    for a, b in zip(ws, ws[1:]):
        if a[0] == b[0]:
            raise ValueError(f"two bus writes at edge {a[0]}: the bus takes one per cycle")
    ctrl = [(e, (d >> channel) & 1) for e, a, d in ws if a == CTRL]
    periods = [(e, d & hcfg.max_period) for e, a, d in ws if a == base]
    shadow = {}
    state = {"wi": 0}

    def shadow_before(edge):
        while state["wi"] < len(ws) and ws[state["wi"]][0] < edge:
            _, a, d = ws[state["wi"]]
            shadow[a] = d
            state["wi"] += 1
        return _unpack(shadow, base, hcfg)

    def live_period(edge):  # the PERIOD register before an edge
        v = 0
        for e, d in periods:
            if e >= edge:
                break
            v = d
        return v

    def period_end(start, act):
        """Edge of the tick that ends the period begun at ``start``: the first tick at which the
        phase reaches the live PERIOD register and no tap would be cut."""
        _, on, gap, count, _ = act
        j = 1
        while True:
            edge = _tick_number(start, j, hcfg.tick_div)
            if edge >= n_edges:
                return edge
            k, sp = _state(j - 1, on, gap, hcfg)
            busy = act[0] != 0 and k < count and sp + 1 < on
            if min(j - 1, hcfg.max_period) + 1 >= live_period(edge) and not busy:
                return edge
            j += 1

    out = []
    running = False
    ci = 0
    start, act = 0, None
    while True:
        if not running:
            while ci < len(ctrl) and not ctrl[ci][1]:
                ci += 1
            if ci >= len(ctrl) or ctrl[ci][0] >= n_edges:
                break
            start = ctrl[ci][0]
            ci += 1
            act = shadow_before(start)
            running = True
        reload = period_end(start, act)
        while ci < len(ctrl) and ctrl[ci][1] and ctrl[ci][0] <= reload:
            ci += 1  # enabling a running channel changes nothing
        if ci < len(ctrl) and not ctrl[ci][1] and ctrl[ci][0] <= reload:
            stop = ctrl[ci][0]  # CTRL has priority over the period's end on the same edge
            ci += 1
            out.append((start, min(stop, n_edges)) + act)
            running = False
            if stop >= n_edges:
                break
            continue
        out.append((start, min(reload, n_edges)) + act)
        if reload >= n_edges:
            break
        start, act = reload, shadow_before(reload)
    return out


def tapping(writes, n_edges: int, hcfg: HapticConfig, channel: int):
    """(tapping, duty) after each edge 0 .. n_edges-1: the channel's state, before the output register."""
    tap = np.zeros(n_edges, dtype=bool)
    duty = np.zeros(n_edges, dtype=np.int64)
    for s, stop, period, on, gap, count, d in segments(writes, n_edges, hcfg, channel):
        e = np.arange(s, stop)
        j = _ticks_between(s, e, hcfg.tick_div)
        slot = on + gap
        if slot:
            k, sp = np.minimum(j // slot, hcfg.max_count), j % slot
        else:
            k, sp = np.minimum(j, hcfg.max_count), np.zeros_like(j)
        tap[s:stop] = (period != 0) & (k < count) & (sp < on)
        duty[s:stop] = d
    return tap, duty


def waveform(writes, n_edges: int, hcfg: HapticConfig) -> np.ndarray:
    """The two outputs (left, right) after each edge 0 .. n_edges-1, uint8 (2, n_edges)."""
    out = np.zeros((2, n_edges), dtype=np.uint8)
    e = np.arange(n_edges)
    pwm_before = (e // hcfg.pwm_div) % hcfg.pwm_levels
    for ch in range(2):
        tap, duty = tapping(writes, n_edges, hcfg, ch)
        prev_tap = np.concatenate([[False], tap[:-1]])
        prev_duty = np.concatenate([[0], duty[:-1]])
        out[ch] = prev_tap & (pwm_before < prev_duty)
    return out


def tap_intervals(writes, n_edges: int, hcfg: HapticConfig, channel: int) -> list:
    """(first edge, last edge + 1, duty) of every tap of one channel, in output time (one edge late)."""
    tap, duty = tapping(writes, n_edges, hcfg, channel)
    t = np.concatenate([[False], tap, [False]]).astype(np.int8)
    starts = np.flatnonzero(np.diff(t) == 1)
    stops = np.flatnonzero(np.diff(t) == -1)
    out = []
    for a, b in zip(starts, stops):
        out.append((int(a) + 1, min(int(b) + 1, n_edges), int(duty[a])))
    return [iv for iv in out if iv[0] < n_edges]


def edges_of(t_s: float, hcfg: HapticConfig) -> int:
    return int(math.floor(t_s * hcfg.clock_hz + 0.5))
