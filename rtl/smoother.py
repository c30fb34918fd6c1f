"""Inline 5-pixel smoother (section 3.3, figure 5); golden model :func:`golden.smoother.smooth`."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal, unsigned
from amaranth.lib import data, memory, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config
from golden.smoother import TAPS, div5_table

from .common import strobe

__all__ = ["pixel_layout", "word_layout", "Smoother"]


def pixel_layout(cfg: Config) -> data.StructLayout:
    """A camera pixel with its line marks: ``first`` on pixel 0 of a line, ``last`` on pixel W-1."""
    return data.StructLayout({"pixel": unsigned(cfg.pixel_bits), "first": 1, "last": 1})


def word_layout(cfg: Config) -> data.StructLayout:
    """A line-memory word with the line marks of :func:`pixel_layout`: ``pixel`` is ``cfg.word_bits``
    wide (the smoothed pixel, its census code, or with ``match="census_ssd"`` both)."""
    return data.StructLayout({"pixel": unsigned(cfg.word_bits), "first": 1, "last": 1})


class Smoother(wiring.Component):
    """Average of five adjacent pixels, inline at the camera pixel rate.

    Interface: ``i`` and ``o`` are valid-strobed flows of :func:`pixel_layout` without
    back-pressure (a camera cannot wait). A line is the pixels from one with ``first`` to the
    next with ``last``; lines of at least 3 pixels, with any number of idle cycles between pixels
    and none needed between lines.

    Output order and marks: one output pixel per input pixel, in line order, ``first`` and
    ``last`` marking the smoothed line's ends exactly like the input's.

    Latency: output x leaves 3 cycles after input x + 2 entered (cycle 1: the 3-operand sum
    ``p[x-2] + p[x-1] + p[x]`` and the 2-operand sum ``p[x+1] + p[x+2]``; cycle 2: their sum;
    cycle 3: the divide-by-5 ROM). The last two outputs of a line, whose right neighbours repeat the
    last pixel, enter the adders on the two cycles after the ``last`` input, whether or not the next
    line has begun (its first output needs its third pixel, so they never collide).

    Throughput: one pixel per cycle, no bubbles.

    Reset: synchronous; clears the pipeline and any owed end-of-line outputs. The first pixel after
    reset must carry ``first``.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        layout = pixel_layout(cfg)
        super().__init__({
            "i": In(strobe(layout)),
            "o": Out(strobe(layout)),
        })

    @property
    def latency(self) -> int:
        return 3

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        pw = cfg.pixel_bits
        m.submodules.rom = rom = memory.Memory(shape=unsigned(pw), depth=TAPS * cfg.max_pixel + 1,
                                               init=[int(v) for v in div5_table(pw)])
        rd = rom.read_port()

        p, first, last = self.i.payload.pixel, self.i.payload.first, self.i.payload.last
        # win holds positions k-3 .. k of the last pixel k of the line; pos = min(k, 2)
        win = [Signal(pw, name=f"win{j}") for j in range(4)]
        pos = Signal(range(3))
        # the window of the incoming pixel k+1: positions k-3 .. k+1, or five copies on a first pixel
        live = [Mux(first, p, w) for w in win] + [p]
        live_emit = self.i.valid & ~first & (pos != 0)  # output k-1 once k+1 >= 2

        # a line's last two outputs: the window keeps shifting in copies of the last pixel
        tail = [Signal(pw, name=f"tail{j}") for j in range(4)]
        owed = Signal(range(3))
        tail_win = tail + [tail[3]]

        with m.If(self.i.valid):
            with m.If(first):
                m.d.sync += [w.eq(p) for w in win] + [pos.eq(0)]
            with m.Else():
                m.d.sync += [win[j].eq(win[j + 1]) for j in range(3)] + [win[3].eq(p)]
                with m.If(pos != 2):
                    m.d.sync += pos.eq(pos + 1)
            with m.If(last):
                m.d.sync += [tail[j].eq(live[j + 1]) for j in range(4)] + [owed.eq(2)]

        # stage 1: the 3-operand and the 2-operand sums of the chosen window
        a3, a2 = Signal(pw + 2), Signal(pw + 1)
        v1, f1, l1 = Signal(), Signal(), Signal()
        with m.If(owed != 0):
            m.d.sync += [
                a3.eq(tail_win[0] + tail_win[1] + tail_win[2]),
                a2.eq(tail_win[3] + tail_win[4]),
                v1.eq(1), f1.eq(0), l1.eq(owed == 1), owed.eq(owed - 1),
            ]
            m.d.sync += [tail[j].eq(tail_win[j + 1]) for j in range(4)]
        with m.Else():
            m.d.sync += [
                a3.eq(live[0] + live[1] + live[2]),
                a2.eq(live[3] + live[4]),
                v1.eq(live_emit), f1.eq(pos == 1), l1.eq(0),
            ]

        # stage 2: the sum, which addresses the ROM; stage 3: the ROM's registered output
        v2, f2, l2 = Signal(), Signal(), Signal()
        m.d.sync += [rd.addr.eq(a3 + a2), v2.eq(v1), f2.eq(f1), l2.eq(l1)]
        v3, f3, l3 = Signal(), Signal(), Signal()
        m.d.sync += [v3.eq(v2), f3.eq(f2), l3.eq(l2)]
        m.d.comb += [
            self.o.valid.eq(v3),
            self.o.payload.pixel.eq(rd.data),
            self.o.payload.first.eq(f3 & v3),
            self.o.payload.last.eq(l3 & v3),
        ]
        return m
