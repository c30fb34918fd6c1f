"""The segment GA in the scan-line engine; golden model :func:`golden.ga.match_lines` with
``algorithm="segment"``."""

from __future__ import annotations

import enum

from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal, signed

from golden.config import Config

from .common import citizen_layout
from .engine_datapath import FIRST_STEP, CreateStep, EngineDatapath, sweep_levels
from .operators import Mutation

__all__ = ["UpdateStep", "sum_tree", "SegmentGA"]


class UpdateStep(enum.IntEnum):
    """Cycles of UPDATE, counted in a register of their own: TAKE, then ``stages`` cycles of the
    elite's cost through the sum tree from SUM on; the state ends at ``SUM + stages``."""

    TAKE = 0  #: the elite takes the winning active genes and their segment costs
    SUM = 1   #: the first cycle of the sum tree


def sum_tree(m: Module, values: list, width: int, name: str) -> tuple[Signal, int]:
    """Sum of ``values`` through registered stages of four-input adders; (sum, stages)."""
    stage = 0
    while len(values) > 1:
        nxt = []
        for k in range(0, len(values), 4):
            s = Signal(width, name=f"{name}_s{stage}_{k // 4}")
            group = values[k:k + 4]  # timing (issue 15): summed as (a + b) + (c + d), two adder levels
            acc = group[0] if len(group) == 1 else group[0] + group[1]
            if len(group) > 2:
                acc = acc + (group[2] if len(group) == 3 else group[2] + group[3])
            m.d.sync += s.eq(acc)
            nxt.append(s)
        values = nxt
        stage += 1
    if stage == 0:
        s = Signal(width, name=f"{name}_s0")
        m.d.sync += s.eq(values[0])
        return s, 1
    return values[0], stage


