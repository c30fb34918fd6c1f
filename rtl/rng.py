"""Random-number FIFO and the Rnd256/Rnd100/Rnd32/Rnd10 registers (section 3.3, figure 6); golden
model :class:`golden.rng.Registers`."""

from __future__ import annotations

from amaranth.hdl import Cat, Module, Mux, ResetInserter, Shape, Signal, unsigned
from amaranth.lib import memory, stream, wiring
from amaranth.lib.fifo import SyncFIFOBuffered
from amaranth.lib.wiring import In, Out

from golden.config import Config
from golden.rng import KIND_NAMES, tables

__all__ = ["BYTE_BITS", "REGISTER_NAMES", "draw_signature", "register_shapes", "RandomSource"]

#: The host writes 8-bit random numbers ("random 8-bit numbers", section 3.3); the tables have 256 entries.
BYTE_BITS = 8

#: Port names of the four registers, in the golden model's kind order (RND256, RND100, RND32, RND10).
REGISTER_NAMES = tuple(name.lower() for name in KIND_NAMES)


def draw_signature(shape) -> wiring.Signature:
    """One random register, seen from the source: ``value`` is meaningful while ``valid`` is high;
    the consumer asserts ``take`` (only while ``valid``) to draw it."""
    return wiring.Signature({"valid": Out(1), "value": Out(shape), "take": In(1)})


def _register_sizes(cfg: Config) -> tuple:
    """How many values each register takes: 256, 100, n_genes, population."""
    return (1 << BYTE_BITS, 100, cfg.n_genes, cfg.population)


def register_shapes(cfg: Config) -> tuple:
    """Shapes of the four registers' values: 0..255, 0..99, 0..n_genes-1, 0..population-1."""
    return tuple(Shape.cast(range(k)) for k in _register_sizes(cfg))


def _equals(value, k: int):
    # Yosys writes ``x == 0`` as ``!x``, which Verilator -Wall flags as a truncating logical NOT of a
    # multi-bit operand; ``~|x`` is the same function and lints clean.
    return ~value.any() if k == 0 else value == k


