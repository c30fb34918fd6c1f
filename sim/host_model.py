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

__all__ = ["HostRandom"]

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
