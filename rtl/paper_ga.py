"""The paper's GA in the scan-line engine (section 3.1, figure 3); golden model
:func:`golden.ga.match_lines` with ``algorithm="paper"``."""

from __future__ import annotations

import enum

from amaranth.hdl import Module, Mux, Signal

from golden.config import Config

from .common import citizen_layout
from .engine_datapath import FIRST_STEP, CreateStep, EngineDatapath
from .operators import Crossover, Mutation

__all__ = ["CrossStep", "MutateStep", "PaperGA"]


class CrossStep(enum.IntEnum):
    """Sub-steps of CROSS: the crossover of bad citizen c with a random partner."""

    PARTNER = 0  #: draw Rnd10, the partner
    START = 1    #: draw Rnd32, the first gene taken from the partner; address citizen c
    OWN = 2      #: r_data holds citizen c; address the partner
    MATE = 3     #: r_data holds the partner; the crossover operator computes the child
    WRITE = 4    #: the child replaces citizen c


class MutateStep(enum.IntEnum):
    """Sub-steps of MUTATE: bad citizen c becomes a mutant of a random source citizen."""

    SOURCE = 0    #: draw Rnd10, the source citizen
    POSITION = 1  #: draw Rnd32, the gene to replace
    ADDRESS = 2   #: address the source
    VALUE = 3     #: r_data holds the source; draw Rnd256, the new gene's value
    WRITE = 4     #: the mutant replaces citizen c


