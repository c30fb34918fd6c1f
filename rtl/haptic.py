"""Two-channel vibrator driver (section 4.3: tapping rate for time to impact, intensity per side);
golden model :mod:`golden.haptic`."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal, unsigned
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from golden.haptic import CTRL, HapticConfig, channel_base

__all__ = ["bus_signature", "tap_layout", "level_layout", "Haptic"]

ADDR_BITS = 3
DATA_BITS = 16


def bus_signature() -> wiring.Signature:
    """A write-only register port, seen from the processor: ``data`` lands in register ``addr`` on
    every cycle with ``we`` set (no wait states, no read-back)."""
    return wiring.Signature({"we": Out(1), "addr": Out(ADDR_BITS), "data": Out(DATA_BITS)})


def tap_layout(hcfg: HapticConfig) -> data.StructLayout:
    """TAP register: tap length and rest after it, in ticks."""
    return data.StructLayout({"on": unsigned(hcfg.on_bits), "gap": unsigned(hcfg.gap_bits)})


def level_layout(hcfg: HapticConfig) -> data.StructLayout:
    """LEVEL register: PWM duty of a tap (its intensity) and taps per burst."""
    return data.StructLayout({"duty": unsigned(hcfg.pwm_bits), "count": unsigned(hcfg.count_bits)})


class Haptic(wiring.Component):
    """Drives the left and right vibrators with bursts of PWM taps from a small register file.

    Registers (:data:`golden.haptic.REGISTERS`): CTRL (bit 0 enables the left channel, bit 1 the
    right), and per channel PERIOD (ticks from one burst to the next; 0 is silent), TAP
    (:func:`tap_layout`) and LEVEL (:func:`level_layout`). Writes go to shadow registers; a channel
    copies them into its active registers when it is enabled and at the start of every period. A
    period ends when its phase reaches the PERIOD register as it is then, once the tap in progress
    is complete: a faster rate takes effect at once and a tap is never cut short (the timing
    contract is in :mod:`golden.haptic`).

    Ports: ``bus`` (:func:`bus_signature`, driven by the processor), ``vib_left`` and ``vib_right``
    (to the vibrator drivers' PWM inputs).

    Latency: the outputs are registered; a channel enabled by a write at edge e is high after edge
    e + 1 if its duty covers that PWM step. Throughput: one register write per cycle.

    Reset: synchronous; every register, counter and output is 0 (both channels stopped and silent).
    """

    def __init__(self, hcfg: HapticConfig):
        if not isinstance(hcfg, HapticConfig):
            raise TypeError(f"hcfg must be a HapticConfig, not {hcfg!r}")
        self._hcfg = hcfg
        super().__init__({
            "bus": In(bus_signature()),
            "vib_left": Out(1),
            "vib_right": Out(1),
        })

    @property
    def latency(self) -> int:
        return 1

    def elaborate(self, platform):
        m = Module()
        h = self._hcfg

        # free-running tick prescaler and PWM counter (0 .. 2**pwm_bits - 2)
        if h.tick_div > 1:
            pre = Signal(range(h.tick_div))
            tick = Signal()
            m.d.comb += tick.eq(pre == h.tick_div - 1)
            m.d.sync += pre.eq(Mux(tick, 0, pre + 1))
        else:
            tick = 1
        pwm = Signal(range(h.pwm_levels))
        pwm_last = pwm == h.pwm_levels - 1
        if h.pwm_div > 1:
            pq = Signal(range(h.pwm_div))
            step = Signal()
            m.d.comb += step.eq(pq == h.pwm_div - 1)
            m.d.sync += pq.eq(Mux(step, 0, pq + 1))
        else:
            step = 1
        with m.If(step):
            m.d.sync += pwm.eq(Mux(pwm_last, 0, pwm + 1))

        bus = self.bus
        ctrl_write = Signal()
        m.d.comb += ctrl_write.eq(bus.we & (bus.addr == CTRL))
        outs = (self.vib_left, self.vib_right)
        slot_bits = max(h.on_bits, h.gap_bits) + 1
        for ch in range(2):
            base = channel_base(ch)
            sh_period = Signal(h.period_bits, name=f"sh_period_{ch}")
            sh_tap = Signal(tap_layout(h), name=f"sh_tap_{ch}")
            sh_level = Signal(level_layout(h), name=f"sh_level_{ch}")
            with m.If(bus.we):
                with m.Switch(bus.addr):
                    with m.Case(base):
                        m.d.sync += sh_period.eq(bus.data[:h.period_bits])
                    with m.Case(base + 1):
                        m.d.sync += sh_tap.eq(bus.data[:h.on_bits + h.gap_bits])
                    with m.Case(base + 2):
                        m.d.sync += sh_level.eq(bus.data[:h.pwm_bits + h.count_bits])

            period = Signal(h.period_bits, name=f"period_{ch}")
            tap = Signal(tap_layout(h), name=f"tap_{ch}")
            level = Signal(level_layout(h), name=f"level_{ch}")
            run = Signal(name=f"run_{ch}")
            ph = Signal(h.period_bits, name=f"phase_{ch}")
            sp = Signal(slot_bits, name=f"slot_{ch}")
            k = Signal(h.count_bits, name=f"tap_index_{ch}")
            begin = [ph.eq(0), sp.eq(0), k.eq(0), period.eq(sh_period), tap.eq(sh_tap), level.eq(sh_level)]
            enable = bus.data[ch]
            with m.If(ctrl_write & enable & ~run):
                m.d.sync += [run.eq(1)] + begin
            with m.Elif(ctrl_write & ~enable):
                m.d.sync += run.eq(0)
            # the tap in progress would still be on after this tick: the period may not end yet
            busy = (period != 0) & (k < level.count) & (sp + 1 < tap.on)
            with m.Elif(run & tick):
                with m.If((ph + 1 >= sh_period) & ~busy):  # the live PERIOD register ends a period
                    m.d.sync += begin
                with m.Else():
                    m.d.sync += ph.eq(Mux(ph == h.max_period, ph, ph + 1))
                    with m.If(sp + 1 >= tap.on + tap.gap):
                        m.d.sync += [sp.eq(0), k.eq(Mux(k == h.max_count, k, k + 1))]
                    with m.Else():
                        m.d.sync += sp.eq(sp + 1)
            tapping = Signal(name=f"tapping_{ch}")
            m.d.comb += tapping.eq(run & (period != 0) & (k < level.count) & (sp < tap.on))
            m.d.sync += outs[ch].eq(tapping & (pwm < level.duty))
        return m
