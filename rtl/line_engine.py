"""The scan-line engine: figure 7's datapath around the control unit; golden model
:func:`golden.ga.match_lines`."""

from __future__ import annotations

from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal, signed, unsigned
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config

from .common import strobe
from .control import Control, state_layout
from .fitness import Fitness
from .gene_bank import GeneBank
from .line_memory import LeftLineMemory, RightLineMemory
from .operators import CreateGene, Crossover, Mutation, citizen_layout
from .rng import RandomSource
from .smoother import pixel_layout

__all__ = ["disparity_layout", "LineEngine"]


def disparity_layout(cfg: Config) -> data.ArrayLayout:
    """One output beat: N(x) = d_i * m + (d_(i+1) - d_i) * r of ``lanes`` consecutive pixels."""
    return data.ArrayLayout(signed(cfg.disparity_bits), cfg.lanes)


def _sum_tree(m: Module, values: list, width: int, name: str) -> tuple[Signal, int]:
    """Sum of ``values`` through registered stages of four-input adders; (sum, stages)."""
    stage = 0
    while len(values) > 1:
        nxt = []
        for k in range(0, len(values), 4):
            s = Signal(width, name=f"{name}_s{stage}_{k // 4}")
            acc = values[k]
            for v in values[k + 1:k + 4]:
                acc = acc + v
            m.d.sync += s.eq(acc)
            nxt.append(s)
        values = nxt
        stage += 1
    if stage == 0:
        s = Signal(width, name=f"{name}_s0")
        m.d.sync += s.eq(values[0])
        return s, 1
    return values[0], stage


