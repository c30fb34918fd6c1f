"""The scan-line engine's line memories: one pair of Left/Right line memories, or two pairs
alternating, so that the next line arrives while one is matched (section 3.2, figure 4)."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, Signal
from amaranth.lib import wiring

from golden.config import Config

from .line_memory import LeftLineMemory, RightLineMemory

__all__ = ["LineBanks"]


class LineBanks:
    """One or two pairs of Left/Right line memories (:mod:`rtl.line_memory`)
    and the logic that gives the fitness module the pair it matches.

    Not a component of its own: :meth:`elaborate_into` adds the memories (``lmem<k>``, ``rmem<k>``)
    and the pair selection to the engine's module and drives the engine's ports, so the engine's
    Verilog has no extra level of hierarchy (a submodule would add one and change the Verilog).

    Ports it uses, on the engine (``ports``)
        ``left_pixels`` and ``right_pixels`` (in; the left camera's line goes to the paper's I_r, the
        Right line memory, the right camera's to I_l, the Left one), ``start`` and ``done`` (in;
        ``done`` must be the engine's last-beat pulse); it drives ``left_written``,
        ``right_written``, ``line_ready`` and ``lines_waiting``.

    ``banks=1``
        The pair is written directly; it must not be written while the engine is busy. ``line_ready``
        is the control unit's IDLE, ``lines_waiting`` is 0.

    ``banks=2``
        A line claims the next pair with its first pixel (the pairs alternate; both cameras' lines
        must arrive in step) and is complete when both memories have their whole line. ``start``
        (while IDLE) matches the oldest complete line; the pair is free again with ``done``.
        ``line_ready`` says a pair is unclaimed, ``lines_waiting`` counts complete lines not yet
        started.

    Latency and throughput: the line memories' own (one pixel per cycle in; a read gives its data in
    the next cycle); the pair selection adds no cycle: ``left_written``/``right_written`` are the
    written pair's flags, combinational, and a line is complete (``lines_waiting`` counts it) in the
    cycle after both flags have been seen. Reset: synchronous; both pairs free, pair 0 the next to be
    written and matched.
    """

    def __init__(self, cfg: Config, *, banks: int):
        if banks not in (1, 2):
            raise ValueError(f"banks must be 1 or 2, not {banks!r}")
        self.cfg = cfg
        self.banks = banks

    def elaborate_into(self, m: Module, ports, fit, state) -> None:
        """Add the line memories to ``m``: camera lines from ``ports``, reads from ``fit``'s ``left``
        and ``right`` ports; ``state`` is the control unit's one-hot state (IDLE is used)."""
        cfg = self.cfg
        st = state
        pairs = []
        for k in range(self.banks):
            lmem, rmem = LeftLineMemory(cfg), RightLineMemory(cfg)
            m.submodules[f"lmem{k}"], m.submodules[f"rmem{k}"] = lmem, rmem
            pairs.append((lmem, rmem))
        if self.banks == 1:
            lmem, rmem = pairs[0]
            wiring.connect(m, wiring.flipped(ports.left_pixels), rmem.i)
            wiring.connect(m, wiring.flipped(ports.right_pixels), lmem.i)
            wiring.connect(m, fit.left, lmem.r)
            wiring.connect(m, fit.right, rmem.r)
            m.d.comb += [ports.left_written.eq(rmem.written), ports.right_written.eq(lmem.written),
                         ports.line_ready.eq(st.IDLE), ports.lines_waiting.eq(0)]
            return
        # a line claims the next pair with its first pixel (the pairs alternate) and frees it when
        # the engine has matched it; a complete line waits in its pair for ``start``
        wsel = Signal()   # the pair the line being written goes to
        nxt = Signal()    # the pair the next line goes to
        rsel = Signal()   # the pair the engine matches
        nsel = Signal()   # the pair the next start matches
        claimed = Signal(2)
        full = Signal(2)  # a complete line, not yet matched to the end
        lw, rw = Signal(), Signal()  # the Left / Right memory of pair wsel has its whole line
        first_px = ports.left_pixels.valid & ports.left_pixels.payload.first
        cur = Signal()
        m.d.comb += cur.eq(Mux(first_px, nxt, wsel))
        with m.If(first_px):
            m.d.sync += [wsel.eq(nxt), nxt.eq(~nxt), claimed.bit_select(nxt, 1).eq(1)]
        for k, (lmem, rmem) in enumerate(pairs):
            m.d.comb += [
                rmem.i.valid.eq(ports.left_pixels.valid & (cur == k)),
                rmem.i.payload.eq(ports.left_pixels.payload),
                lmem.i.valid.eq(ports.right_pixels.valid & (cur == k)),
                lmem.i.payload.eq(ports.right_pixels.payload),
                lmem.r.addr.eq(fit.left.addr), rmem.r.addr.eq(fit.right.addr),
            ]
        m.d.comb += [
            fit.left.data.eq(Mux(rsel, pairs[1][0].r.data, pairs[0][0].r.data)),
            fit.right.data.eq(Mux(rsel, pairs[1][1].r.data, pairs[0][1].r.data)),
            ports.left_written.eq(Mux(wsel, pairs[1][1].written, pairs[0][1].written)),
            ports.right_written.eq(Mux(wsel, pairs[1][0].written, pairs[0][0].written)),
            ports.line_ready.eq(~claimed.all()),
        ]
        got_l = lw | ports.right_written
        got_r = rw | ports.left_written
        with m.If(got_l & got_r):
            m.d.sync += [lw.eq(0), rw.eq(0), full.bit_select(wsel, 1).eq(1)]
        with m.Else():
            m.d.sync += [lw.eq(got_l), rw.eq(got_r)]
        with m.If(st.IDLE & ports.start):
            m.d.sync += [rsel.eq(nsel), nsel.eq(~nsel)]
        with m.If(ports.done):
            m.d.sync += [full.bit_select(rsel, 1).eq(0), claimed.bit_select(rsel, 1).eq(0)]
        m.d.comb += ports.lines_waiting.eq(full[0] + full[1] - ~st.IDLE)
