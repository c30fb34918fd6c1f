"""The GA operators of figure 7: create-gene, crossover and mutation.

Golden models: :func:`golden.ga.create`, :func:`golden.ga.crossover`, :func:`golden.ga.mutate` and
:func:`golden.ga.step`. Each table (create, mutate, step) is a 256-entry ROM of genes indexed by a raw
Rnd256 byte, built from the same golden function, so the tables cannot drift apart.
"""

from __future__ import annotations

from amaranth.hdl import Array, Const, Module, Mux, Signal, signed, unsigned
from amaranth.lib import wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config
from golden.ga import create_table, mutate_table, step_table

from .common import citizen_layout

__all__ = ["rnd_port", "CreateGene", "Crossover", "Mutation"]


def rnd_port(width: int = 8) -> wiring.Signature:
    """A Rnd register seen from its consumer: ``value`` and ``valid`` in, ``take`` out.

    The consumer raises ``take`` in a cycle where ``valid`` is high to consume ``value``."""
    return wiring.Signature({"value": In(unsigned(width)), "valid": In(1), "take": Out(1)})


def _rom(table, shape) -> Array:
    return Array(Const(int(v), shape) for v in table)


class CreateGene(wiring.Component):
    """Create a citizen from n Rnd256 draws (section 3.3: "a random value is obtained from Rnd256").

    A pulse on ``start`` begins a citizen; gene g (g = 0 .. n-1, in order) is ``CREATE[b]`` of the
    g-th byte taken from ``rnd`` (the signed byte scaled into the disparity limit, see
    :func:`golden.ga.create_table`). When the last gene is in, ``o.valid`` pulses for one cycle with
    the citizen in ``o.payload``; ``busy`` is high from ``start`` until then.

    Throughput: one gene per cycle while ``rnd.valid`` is high; a citizen takes n cycles from
    ``start`` plus one cycle per stall. Latency: ``o.valid`` in the cycle after the last take.
    Reset: synchronous, abandons a citizen in progress.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        super().__init__({
            "start": In(1),
            "busy": Out(1),
            "rnd": Out(rnd_port()),
            "o": Out(wiring.Signature({"valid": Out(1), "payload": Out(citizen_layout(cfg))})),
        })

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        n = cfg.n_genes
        table = _rom(create_table(cfg), signed(cfg.gene_bits))
        genes = Signal(citizen_layout(cfg))
        index = Signal(range(n))
        busy = Signal()
        m.d.comb += [self.busy.eq(busy), self.rnd.take.eq(busy & self.rnd.valid),
                     self.o.payload.eq(genes)]
        m.d.sync += self.o.valid.eq(0)
        with m.If(self.start & ~busy):
            m.d.sync += [busy.eq(1), index.eq(0)]
        with m.If(busy & self.rnd.valid):
            # shift in from the top: after n takes the first gene has reached gene 0
            m.d.sync += [genes[g].eq(genes[g + 1]) for g in range(n - 1)]
            m.d.sync += [genes[n - 1].eq(table[self.rnd.value]), index.eq(index + 1)]
            with m.If(index == n - 1):
                m.d.sync += [busy.eq(0), self.o.valid.eq(1)]
        return m


class Crossover(wiring.Component):
    """Single-point crossover: ``child = own[:start] + partner[start:]`` (golden.ga.crossover).

    ``start`` is the start gene (the Rnd32 value, 0 .. n-1). Latency 1: the child of inputs
    presented with ``valid`` is in ``child`` with ``child_valid`` in the next cycle. Throughput one per
    cycle. No state besides the output register.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        lay = citizen_layout(cfg)
        super().__init__({
            "valid": In(1), "own": In(lay), "partner": In(lay), "start": In(range(cfg.n_genes)),
            "child_valid": Out(1), "child": Out(lay),
        })

    def elaborate(self, platform):
        m = Module()
        n = self._cfg.n_genes
        for g in range(n):
            # start <= n - 1 always: the last gene always comes from the partner
            take = self.start <= g if g < n - 1 else Const(1)
            m.d.sync += self.child[g].eq(Mux(take, self.partner[g], self.own[g]))
        m.d.sync += self.child_valid.eq(self.valid)
        return m


class Mutation(wiring.Component):
    """The two mutations: replace one gene (paper) and step one gene (segment GA).

    * replace: ``child = source`` with gene ``pos`` set to ``MUTATE[raw]`` (Rnd256 read as unsigned,
      scaled into the disparity limit; golden.ga.mutate). Inputs with ``valid``; ``child`` and
      ``child_valid`` one cycle later.
    * step: ``stepped = clamp(gene + steps[raw >> 3], disp_min, disp_max)`` (golden.ga.step),
      combinational, for the segment GA's mutant builder, which steps one gene per cycle.
    """

    def __init__(self, cfg: Config):
        self._cfg = cfg
        lay = citizen_layout(cfg)
        gene = signed(cfg.gene_bits)
        super().__init__({
            "valid": In(1), "source": In(lay), "pos": In(range(cfg.n_genes)), "raw": In(8),
            "child_valid": Out(1), "child": Out(lay),
            "gene": In(gene), "step_raw": In(8), "stepped": Out(gene),
        })

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        gene = signed(cfg.gene_bits)
        value = _rom(mutate_table(cfg), gene)[self.raw]
        for g in range(cfg.n_genes):
            m.d.sync += self.child[g].eq(Mux(self.pos == g, value, self.source[g]))
        m.d.sync += self.child_valid.eq(self.valid)
        steps = step_table(cfg)
        delta = _rom(steps, signed(max(int(abs(steps).max()).bit_length() + 1, 2)))[self.step_raw]
        moved = Signal(signed(cfg.gene_bits + 2))
        m.d.comb += moved.eq(self.gene + delta)
        m.d.comb += self.stepped.eq(Mux(moved < cfg.disp_min, cfg.disp_min,
                                        Mux(moved > cfg.disp_max, cfg.disp_max, moved)))
        return m
