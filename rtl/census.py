"""Inline horizontal census transform (``match="census"`` and ``"census_ssd"``); golden model
:func:`golden.census.census` (and :func:`golden.census.pack`)."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Mux, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from golden.census import census_offsets
from golden.config import Config

from .common import strobe
from .smoother import pixel_layout, word_layout

__all__ = ["Census"]


class Census(wiring.Component):
    """Census codes of a line at the pixel rate: bit k of the code of pixel x is
    ``p(x + j_k) > p(x)`` for the offsets ``j`` = -R .. -1, 1 .. R (R = ``pixel_bits // 2``), the end
    pixels repeated past the line's ends; the code is as wide as a pixel.

    Interface: ``i`` and ``o`` are valid-strobed flows without back-pressure, like the smoother's
    (it sits behind it): ``i`` of :func:`rtl.smoother.pixel_layout`, ``o`` of
    :func:`rtl.smoother.word_layout`, the line memories' words of ``cfg.word_bits``. A word is the
    code, except with ``match="census_ssd"``: the code above the pixel it was formed for,
    ``Cat(pixel, code)`` (:func:`golden.census.pack`). A line is the pixels from one with
    ``first`` to the next with ``last``; lines of at least 2R + 1 pixels, with any number of idle
    cycles between pixels and none needed between lines.

    Output order and marks: one word per input pixel, in line order (in ``pixel``),
    ``first`` and ``last`` marking the line's ends like the input's.

    Latency: the code of pixel x leaves in the cycle after input x + R entered (the comparisons of
    the window x - R .. x + R, then the output register). The line's last R codes, whose right
    neighbours repeat the last pixel, are formed on the R cycles after the ``last`` input, whether
    or not the next line has begun (its first code needs its pixel R, which comes later), so the last
    code of a line leaves R + 1 cycles after the line's last pixel entered.

    Throughput: one pixel per cycle, no bubbles.

    Reset: synchronous; clears the pipeline and any owed end-of-line codes. The first pixel after
    reset must carry ``first``.
    """

    def __init__(self, cfg: Config):
        if not isinstance(cfg, Config):
            raise TypeError(f"cfg must be a golden.config.Config, not {cfg!r}")
        self._cfg = cfg
        super().__init__({"i": In(strobe(pixel_layout(cfg))), "o": Out(strobe(word_layout(cfg)))})

    @property
    def radius(self) -> int:
        return self._cfg.pixel_bits // 2

    @property
    def latency(self) -> int:
        """Cycles from a line's last pixel in to its last code out."""
        return self.radius + 1

    def elaborate(self, platform):
        m = Module()
        cfg, r = self._cfg, self.radius
        pw = cfg.pixel_bits
        offsets = census_offsets(pw)
        span = 2 * r + 1

        def code(window):
            """The word of the window's centre (window[r] is pixel x, window[r + j] pixel x + j): its
            code, with census_ssd above the pixel itself."""
            bits = Cat(*[window[r + j] > window[r] for j in offsets])
            return Cat(window[r], bits) if cfg.match == "census_ssd" else bits

        p, first, last = self.i.payload.pixel, self.i.payload.first, self.i.payload.last
        # win holds the line's last 2R pixels received (copies of pixel 0 before it); seen counts
        # the pixels received, saturating at R + 1
        win = [Signal(pw, name=f"win{j}") for j in range(span - 1)]
        seen = Signal(range(r + 2))
        live = [Mux(first, p, w) for w in win] + [p]  # the window of centre k - R on input k
        live_emit = self.i.valid & ~first & (seen >= r)

        # a line's last R codes: the window keeps shifting in copies of the last pixel
        tail = [Signal(pw, name=f"tail{j}") for j in range(span)]
        owed = Signal(range(r + 1))
        tail_win = tail[1:] + [tail[-1]]

        with m.If(self.i.valid):
            m.d.sync += [win[j].eq(live[j + 1]) for j in range(span - 1)]
            with m.If(first):
                m.d.sync += seen.eq(1)
            with m.Elif(seen != r + 1):
                m.d.sync += seen.eq(seen + 1)
            with m.If(last):
                m.d.sync += [tail[j].eq(live[j]) for j in range(span)] + [owed.eq(r)]

        out = Signal(cfg.word_bits)
        valid, out_first, out_last = Signal(), Signal(), Signal()
        with m.If(owed != 0):
            m.d.sync += [out.eq(code(tail_win)), valid.eq(1), out_first.eq(0), out_last.eq(owed == 1),
                         owed.eq(owed - 1)]
            m.d.sync += [tail[j].eq(tail_win[j]) for j in range(span)]
        with m.Else():
            m.d.sync += [out.eq(code(live)), valid.eq(live_emit), out_first.eq(seen == r), out_last.eq(0)]
        m.d.comb += [
            self.o.valid.eq(valid),
            self.o.payload.pixel.eq(out),
            self.o.payload.first.eq(out_first & valid),
            self.o.payload.last.eq(out_last & valid),
        ]
        return m