class RandomSource(wiring.Component):
    """The FIFO of random bytes written by the host, and the four registers the GA draws from.

    Host side: ``i`` is an :mod:`amaranth.lib.stream` of bytes (valid/ready/payload); a byte is
    written when ``i.valid & i.ready``. ``level`` counts the bytes in the FIFO (not those held by the
    registers), ``almost_empty`` is ``level < cfg.fifo_almost_empty``, ``full`` is
    ``level == cfg.fifo_depth`` (``i.ready`` is low then). ``flush`` (the start of a scan line)
    empties the FIFO and invalidates the four registers at the next clock edge; ``i.ready`` is low
    and ``take`` is ignored in the flush cycle, so no byte or draw of the old line crosses into the
    new one.

    GA side: ``rnd256``, ``rnd100``, ``rnd32`` and ``rnd10`` (:func:`draw_signature`) present the
    raw byte and the tables ``(b * 100) >> 8``, ``(b * n_genes) >> 8`` and ``(b * population) >> 8``
    (:func:`golden.rng.tables`, applied as a byte enters the FIFO, which holds each byte with its three
    table values, so that the FIFO's block RAM read data goes into the registers through no more than
    a range check; timing, issue 15). The consumer takes at most one
    register per cycle and only while its ``valid`` is high; the take returns ``value`` of that cycle
    and the register reloads from the FIFO head. Registers are loaded strictly in the order they
    need a byte: after reset or flush Rnd256, Rnd100, Rnd32, Rnd10 (the line's first four bytes),
    then each register in the order of its takes. The sequence of draws is therefore bit-exact with
    :class:`golden.rng.Registers`, whatever the timing. A register whose byte has not arrived stays
    invalid: an empty FIFO stalls the consumer, it never sees a stale or invented number.

    Latency: a byte written into an empty FIFO in cycle t reaches a waiting register (``valid``) in
    cycle t + 3 (one cycle into the FIFO's block RAM, one to its output register, one into the
    register). A take in cycle t with a byte at the FIFO head makes the register valid again in
    cycle t + 1 with the next byte.

    Throughput: one byte written and one draw per cycle, sustained; the same register can be taken
    every cycle while the FIFO has bytes.

    Reset: synchronous, the same as ``flush``. The FIFO's block RAM keeps its contents, which are
    never read again.
    """

    def __init__(self, cfg: Config):
        if not isinstance(cfg, Config):
            raise TypeError(f"cfg must be a golden.config.Config, not {cfg!r}")
        self._cfg = cfg
        members = {
            "i": In(stream.Signature(unsigned(BYTE_BITS))),
            "level": Out(range(cfg.fifo_depth + 1)),
            "almost_empty": Out(1),
            "full": Out(1),
            "flush": In(1),
        }
        for name, shape in zip(REGISTER_NAMES, register_shapes(cfg)):
            members[name] = Out(draw_signature(shape))
        super().__init__(members)

    @property
    def cfg(self) -> Config:
        return self._cfg

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        n = len(REGISTER_NAMES)
        regs = [getattr(self, name) for name in REGISTER_NAMES]

        # The tables are applied on the way into the FIFO, which holds each byte with its table
        # values (Rnd256, Rnd100, Rnd32, Rnd10 side by side): the FIFO's block RAM read data goes
        # straight into the registers (timing, issue 15: the RAM's clock-to-out and the tables' LUT
        # levels behind it into ``rnd100`` were the two-engine paper board's critical path).
        widths = [Shape.cast(shape).width for shape in register_shapes(cfg)]
        entry = []
        for k, table in enumerate(tables(cfg.n_genes, cfg.population)):
            rom = memory.Memory(shape=unsigned(widths[k]), depth=len(table), init=[int(v) for v in table])
            m.submodules[f"{REGISTER_NAMES[k]}_table"] = rom
            rd = rom.read_port(domain="comb")
            m.d.comb += rd.addr.eq(self.i.payload)
            entry.append(rd.data)

        fifo = SyncFIFOBuffered(width=sum(widths), depth=cfg.fifo_depth)
        m.submodules.fifo = ResetInserter(self.flush)(fifo)
        m.d.comb += [
            fifo.w_data.eq(Cat(*entry)),
            fifo.w_en.eq(self.i.valid & ~self.flush),
            self.i.ready.eq(fifo.w_rdy & ~self.flush),
            self.level.eq(fifo.level),
            self.almost_empty.eq(fifo.level < cfg.fifo_almost_empty),
            self.full.eq(~fifo.w_rdy),
        ]

        # The registers waiting for a byte, oldest first: q[0 .. count-1]. Each register waits at
        # most once, so four entries suffice; after reset or flush all four wait in kind order.
        kind = Shape.cast(range(n))
        q = [Signal(kind, name=f"queue{j}", init=j) for j in range(n)]
        count = Signal(range(n + 1), init=n)
        valid = [Signal(name=f"{name}_valid") for name in REGISTER_NAMES]
        value = [Signal(shape, name=f"{name}_value") for name, shape in
                 zip(REGISTER_NAMES, register_shapes(cfg))]

        # the waiting list and the registers' valid bits, for the proof's invariants (tests/test_formal.py)
        self._waiting = (q, count, valid)

        took = [r.take & v for r, v in zip(regs, valid)]
        take_any = Signal()
        take_kind = Signal(kind)
        m.d.comb += take_any.eq(Cat(*took).any())
        for k in range(n):
            with m.If(took[k]):
                m.d.comb += take_kind.eq(k)

        # The waiting list extended by this cycle's take; its head gets the FIFO's byte if there is one.
        seq = [Signal(kind, name=f"seq{j}") for j in range(n + 1)]
        for j in range(n + 1):
            m.d.comb += seq[j].eq(Mux(take_any & _equals(count, j), take_kind, q[j] if j < n else 0))
        waiting = count.any() | take_any
        load = Signal()
        m.d.comb += [load.eq(waiting & fifo.r_rdy), fifo.r_en.eq(load & ~self.flush)]

        # A field read back from the FIFO is a table value, below its register's size. The FIFO's RAM
        # is not reset, so an index field (Rnd32, a gene; Rnd10, a citizen: the gene bank's random
        # address) at or above its size (never written) reads as 0: the indices stay in range
        # whatever the RAM holds (tests/test_formal.py proves it for ``rnd10`` by induction, where
        # the RAM's contents are free). Written as a match of the valid values, not ``<``, so that
        # it maps to one LUT level per bit (a comparison becomes a carry chain). Nothing for a size
        # that is a power of two, and nothing for Rnd100, which is only compared with a probability
        # (a carry-chain check there was the three-engine paper board's critical path, 98.3 MHz).
        roms, lo = [], 0
        for k, (w, size) in enumerate(zip(widths, _register_sizes(cfg))):
            field = fifo.r_data[lo:lo + w]
            index = REGISTER_NAMES[k] in ("rnd32", "rnd10")
            roms.append(Mux(field.matches(*range(size)), field, 0) if index and size != 1 << w else field)
            lo += w

        with m.If(self.flush):
            m.d.sync += [qj.eq(j) for j, qj in enumerate(q)] + [count.eq(n)] + [v.eq(0) for v in valid]
        with m.Else():
            m.d.sync += count.eq(count + take_any - load)
            for j in range(n):
                m.d.sync += q[j].eq(Mux(load, seq[j + 1], seq[j]))
            for k in range(n):
                loaded = load & _equals(seq[0], k)
                m.d.sync += valid[k].eq((valid[k] & ~took[k]) | loaded)
                with m.If(loaded):
                    m.d.sync += value[k].eq(roms[k])

        for r, v, x in zip(regs, valid, value):
            m.d.comb += [r.valid.eq(v), r.value.eq(x)]
        return m