class LineEngine(wiring.Component):
    """One scan line through the GA, bit for bit what :func:`golden.ga.match_lines` computes.

    Ties the line memories, the random source, the fitness module, create-gene, crossover, mutation,
    the gene bank and the one-hot control unit together; ``cfg.algorithm`` selects the paper's GA
    or the segment GA at elaboration.

    Protocol
        1. Load the line: the left camera's smoothed pixels into ``left_pixels`` and the right
           camera's into ``right_pixels`` (pixel_layout flows; the line memories write pixel k at
           address W-1-k, so the engine matches the mirrored pair, see golden/frame.py). They map to
           the paper's I_r and I_l respectively.
        2. Pulse ``start`` (with ``seeded`` high if the segment GA may seed from the line before:
           the engine keeps the previous line's best citizen). ``start`` empties the random FIFO;
           the host writes this line's random bytes into ``rnd`` from the next cycle on, keeping
           ahead of ``rnd_level``. A missing byte stalls the engine; it never changes the result.
        3. ``busy`` stays high until the line is done; ``done`` pulses when the last disparity beat
           has gone out. Then ``generations``, ``best_cost``, ``best``, ``cycles`` (clock cycles
           from ``start`` to ``done``) and ``draws`` (random registers taken; the FIFO gave
           4 + draws bytes) describe the line. ``evaluated`` shows every citizen's cost as it leaves
           the fitness module, for debugging against the golden model's per-generation costs.

    Output
        ``disp`` carries the line's dense disparity N(x) in units of 1/spacing pixel, ``lanes``
        pixels per beat, beat j holding matcher pixels j*lanes .. j*lanes + lanes - 1 (the mirrored
        line: matcher pixel x is camera pixel W-1-x), W/lanes beats on consecutive cycles.

    Line memories: with ``banks=1`` the line memories must not be written while ``busy``. With
    ``banks=2`` there are two pairs: lines are written alternately into pair 0 and pair 1 (a line
    claims its pair with its first pixel; both cameras' lines must arrive in step), and ``start``
    matches the oldest complete line, so the next line can arrive while one is matched. The pair is
    free again when its line has been matched to the end. ``line_ready`` says a pair is unclaimed
    (a line may begin), ``lines_waiting`` counts complete lines not yet started.
    ``camera_order`` sends the disparity in camera order instead (beat j holds camera pixels
    j*lanes .. j*lanes + lanes - 1, i.e. matcher pixels W-1-j*lanes down to W-lanes-j*lanes).

    ``state`` exposes the one-hot control state for tests and debugging.
    """

    def __init__(self, cfg: Config, *, tag_bits: int = 4, banks: int = 1, camera_order: bool = False):
        if cfg.algorithm == "segment" and cfg.seed_prev_line and cfg.seed_lag != 1:
            raise ValueError(f"the engine keeps one previous line; seed_lag must be 1, not {cfg.seed_lag}")
        if cfg.population > (1 << tag_bits):
            raise ValueError(f"tag_bits {tag_bits} cannot name {cfg.population} citizens")
        if banks not in (1, 2):
            raise ValueError(f"banks must be 1 or 2, not {banks!r}")
        self._cfg = cfg
        self._tag_bits = tag_bits
        self._banks = banks
        self._camera_order = camera_order
        px = pixel_layout(cfg)
        super().__init__({
            "left_pixels": In(strobe(px)),
            "right_pixels": In(strobe(px)),
            "left_written": Out(1),
            "right_written": Out(1),
            "line_ready": Out(1),
            "lines_waiting": Out(range(3)),
            "rnd": In(stream.Signature(unsigned(8))),
            "rnd_level": Out(range(cfg.fifo_depth + 1)),
            "rnd_almost_empty": Out(1),
            "start": In(1),
            "seeded": In(1),
            "busy": Out(1),
            "done": Out(1),
            "generations": Out(range(cfg.generations + 1)),
            "best_cost": Out(unsigned(cfg.cost_bits)),
            "best": Out(citizen_layout(cfg)),
            "cycles": Out(unsigned(32)),
            "draws": Out(unsigned(32)),
            "evaluated": Out(strobe(unsigned(cfg.cost_bits))),
            "disp": Out(strobe(disparity_layout(cfg))),
            "state": Out(state_layout()),
        })

    def elaborate(self, platform):
        m = Module()
        cfg = self._cfg
        paper = cfg.algorithm == "paper"
        n, p_count, lanes, msp = cfg.n_genes, cfg.population, cfg.lanes, cfg.spacing

        m.submodules.rng = rng = RandomSource(cfg)
        m.submodules.bank = bank = GeneBank(cfg)
        m.submodules.fit = fit = Fitness(cfg, tag_bits=self._tag_bits)
        m.submodules.create = create = CreateGene(cfg)
        m.submodules.ctl = ctl = Control()
        st, cond = ctl.state, ctl.cond

        wiring.connect(m, wiring.flipped(self.rnd), rng.i)
        self._line_memories(m, fit, st)
        m.d.comb += [
            self.rnd_level.eq(rng.level), self.rnd_almost_empty.eq(rng.almost_empty),
            self.state.eq(st), fit.threshold.eq(cfg.good_threshold),
            create.rnd.value.eq(rng.rnd256.value), create.rnd.valid.eq(rng.rnd256.valid),
            cond.start.eq(self.start), cond.paper.eq(int(paper)), cond.sweep.eq(int(cfg.init_sweep)),
        ]

        # ---- state shared by both algorithms -----------------------------------------------
        levels = (cfg.disp_max - cfg.disp_min) // cfg.sweep_step + 1
        d = _Datapath(
            issued=Signal(range(max(p_count, levels) + 1)),     # citizens of the round accepted
            collected=Signal(range(max(p_count, levels) + 1)),  # citizens of the round completed
            gen=Signal(range(cfg.generations + 1)),
            ph=Signal(range(8)),  # step inside a state
            best=Signal(citizen_layout(cfg)),
            best_cost=Signal(cfg.cost_bits),
            seeded=Signal(),
            rd_addr=Signal(range(p_count)),  # gene bank read address (C_Addr_In)
            rd_q=Signal(range(p_count)),     # the address r_data belongs to
            fit_genes=Signal(citizen_layout(cfg)),
            fit_tag=Signal(self._tag_bits),
            fit_valid=Signal(),
            take256=Signal(), take100=Signal(), take32=Signal(), take10=Signal(),
            op_done=Signal(),
        )
        d.accept = fit.i.valid & fit.i.ready
        cycles = Signal(32)
        draws = Signal(32)
        m.d.comb += [self.draws.eq(draws), self.evaluated.valid.eq(fit.total.valid),
                     self.evaluated.payload.eq(fit.total.payload.cost)]
        with m.If(rng.rnd256.take | rng.rnd100.take | rng.rnd32.take | rng.rnd10.take):
            m.d.sync += draws.eq(draws + 1)
        m.d.comb += [
            self.generations.eq(d.gen), self.best_cost.eq(d.best_cost), self.best.eq(d.best),
            self.cycles.eq(cycles), self.busy.eq(~st.IDLE),
            fit.i.payload.genes.eq(d.fit_genes), fit.i.payload.tag.eq(d.fit_tag), fit.i.valid.eq(d.fit_valid),
            rng.rnd256.take.eq(d.take256 | create.rnd.take), rng.rnd100.take.eq(d.take100),
            rng.rnd32.take.eq(d.take32), rng.rnd10.take.eq(d.take10),
            bank.c_addr_in.eq(d.rd_addr), cond.op_done.eq(d.op_done),
            rng.flush.eq(st.IDLE & self.start),
        ]
        m.d.sync += d.rd_q.eq(bank.addr_out)
        with m.If(~st.IDLE):
            m.d.sync += cycles.eq(cycles + 1)
        with m.If(st.IDLE & self.start):
            m.d.sync += [d.issued.eq(0), d.collected.eq(0), d.gen.eq(0), d.ph.eq(0), cycles.eq(1),
                         draws.eq(0), d.seeded.eq(self.seeded & int(cfg.seed_prev_line and not paper))]

        if paper:
            best_idx = self._paper(m, cfg, ctl, bank, fit, create, rng, d)
        else:
            best_idx = Const(0)
            self._segment(m, cfg, ctl, bank, fit, create, rng, d)

        # ---- OUT: the best citizen's dense disparity, lanes pixels per beat ------------------
        beats, per_seg = cfg.width // lanes, msp // lanes
        beat = Signal(range(beats))
        seg_i = Signal(range(n))
        sub = Signal(range(max(per_seg, 2)))
        g0, g1 = Signal(signed(cfg.gene_bits)), Signal(signed(cfg.gene_bits))
        nxt = [d.best[k + 1] for k in range(n - 1)] + [d.best[n - 1]]  # d_n holds d_(n-1)
        m.d.comb += [g0.eq(Array(d.best[k] for k in range(n))[seg_i]), g1.eq(Array(nxt)[seg_i])]
        # two stages: the gene pair of the beat, then N = d_i * m + (d_(i+1) - d_i) * r per lane
        base = Signal(signed(cfg.disparity_bits))
        delta = Signal(signed(cfg.gene_bits + 1))
        sub_q = Signal.like(sub)
        m.d.sync += [base.eq(g0 * msp), delta.eq(g1 - g0), sub_q.eq(sub)]
        disp = Signal(disparity_layout(cfg))
        rev = self._camera_order
        for r in range(lanes):
            rr = sub_q * lanes + r if per_seg > 1 else Const(r)
            m.d.sync += disp[lanes - 1 - r if rev else r].eq(base + delta * rr)
        first_seg, first_sub = (n - 1, per_seg - 1) if rev else (0, 0)
        step_seg = -1 if rev else 1
        emitting = Signal()
        m.d.sync += [emitting.eq(st.OUT & (d.ph == 2)), self.disp.valid.eq(emitting)]
        m.d.comb += [self.disp.payload.eq(disp), self.done.eq(st.OUT & (d.ph == 4)),
                     cond.emitted.eq(st.OUT & (d.ph == 4))]
        with m.If(st.OUT):
            with m.If(d.ph == 0):
                m.d.comb += d.rd_addr.eq(best_idx)
                m.d.sync += d.ph.eq(1)
            with m.Elif(d.ph == 1):
                if paper:  # r_data holds the best citizen of the last evaluation
                    m.d.sync += d.best.eq(bank.r_data)
                m.d.sync += [d.ph.eq(2), beat.eq(0), seg_i.eq(first_seg), sub.eq(first_sub)]
            with m.Elif(d.ph == 2):
                m.d.sync += beat.eq(beat + 1)
                if per_seg > 1:
                    wrap = sub == (0 if rev else per_seg - 1)
                    m.d.sync += sub.eq(Mux(wrap, first_sub, sub + step_seg))
                    with m.If(wrap):
                        m.d.sync += seg_i.eq(seg_i + step_seg)
                else:
                    m.d.sync += seg_i.eq(seg_i + step_seg)
                with m.If(beat == beats - 1):
                    m.d.sync += d.ph.eq(3)
            with m.Elif(d.ph == 3):  # the last beat is in the second stage
                m.d.sync += d.ph.eq(4)
            with m.Else():  # the last beat is on disp; done
                m.d.sync += d.ph.eq(0)
        return m

    # ---- line memories ------------------------------------------------------------------------
    def _line_memories(self, m, fit, st):
        """One or two pairs of Left/Right line memories; the fitness module reads the active pair."""
        cfg = self._cfg
        pairs = []
        for k in range(self._banks):
            lmem, rmem = LeftLineMemory(cfg), RightLineMemory(cfg)
            m.submodules[f"lmem{k}"], m.submodules[f"rmem{k}"] = lmem, rmem
            pairs.append((lmem, rmem))
        if self._banks == 1:
            lmem, rmem = pairs[0]
            wiring.connect(m, wiring.flipped(self.left_pixels), rmem.i)
            wiring.connect(m, wiring.flipped(self.right_pixels), lmem.i)
            wiring.connect(m, fit.left, lmem.r)
            wiring.connect(m, fit.right, rmem.r)
            m.d.comb += [self.left_written.eq(rmem.written), self.right_written.eq(lmem.written),
                         self.line_ready.eq(st.IDLE), self.lines_waiting.eq(0)]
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
        first_px = self.left_pixels.valid & self.left_pixels.payload.first
        cur = Signal()
        m.d.comb += cur.eq(Mux(first_px, nxt, wsel))
        with m.If(first_px):
            m.d.sync += [wsel.eq(nxt), nxt.eq(~nxt), claimed.bit_select(nxt, 1).eq(1)]
        for k, (lmem, rmem) in enumerate(pairs):
            m.d.comb += [
                rmem.i.valid.eq(self.left_pixels.valid & (cur == k)),
                rmem.i.payload.eq(self.left_pixels.payload),
                lmem.i.valid.eq(self.right_pixels.valid & (cur == k)),
                lmem.i.payload.eq(self.right_pixels.payload),
                lmem.r.addr.eq(fit.left.addr), rmem.r.addr.eq(fit.right.addr),
            ]
        m.d.comb += [
            fit.left.data.eq(Mux(rsel, pairs[1][0].r.data, pairs[0][0].r.data)),
            fit.right.data.eq(Mux(rsel, pairs[1][1].r.data, pairs[0][1].r.data)),
            self.left_written.eq(Mux(wsel, pairs[1][1].written, pairs[0][1].written)),
            self.right_written.eq(Mux(wsel, pairs[1][0].written, pairs[0][0].written)),
            self.line_ready.eq(~claimed.all()),
        ]
        got_l = lw | self.right_written
        got_r = rw | self.left_written
        with m.If(got_l & got_r):
            m.d.sync += [lw.eq(0), rw.eq(0), full.bit_select(wsel, 1).eq(1)]
        with m.Else():
            m.d.sync += [lw.eq(got_l), rw.eq(got_r)]
        with m.If(st.IDLE & self.start):
            m.d.sync += [rsel.eq(nsel), nsel.eq(~nsel)]
        with m.If(self.done):
            m.d.sync += [full.bit_select(rsel, 1).eq(0), claimed.bit_select(rsel, 1).eq(0)]
        m.d.comb += self.lines_waiting.eq(full[0] + full[1] - ~st.IDLE)

    # ---- the paper's GA (section 3.1, figure 3) ---------------------------------------------
    def _paper(self, m, cfg, ctl, bank, fit, create, rng, d):
        st, cond = ctl.state, ctl.cond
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
                                    | (st.INSERT & (d.ph == 0)))
        with m.If(st.INSERT & (d.ph == 0)):
            m.d.sync += d.ph.eq(1)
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
            m.d.sync += [c.eq(0), d.ph.eq(0)]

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
            m.d.sync += d.ph.eq(0)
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
            with m.If(d.ph == 0):
                m.d.comb += d.take10.eq(rng.rnd10.valid)
                with m.If(rng.rnd10.valid):
                    m.d.sync += [partner.eq(rng.rnd10.value), d.ph.eq(1)]
            with m.Elif(d.ph == 1):
                m.d.comb += [d.take32.eq(rng.rnd32.valid), d.rd_addr.eq(c)]
                with m.If(rng.rnd32.valid):
                    m.d.sync += [start_gene.eq(rng.rnd32.value), d.ph.eq(2)]
            with m.Elif(d.ph == 2):  # r_data: citizen c; now address the partner
                m.d.comb += bank.sel_random.eq(1)
                m.d.sync += [own.eq(bank.r_data), d.ph.eq(3)]
            with m.Elif(d.ph == 3):  # r_data: the partner
                m.d.comb += [bank.sel_random.eq(1), xo.valid.eq(1)]
                m.d.sync += d.ph.eq(4)
            with m.Else():  # the child
                m.d.comb += write(xo.child) + [d.op_done.eq(1)]
                m.d.sync += [c.eq(c + 1), d.ph.eq(0)]

        # MUTATE: Rnd10 source, Rnd32 position, Rnd256 value; the child replaces c
        m.d.comb += [mut.source.eq(bank.r_data), mut.pos.eq(pos), mut.raw.eq(rng.rnd256.value)]
        with m.If(st.MUTATE):
            with m.If(d.ph == 0):
                m.d.comb += d.take10.eq(rng.rnd10.valid)
                with m.If(rng.rnd10.valid):
                    m.d.sync += [source.eq(rng.rnd10.value), d.ph.eq(1)]
            with m.Elif(d.ph == 1):
                m.d.comb += d.take32.eq(rng.rnd32.valid)
                with m.If(rng.rnd32.valid):
                    m.d.sync += [pos.eq(rng.rnd32.value), d.ph.eq(2)]
            with m.Elif(d.ph == 2):  # address the source
                m.d.comb += bank.sel_random.eq(1)
                m.d.sync += d.ph.eq(3)
            with m.Elif(d.ph == 3):  # r_data: the source; the value byte
                m.d.comb += [bank.sel_random.eq(1), d.take256.eq(rng.rnd256.valid),
                             mut.valid.eq(rng.rnd256.valid)]
                with m.If(rng.rnd256.valid):
                    m.d.sync += d.ph.eq(4)
            with m.Else():
                m.d.comb += write(mut.child) + [d.op_done.eq(1)]
                m.d.sync += [c.eq(c + 1), d.ph.eq(0)]
        return best_idx

    # ---- the segment GA ----------------------------------------------------------------------
    def _segment(self, m, cfg, ctl, bank, fit, create, rng, d):
        st, cond = ctl.state, ctl.cond
        p_count, n = cfg.population, cfg.n_genes
        seg_w = cfg.segment_cost_bits
        loc_w = seg_w + 1
        gene = signed(cfg.gene_bits)
        levels = (cfg.disp_max - cfg.disp_min) // cfg.sweep_step + 1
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
        m.d.comb += create.start.eq(st.BASECREATE & (d.ph == 0))
        with m.If(st.BASECREATE & (d.ph == 0)):
            m.d.sync += d.ph.eq(1)
        m.d.comb += cond.created.eq(st.BASECREATE & create.o.valid)
        with m.If(st.BASECREATE & create.o.valid):
            m.d.sync += [matched.eq(create.o.payload), d.ph.eq(0), d.issued.eq(0), d.collected.eq(0)]
            with m.If(~d.seeded):
                m.d.sync += elite.eq(create.o.payload)

        # MUTANTS: the builder copies the elite and steps its active genes, one Rnd256 per gene,
        # in gene order; in generations 0 and 1 of a seeded line mutant 0 takes the block match's
        word = Signal(citizen_layout(cfg))
        ready = Signal()   # word holds a complete mutant
        fresh = Signal()   # word must be started from the elite
        bptr = Signal(range(len(active[0])))  # wraps after the last active gene
        cur = Signal(range(n))
        table = [Array(Const(g, range(n)) for g in active[par]) for par in (0, 1)]
        m.d.comb += cur.eq(Mux(parity, table[1][bptr], table[0][bptr]))
        n_active = Mux(parity, len(active[1]), len(active[0]))
        m.d.comb += [mut.gene.eq(elite[cur]), mut.step_raw.eq(rng.rnd256.value)]
        building = st.MUTANTS & (d.issued < p_count - 1)
        with m.If(building & fresh):
            m.d.sync += [fresh.eq(0), bptr.eq(0)]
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
                with m.If(bptr == n_active - 1):
                    m.d.sync += ready.eq(1)
        with m.If(st.MUTANTS):
            m.d.comb += [d.fit_genes.eq(word), d.fit_tag.eq(d.issued),
                         d.fit_valid.eq(ready & (d.issued < p_count - 1))]
            with m.If(d.accept):  # mutant k goes into bank slot k + 1
                m.d.comb += [bank.addr_in.eq(d.issued + 1), bank.w_data.eq(word), bank.w_mask.eq(-1),
                             bank.w_en.eq(1)]
                m.d.sync += [ready.eq(0), fresh.eq(1)]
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

        # SWEEP: per gene the level of lowest local cost, the lowest level on ties
        out_level = Signal(gene)
        m.d.comb += out_level.eq(cfg.disp_min + d.collected * cfg.sweep_step)
        with m.If(st.SWEEP & beat):
            with m.If((d.collected == 0) | (loc < bm_loc[i])):
                m.d.sync += [bm_loc[i].eq(loc), matched[i].eq(out_level)]
        with m.If(st.SWEEP & (d.collected == levels)):
            m.d.sync += [d.issued.eq(0), d.collected.eq(0)]
            with m.If(~d.seeded):
                m.d.sync += elite.eq(matched)

        # BASE: the elite's segment costs and total
        base_total = Signal(cfg.cost_bits)
        with m.If(st.BASE & beat):
            m.d.sync += [sb[i].eq(s_cost), base_total.eq(Mux(i == 0, s_cost, base_total + s_cost))]

        # the mutant whose beats come out next cycle is addressed now: r_data holds its genes
        next_out = Signal(range(p_count + 1))
        m.d.comb += [next_out.eq(d.collected + last_beat), d.rd_addr.eq(next_out + 1)]
        with m.If((st.MUTANTS | st.WAIT) & beat & (i[0] == parity) & (loc < c_loc[i])):
            m.d.sync += [c_loc[i].eq(loc), c_val[i].eq(bank.r_data[i]), c_sp[i].eq(prev), c_sc[i].eq(s_cost)]

        def new_generation():
            """The candidates start as the elite itself, which wins ties."""
            stmts = [d.issued.eq(0), d.collected.eq(0), fresh.eq(1), ready.eq(0)]
            for g in range(n):
                left = sb[g - 1] if g > 0 else Const(0, seg_w)
                stmts += [c_loc[g].eq(left + sb[g]), c_val[g].eq(elite[g]), c_sp[g].eq(left),
                          c_sc[g].eq(sb[g])]
            return stmts

        # UPDATE: the elite takes the winning active genes and their segment costs, then the sum
        changed = Signal()
        stall = Signal(range(cfg.generations + 2))
        upd = Signal(range(8))
        total, stages = _sum_tree(m, list(sb), cfg.cost_bits, "total")
        new_stall = Mux(changed, 0, stall + 1)
        stalled = (new_stall >= cfg.stall_generations) if cfg.stall_generations else Const(0)
        upd_done = st.UPDATE & (upd == stages + 1)
        finish_upd = upd_done & ((total < cfg.stop_threshold) | (d.gen == cfg.generations) | stalled)
        with m.If(st.UPDATE):
            with m.If(upd == 0):
                for par in (0, 1):
                    with m.If(parity == par):
                        for g in active[par]:
                            m.d.sync += [elite[g].eq(c_val[g]), sb[g].eq(c_sc[g])]
                            if g > 0:
                                m.d.sync += sb[g - 1].eq(c_sp[g])
                diff = Const(0)
                for g in range(n):
                    diff = diff | ((c_val[g] != elite[g]) & (parity == g % 2))
                m.d.sync += [changed.eq(diff), d.gen.eq(d.gen + 1), upd.eq(1)]
            with m.Elif(~upd_done):  # the sum tree
                m.d.sync += upd.eq(upd + 1)
            with m.Else():
                m.d.sync += [stall.eq(new_stall), upd.eq(0), d.best_cost.eq(total)]
                with m.If(~finish_upd):
                    m.d.sync += new_generation()
        m.d.comb += d.op_done.eq(upd_done)

        base_done = st.BASE & (d.collected == 1)
        m.d.comb += cond.finish.eq(Mux(st.BASE, base_total < cfg.stop_threshold, finish_upd))
        with m.If(base_done):
            m.d.sync += d.best_cost.eq(base_total)
            with m.If(base_total >= cfg.stop_threshold):
                m.d.sync += new_generation()
        m.d.comb += cond.collected.eq(Mux(st.SWEEP, d.collected == levels,
                                          Mux(st.BASE, d.collected == 1, d.collected == p_count - 1)))
        with m.If(st.IDLE):
            m.d.sync += [stall.eq(0), upd.eq(0)]


class _Datapath:
    """The registers and wires both algorithms share (a namespace, not hardware)."""

    def __init__(self, **signals):
        self.__dict__.update(signals)