class PaperGA:
    """The paper's GA over the engine's shared datapath: CREATE, EVAL/WAIT, CHECK, then SELECT with
    CROSS, MUTTEST, MUTATE or INSERT for every bad citizen, back to EVAL.

    Not a component of its own: :meth:`elaborate_into` adds the crossover (``xo``) and mutation
    (``mut``) operators and the logic of the paper's states to the engine's module, so the engine's
    Verilog has no extra level of hierarchy (a submodule would add one and change the Verilog).

    Every citizen of a generation goes through the fitness module in index order, back to back
    (initiation interval W / lanes cycles); the costs come back in that order, and the best is the
    first of the lowest cost. Each bad citizen (cost above the good threshold) is then replaced by a
    crossover child (CROSS, 5 cycles plus waits for random bytes), a mutant (MUTATE, 5 cycles plus
    waits) or a new create-gene citizen (INSERT); good citizens are kept (one cycle each).

    Latency: measured on the motorcycle pair at 640 pixels, 20 lanes, about 47,300 cycles per line
    for 100 generations, 715 cycles for a line that stops early after generation 1 (README). The
    line's result is the citizen at ``best_idx`` in the gene bank, which the output stage reads.
    Throughput: one line at a time. Reset: synchronous; the visit counter returns to 0 in IDLE (the
    step and the round counters with ``start``), the good flags and the best index are overwritten by
    the first evaluation of a line.
    """

    def __init__(self, cfg: Config):
        if cfg.algorithm != "paper":
            raise ValueError(f"PaperGA needs algorithm 'paper', not {cfg.algorithm!r}")
        self.cfg = cfg

    def elaborate_into(self, m: Module, d: EngineDatapath) -> Signal:
        """Add the paper's GA to ``m``; returns the index of the best citizen of the last evaluation."""
        cfg = self.cfg
        st, cond = d.state, d.cond
        bank, fit, create, rng = d.bank, d.fit, d.create, d.rng
        p_count, n = cfg.population, cfg.n_genes
        m.submodules.xo = xo = Crossover(cfg)
        m.submodules.mut = mut = Mutation(cfg)
        c = Signal(range(p_count + 1))  # the citizen being created or visited
        good = Signal(p_count)
        best_idx = Signal(range(p_count))

        def write(data):
            return [bank.addr_in.eq(c), bank.w_data.eq(data), bank.w_mask.eq(-1), bank.w_en.eq(1)]

        with m.If(st.IDLE):
            m.d.sync += c.eq(0)

        # CREATE (the initial citizens) and INSERT: create-gene writes citizen c
        m.d.comb += create.start.eq((st.CREATE & (c < p_count) & ~create.busy & ~create.o.valid)
                                    | (st.INSERT & (d.step == CreateStep.START)))
        with m.If(st.INSERT & (d.step == CreateStep.START)):
            m.d.sync += d.step.eq(CreateStep.WAIT)
        with m.If((st.CREATE | st.INSERT) & create.o.valid):
            m.d.comb += write(create.o.payload)
            m.d.sync += c.eq(c + 1)
        with m.If(st.INSERT & create.o.valid):
            m.d.comb += d.op_done.eq(1)
        m.d.comb += cond.created.eq(c == p_count)
        with m.If(st.CREATE & (c == p_count)):
            m.d.sync += [c.eq(0), d.issued.eq(0), d.collected.eq(0)]

        # EVAL: the citizens from the bank into the fitness module in index order
        with m.If(st.EVAL):
            m.d.comb += [d.rd_addr.eq(d.issued), d.fit_genes.eq(bank.r_data), d.fit_tag.eq(d.issued),
                         d.fit_valid.eq((d.issued < p_count) & (d.rd_q == d.issued))]
            with m.If(d.accept):
                m.d.sync += d.issued.eq(d.issued + 1)
        m.d.comb += cond.issued.eq(d.issued == p_count)

        # costs come out in index order: the good flags and the best (the first on ties)
        with m.If(fit.total.valid & (st.EVAL | st.WAIT)):
            tag, cost = fit.total.payload.tag, fit.total.payload.cost
            m.d.sync += [good.bit_select(tag, 1).eq(fit.total.payload.good), d.collected.eq(d.collected + 1)]
            with m.If((d.collected == 0) | (cost < d.best_cost)):
                m.d.sync += [d.best_cost.eq(cost), best_idx.eq(tag)]
        m.d.comb += cond.collected.eq(d.collected == p_count)
        with m.If(st.WAIT & (d.collected == p_count)):
            m.d.sync += d.gen.eq(d.gen + 1)

        # CHECK: early stop below the threshold, or the last generation
        m.d.comb += cond.finish.eq((d.best_cost < cfg.stop_threshold) | (d.gen == cfg.generations))
        with m.If(st.CHECK):
            m.d.sync += [c.eq(0), d.step.eq(FIRST_STEP)]
            # timing (issue 15): address the best citizen already here (best_idx is final), so that
            # r_data holds it in OUT's first step, which loads it into best; the output stage's gene
            # pair then comes from that register, not from the block RAM. No cycle more; after
            # CHECK -> SELECT nothing reads r_data before the bank is addressed again.
            m.d.comb += d.rd_addr.eq(best_idx)

        # SELECT keeps a good citizen and draws Rnd100 for a bad one; MUTTEST draws the second
        visit_good = good.bit_select(c, 1)
        m.d.comb += [cond.all_visited.eq(c == p_count), cond.good.eq(visit_good)]
        with m.If(st.SELECT):
            with m.If(c == p_count):
                m.d.sync += [c.eq(0), d.issued.eq(0), d.collected.eq(0)]
            with m.Elif(visit_good):
                m.d.sync += c.eq(c + 1)
            with m.Else():
                m.d.comb += d.take100.eq(rng.rnd100.valid)
        with m.If(st.MUTTEST):
            m.d.comb += d.take100.eq(rng.rnd100.valid)
        with m.If(st.SELECT | st.MUTTEST):
            m.d.sync += d.step.eq(FIRST_STEP)
        prob = Mux(st.SELECT, cfg.p_crossover, cfg.p_mutation)
        m.d.comb += [cond.r_valid.eq(d.take100), cond.r_below.eq(rng.rnd100.value < prob)]

        # CROSS: Rnd10 partner, Rnd32 start gene; citizen c and the partner from the bank (the
        # partner through the Rnd10 side of the address mux); the child replaces c
        partner = Signal(range(p_count))
        start_gene = Signal(range(n))
        own = Signal(citizen_layout(cfg))
        source = Signal(range(p_count))
        pos = Signal(range(n))
        m.d.comb += [bank.rnd10.eq(Mux(st.MUTATE, source, partner)), xo.own.eq(own),
                     xo.partner.eq(bank.r_data), xo.start.eq(start_gene)]
        with m.If(st.CROSS):
            with m.If(d.step == CrossStep.PARTNER):
                m.d.comb += d.take10.eq(rng.rnd10.valid)
                with m.If(rng.rnd10.valid):
                    m.d.sync += [partner.eq(rng.rnd10.value), d.step.eq(CrossStep.START)]
            with m.Elif(d.step == CrossStep.START):
                m.d.comb += [d.take32.eq(rng.rnd32.valid), d.rd_addr.eq(c)]
                with m.If(rng.rnd32.valid):
                    m.d.sync += [start_gene.eq(rng.rnd32.value), d.step.eq(CrossStep.OWN)]
            with m.Elif(d.step == CrossStep.OWN):
                m.d.comb += bank.sel_random.eq(1)
                m.d.sync += [own.eq(bank.r_data), d.step.eq(CrossStep.MATE)]
            with m.Elif(d.step == CrossStep.MATE):
                m.d.comb += [bank.sel_random.eq(1), xo.valid.eq(1)]
                m.d.sync += d.step.eq(CrossStep.WRITE)
            with m.Else():  # CrossStep.WRITE
                m.d.comb += write(xo.child) + [d.op_done.eq(1)]
                m.d.sync += [c.eq(c + 1), d.step.eq(FIRST_STEP)]

        # MUTATE: Rnd10 source, Rnd32 position, Rnd256 value; the child replaces c
        m.d.comb += [mut.source.eq(bank.r_data), mut.pos.eq(pos), mut.raw.eq(rng.rnd256.value)]
        with m.If(st.MUTATE):
            with m.If(d.step == MutateStep.SOURCE):
                m.d.comb += d.take10.eq(rng.rnd10.valid)
                with m.If(rng.rnd10.valid):
                    m.d.sync += [source.eq(rng.rnd10.value), d.step.eq(MutateStep.POSITION)]
            with m.Elif(d.step == MutateStep.POSITION):
                m.d.comb += d.take32.eq(rng.rnd32.valid)
                with m.If(rng.rnd32.valid):
                    m.d.sync += [pos.eq(rng.rnd32.value), d.step.eq(MutateStep.ADDRESS)]
            with m.Elif(d.step == MutateStep.ADDRESS):
                m.d.comb += bank.sel_random.eq(1)
                m.d.sync += d.step.eq(MutateStep.VALUE)
            with m.Elif(d.step == MutateStep.VALUE):
                m.d.comb += [bank.sel_random.eq(1), d.take256.eq(rng.rnd256.valid),
                             mut.valid.eq(rng.rnd256.valid)]
                with m.If(rng.rnd256.valid):
                    m.d.sync += d.step.eq(MutateStep.WRITE)
            with m.Else():  # MutateStep.WRITE
                m.d.comb += write(mut.child) + [d.op_done.eq(1)]
                m.d.sync += [c.eq(c + 1), d.step.eq(FIRST_STEP)]
        return best_idx