class SegmentGA:
    """The segment GA over the engine's shared datapath: SWEEP (or BASECREATE), BASE, then per
    generation MUTANTS/WAIT and UPDATE, until the cost is below the stop threshold, the last
    generation or a stall.

    Not a component of its own: :meth:`elaborate_into` adds the mutation operator (``mut``) and the
    logic of the segment states to the engine's module, so the engine's Verilog has no extra level of
    hierarchy (a submodule would add one and change the Verilog).

    SWEEP sends one constant citizen per disparity level through the fitness module and keeps per
    gene the level of lowest local cost (the block match); without the sweep a create-gene citizen
    stands in for it. BASE evaluates the elite (the block match, or the previous line's best when
    ``seeded``). Each generation builds population - 1 mutants of the elite, each stepping the genes
    of one parity by a Rnd256 step, back to back into the fitness module; the segment costs come
    back one beat per segment and every active gene takes the best candidate (the elite wins ties).
    UPDATE then sums the elite's segment costs through a registered tree of four-input adders.

    Pipeline registers for the clock (issue 15, none of them adds a cycle): each segment beat is
    registered (its local cost, S_(i-1), S_i, the mutant's genes and its gene decoded one-hot) and
    compared the next cycle by each gene against its own candidate (``c_loc``) or block-match cost
    (``bm_loc``); the gene the mutant builder steps comes from a shift register of the active genes;
    the next generation's candidates are loaded at the end of UPDATE (and BASE) whether or not the
    line stops; the sum tree adds each group of four as (a + b) + (c + d); a mutant is written into
    the gene bank a cycle after the fitness module accepts it, from registers of its own.

    Latency: :func:`golden.cycles.line_cycles` gives the exact cycles of a line from the generations
    it ran (checked on every line of the engine test); the cap ``cfg.generations`` bounds it,
    :func:`golden.cycles.line_cycle_bound` (6,649 cycles in the segment preset, 14 generations).
    Measured on the motorcycle pair at 640 pixels, 20 lanes, about 5,300 cycles per line (median,
    10 generations; README). The line's result is the elite in ``best``. Throughput: one
    line at a time; the elite survives ``start`` as the next line's seed. Reset: synchronous; the
    stall counter and the UPDATE counter return to 0 in IDLE, the candidates are set from the elite
    before every generation, the block-match registers by the first sweep level.
    """

    def __init__(self, cfg: Config):
        if cfg.algorithm != "segment":
            raise ValueError(f"SegmentGA needs algorithm 'segment', not {cfg.algorithm!r}")
        self.cfg = cfg

    def elaborate_into(self, m: Module, d: EngineDatapath) -> None:
        """Add the segment GA to ``m``; the line's result is the elite in ``d.best``."""
        cfg = self.cfg
        st, cond = d.state, d.cond
        bank, fit, create, rng = d.bank, d.fit, d.create, d.rng
        p_count, n = cfg.population, cfg.n_genes
        seg_w = cfg.segment_cost_bits
        loc_w = seg_w + 1
        gene = signed(cfg.gene_bits)
        levels = sweep_levels(cfg)
        m.submodules.mut = mut = Mutation(cfg)
        elite = d.best  # the line's result; it survives into the next line as its seed
        matched = Signal(citizen_layout(cfg))  # the block match (or a create-gene citizen)
        sb = Array(Signal(seg_w, name=f"sb{i}") for i in range(n))  # the elite's segment costs
        bm_loc = Array(Signal(loc_w, name=f"bm_loc{i}") for i in range(n))
        c_loc = Array(Signal(loc_w, name=f"c_loc{i}") for i in range(n))  # per-gene candidates
        c_val = Array(Signal(gene, name=f"c_val{i}") for i in range(n))
        c_sp = Array(Signal(seg_w, name=f"c_sp{i}") for i in range(n))
        c_sc = Array(Signal(seg_w, name=f"c_sc{i}") for i in range(n))
        parity = d.gen[0]
        from_match = d.seeded & (d.gen < 2)
        if cfg.couple_weight:  # a seeded line's costs couple to its seed, kept from the IDLE cycles
            prior = Signal(citizen_layout(cfg))
            with m.If(st.IDLE):
                m.d.sync += prior.eq(elite)
            m.d.comb += [fit.prior.eq(prior), fit.couple.eq(d.seeded)]
        active = [list(range(par, n, 2)) for par in (0, 1)]

        # ---- issue side: sweep citizens, the elite, the mutants ----
        level = Signal(gene)
        m.d.comb += level.eq(cfg.disp_min + d.issued * cfg.sweep_step)
        with m.If(st.SWEEP):
            m.d.comb += [d.fit_genes.eq(Cat(*([level] * n))), d.fit_tag.eq(d.issued),
                         d.fit_valid.eq(d.issued < levels)]
        with m.If(st.BASE):
            m.d.comb += [d.fit_genes.eq(elite), d.fit_tag.eq(0), d.fit_valid.eq(d.issued == 0)]
        with m.If((st.SWEEP | st.BASE | st.MUTANTS) & d.accept):
            m.d.sync += d.issued.eq(d.issued + 1)

        # BASECREATE: without the sweep a create-gene citizen stands in for the block match
        m.d.comb += create.start.eq(st.BASECREATE & (d.step == CreateStep.START))
        with m.If(st.BASECREATE & (d.step == CreateStep.START)):
            m.d.sync += d.step.eq(CreateStep.WAIT)
        m.d.comb += cond.created.eq(st.BASECREATE & create.o.valid)
        with m.If(st.BASECREATE & create.o.valid):
            m.d.sync += [matched.eq(create.o.payload), d.step.eq(FIRST_STEP), d.issued.eq(0),
                         d.collected.eq(0)]
            with m.If(~d.seeded):
                m.d.sync += elite.eq(create.o.payload)

        # MUTANTS: the builder copies the elite and steps its active genes, one Rnd256 per gene,
        # in gene order; in generations 0 and 1 of a seeded line mutant 0 takes the block match's
        # active genes instead
        word = Signal(citizen_layout(cfg))
        ready = Signal()   # word holds a complete mutant
        fresh = Signal()   # word must be started from the elite
        bptr = Signal(range(len(active[0])))  # wraps after the last active gene
        cur = Signal(range(n))
        table = [Array(Const(g, range(n)) for g in active[par]) for par in (0, 1)]
        m.d.comb += cur.eq(Mux(parity, table[1][bptr], table[0][bptr]))
        n_active = Mux(parity, len(active[1]), len(active[0]))
        # timing (issue 15): the gene being stepped comes from a shift register of the elite's active
        # genes in gene order (loaded when a mutant is started, shifted with every step), not from
        # an Array read of the elite by cur in front of the step's adder; no cycle more
        todo = [Signal(gene, name=f"todo{j}") for j in range(len(active[0]))]
        m.d.comb += [mut.gene.eq(todo[0]), mut.step_raw.eq(rng.rnd256.value)]
        building = st.MUTANTS & (d.issued < p_count - 1)
        with m.If(building & fresh):
            m.d.sync += [fresh.eq(0), bptr.eq(0)]
            for j, t in enumerate(todo):
                odd = elite[active[1][j]] if j < len(active[1]) else elite[active[0][j]]
                m.d.sync += t.eq(Mux(parity, odd, elite[active[0][j]]))
            with m.If(from_match & (d.issued == 0)):
                for par in (0, 1):
                    with m.If(parity == par):
                        m.d.sync += [word[g].eq(matched[g] if g in active[par] else elite[g])
                                     for g in range(n)]
                m.d.sync += ready.eq(1)
            with m.Else():
                m.d.sync += word.eq(elite)
        with m.Elif(building & ~ready):
            m.d.comb += d.take256.eq(rng.rnd256.valid)
            with m.If(rng.rnd256.valid):
                m.d.sync += [word[cur].eq(mut.stepped), bptr.eq(bptr + 1)]
                m.d.sync += [t.eq(nx) for t, nx in zip(todo, todo[1:])]
                with m.If(bptr == n_active - 1):
                    m.d.sync += ready.eq(1)
        # timing (issue 15): the gene bank's write is registered, a cycle after the accept, from
        # registers of its own (slot, genes, enable), so the issue logic (issued, its compare and the
        # fitness handshake) no longer reaches the block RAM's ports. No cycle more: slot k + 1 is
        # read when mutant k's beats come out of the fitness module, fitness_depth cycles on at least.
        w_slot = Signal(range(p_count), name="w_slot")
        w_genes = Signal(citizen_layout(cfg), name="w_genes")
        w_en = Signal(name="w_en")
        m.d.comb += [bank.addr_in.eq(w_slot), bank.w_data.eq(w_genes), bank.w_mask.eq(-1),
                     bank.w_en.eq(w_en)]
        m.d.sync += w_en.eq(st.MUTANTS & d.accept)
        with m.If(st.MUTANTS):
            m.d.comb += [d.fit_genes.eq(word), d.fit_tag.eq(d.issued),
                         d.fit_valid.eq(ready & (d.issued < p_count - 1))]
            with m.If(d.accept):  # mutant k goes into bank slot k + 1
                m.d.sync += [w_slot.eq(d.issued + 1), w_genes.eq(word), ready.eq(0), fresh.eq(1)]
        m.d.comb += cond.issued.eq(d.issued == p_count - 1)

        # ---- collect side: one beat per segment, in segment order ----
        beat = fit.seg.valid
        i = fit.seg.payload.index
        s_cost = fit.seg.payload.cost
        prev = Signal(seg_w)  # S_(i-1) of the same citizen
        loc = Signal(loc_w)   # L_i = S_(i-1) + S_i, S_0 for gene 0
        m.d.comb += loc.eq(Mux(i == 0, s_cost, prev + s_cost))
        last_beat = beat & (i == n - 1)
        with m.If(beat):
            m.d.sync += prev.eq(s_cost)
        with m.If(last_beat):
            m.d.sync += d.collected.eq(d.collected + 1)

        # timing (issue 15): the beat's compare is registered one cycle. The collect stage takes the
        # beat, its local cost loc, S_(i-1), S_i, the mutant's genes (r_data) and the gene's one-hot
        # (its segment number decoded) into registers; the next cycle each gene compares the
        # registered loc with its own candidate (no Array read by the segment number) and loads.
        # Costs no cycle: the last beat of a round comes out while collected is counted, and the
        # state that reads the result (UPDATE's TAKE, or BASE issuing the elite) begins the cycle
        # after the compare; SWEEP's elite takes the compare's outcome directly (matched_nx below).
        out_level = Signal(gene)
        m.d.comb += out_level.eq(cfg.disp_min + d.collected * cfg.sweep_step)
        q_loc = Signal(loc_w)             # loc of the registered beat
        q_prev = Signal(seg_w)            # its S_(i-1)
        q_cost = Signal(seg_w)            # its S_i
        q_val = Signal(citizen_layout(cfg))  # the genes of its mutant (r_data)
        q_level = Signal(gene)            # SWEEP: the level of its citizen
        q_first = Signal()                # SWEEP: the first level
        q_sweep = Signal(n)               # SWEEP beat, one-hot by gene
        q_cand = Signal(n)                # MUTANTS/WAIT beat of an active gene, one-hot by gene
        m.d.sync += [q_loc.eq(loc), q_prev.eq(prev), q_cost.eq(s_cost), q_val.eq(bank.r_data),
                     q_level.eq(out_level), q_first.eq(d.collected == 0)]
        for g in range(n):
            hit = beat & (i == g)
            m.d.sync += [q_sweep[g].eq(st.SWEEP & hit),
                         q_cand[g].eq((st.MUTANTS | st.WAIT) & hit & (parity == g % 2))]

        # SWEEP: per gene the level of lowest local cost, the lowest level on ties
        matched_nx = Signal(citizen_layout(cfg))  # matched with the registered beat's compare
        m.d.comb += matched_nx.eq(matched)
        for g in range(n):
            with m.If(q_sweep[g] & (q_first | (q_loc < bm_loc[g]))):
                m.d.comb += matched_nx[g].eq(q_level)
                m.d.sync += [bm_loc[g].eq(q_loc), matched[g].eq(q_level)]
        with m.If(st.SWEEP & (d.collected == levels)):
            m.d.sync += [d.issued.eq(0), d.collected.eq(0)]
            with m.If(~d.seeded):
                m.d.sync += elite.eq(matched_nx)

        # BASE: the elite's segment costs and total
        base_total = Signal(cfg.cost_bits)
        with m.If(st.BASE & beat):
            m.d.sync += [sb[i].eq(s_cost), base_total.eq(Mux(i == 0, s_cost, base_total + s_cost))]

        # the mutant whose beats come out next cycle is addressed now: r_data holds its genes
        next_out = Signal(range(p_count + 1))
        m.d.comb += [next_out.eq(d.collected + last_beat), d.rd_addr.eq(next_out + 1)]
        for g in range(n):  # the registered beat (above) against gene g's own candidate
            with m.If(q_cand[g] & (q_loc < c_loc[g])):
                m.d.sync += [c_loc[g].eq(q_loc), c_val[g].eq(q_val[g]), c_sp[g].eq(q_prev),
                             c_sc[g].eq(q_cost)]

        def new_generation():
            """The candidates start as the elite itself, which wins ties."""
            stmts = [d.issued.eq(0), d.collected.eq(0), fresh.eq(1), ready.eq(0)]
            for g in range(n):
                left = sb[g - 1] if g > 0 else Const(0, seg_w)
                stmts += [c_loc[g].eq(left + sb[g]), c_val[g].eq(elite[g]), c_sp[g].eq(left),
                          c_sc[g].eq(sb[g])]
            return stmts

        def below_stop(cost):
            """cost < the stop threshold; never, with a threshold of 0 (no comparison to build)."""
            return cost < cfg.stop_threshold if cfg.stop_threshold else Const(0)

        # UPDATE: the elite takes the winning active genes and their segment costs, then the sum
        changed = Signal()
        stall = Signal(range(cfg.generations + 2))
        upd = Signal(range(8))
        total, stages = sum_tree(m, list(sb), cfg.cost_bits, "total")
        new_stall = Mux(changed, 0, stall + 1)
        stalled = (new_stall >= cfg.stall_generations) if cfg.stall_generations else Const(0)
        upd_done = st.UPDATE & (upd == UpdateStep.SUM + stages)
        finish_upd = upd_done & (below_stop(total) | (d.gen == cfg.generations) | stalled)
        with m.If(st.UPDATE):
            with m.If(upd == UpdateStep.TAKE):
                for par in (0, 1):
                    with m.If(parity == par):
                        for g in active[par]:
                            m.d.sync += [elite[g].eq(c_val[g]), sb[g].eq(c_sc[g])]
                            if g > 0:
                                m.d.sync += sb[g - 1].eq(c_sp[g])
                diff = Const(0)
                for g in range(n):
                    diff = diff | ((c_val[g] != elite[g]) & (parity == g % 2))
                m.d.sync += [changed.eq(diff), d.gen.eq(d.gen + 1), upd.eq(UpdateStep.SUM)]
            with m.Elif(~upd_done):  # the sum tree
                m.d.sync += upd.eq(upd + 1)
            with m.Else():
                # timing (issue 15): the next generation's start is loaded whether or not the line
                # stops (after a stop nothing reads it), so the stop decision (the total's compare)
                # does not gate the enables of every candidate register
                m.d.sync += [stall.eq(new_stall), upd.eq(UpdateStep.TAKE), d.best_cost.eq(total)]
                m.d.sync += new_generation()
        m.d.comb += d.op_done.eq(upd_done)

        base_done = st.BASE & (d.collected == 1)
        m.d.comb += cond.finish.eq(Mux(st.BASE, below_stop(base_total), finish_upd))
        with m.If(base_done):  # new_generation() unconditional, as at the end of UPDATE
            m.d.sync += [d.best_cost.eq(base_total)] + new_generation()
        m.d.comb += cond.collected.eq(Mux(st.SWEEP, d.collected == levels,
                                          Mux(st.BASE, d.collected == 1, d.collected == p_count - 1)))
        with m.If(st.IDLE):
            m.d.sync += [stall.eq(0), upd.eq(UpdateStep.TAKE)]
