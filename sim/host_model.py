"""Testbench hardware: the host side the paper's PowerPC plays, as an Amaranth model.

Not part of the design. Simulating it in the HDL instead of in Python keeps the testbench out of
the simulator's inner loop: Python sets a seed and starts a line, then waits for the engine's
``done`` while this model keeps the random FIFO filled, exactly as :mod:`golden.rng` defines the
host's generator (per-line seed, murmur3 finaliser, xorshift32, bytes least significant first).
"""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal, unsigned
from amaranth.lib import stream, wiring
from amaranth.lib.wiring import In, Out

from rtl.top import Top

__all__ = ["HostRandom", "HostedTop"]

M32 = 0xFFFFFFFF


def _mix(m, seed, line):
    """golden.rng.line_seed in hardware (combinational, for simulation)."""
    def mul(a, k):
        return (a * k)[:32]

    h0 = Signal(32)
    m.d.comb += h0.eq((mul(seed, 0x9E3779B1) + mul(line + 1, 0x85EBCA77) + 0x165667B1)[:32])
    h1, h2, h3, h4, h5 = (Signal(32) for _ in range(5))
    m.d.comb += [h1.eq(h0 ^ (h0 >> 16)), h2.eq(mul(h1, 0x85EBCA6B)), h3.eq(h2 ^ (h2 >> 13)),
                 h4.eq(mul(h3, 0xC2B2AE35)), h5.eq(h4 ^ (h4 >> 16))]
    return Mux(h5 == 0, 0x6D2B79F5, h5)


def _xorshift(x):
    a = (x ^ (x << 13))[:32]
    b = a ^ (a >> 17)
    return (b ^ (b << 5))[:32]


class HostRandom(wiring.Component):
    """Writes a scan line's random bytes into the engine's FIFO.

    ``go`` (pulse it with the engine's ``start``) loads the generator for line ``line`` of a frame
    seeded with ``seed``; from the next cycle on, a byte is offered on ``o`` whenever at least
    ``gap`` cycles have passed since the last one was taken (``gap = 0``: every cycle) and
    ``enable`` is high. ``written`` counts the bytes taken this line.
    """

    def __init__(self):
        super().__init__({
            "seed": In(32), "line": In(16), "go": In(1), "gap": In(8), "enable": In(1),
            "o": Out(stream.Signature(unsigned(8))), "written": Out(32),
        })

    def elaborate(self, platform):
        m = Module()
        word = Signal(32)
        k = Signal(2)  # byte of word offered next
        wait = Signal(8)
        written = Signal(32)
        m.d.comb += [self.written.eq(written), self.o.payload.eq(word.word_select(k, 8)),
                     self.o.valid.eq(self.enable & ~self.go & (wait == 0))]
        with m.If(self.go):
            m.d.sync += [word.eq(_xorshift(_mix(m, self.seed, self.line))), k.eq(0), wait.eq(0),
                         written.eq(0)]
        with m.Elif(self.o.valid & self.o.ready):
            m.d.sync += [k.eq(k + 1), written.eq(written + 1), wait.eq(self.gap)]
            with m.If(k == 3):
                m.d.sync += word.eq(_xorshift(word))
        with m.Elif(wait != 0):
            m.d.sync += wait.eq(wait - 1)
        return m


class HostedTop(wiring.Component):
    """The co-simulation's design under test: :class:`rtl.top.Top` with the host's generator for each
    of its ``cfg.engines`` line engines (one :class:`HostRandom` per random FIFO, issue 17), so that
    the harness ``sim/verilog/cosim_tb.v`` sees the same ports for any number of engines.

    Ports: the Top's camera, selection and output ports as they are; ``seed`` (the frame seed) and
    ``host_enable`` (low: the host holds its bytes back) for the generators.
    """

    def __init__(self, cfg):
        self._cfg = cfg
        self._top = top = Top(cfg)
        sig = top.signature.members
        keep = ("cam_left", "cam_right", "line_ready", "sel_start", "sel_stop", "sel_step", "disp",
                "line_done", "line_cycles", "line_generations", "line_best_cost", "busy")
        super().__init__({"seed": In(32), "host_enable": In(1), **{name: sig[name] for name in keep}})
        self._keep = keep

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        m.submodules.top = top = self._top
        for name in self._keep:
            ours, theirs = getattr(self, name), getattr(top, name)
            if name in ("cam_left", "cam_right"):
                wiring.connect(m, wiring.flipped(ours), theirs)
            elif name == "disp":
                wiring.connect(m, theirs, wiring.flipped(ours))
            elif self.signature.members[name].flow == In:
                m.d.comb += theirs.eq(ours)
            else:
                m.d.comb += ours.eq(theirs)
        for e in range(cfg.engines):
            one = cfg.engines == 1
            m.submodules[f"host{e}"] = host = HostRandom()
            wiring.connect(m, host.o, top.rnd if one else top.rnd[e])
            m.d.comb += [host.seed.eq(self.seed), host.enable.eq(self.host_enable), host.gap.eq(0),
                         host.go.eq(top.line_start if one else top.line_start[e]),
                         host.line.eq(top.line_index if one else top.line_index[e])]
        return m
