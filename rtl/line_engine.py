"""The scan-line engine: figure 7's datapath around the control unit; golden model
:func:`golden.ga.match_lines`.

The engine is a shell around its parts: the ports, the blocks both GA variants share, the shared
registers (:class:`rtl.engine_datapath.EngineDatapath`) and the output stage live here; the line
memories in :mod:`rtl.line_banks`, the paper's GA in :mod:`rtl.paper_ga` and the segment GA in
:mod:`rtl.segment_ga`. The parts elaborate into the engine's own module rather than as submodules,
which keeps the generated Verilog's hierarchy (and so its text) as it was before the split.
"""

from __future__ import annotations

import enum

from amaranth.hdl import Array, Const, Module, Mux, Signal, Value, signed, unsigned
from amaranth.lib import data, stream, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config

from .common import citizen_layout, strobe
from .control import Control, state_layout
from .engine_datapath import FIRST_STEP, EngineDatapath
from .fitness import Fitness
from .gene_bank import GeneBank
from .line_banks import LineBanks
from .operators import CreateGene
from .paper_ga import PaperGA
from .rng import RandomSource
from .segment_ga import SegmentGA
from .smoother import word_layout

__all__ = ["times_const", "disparity_layout", "OutStep", "LineEngine"]


def times_const(x: Value, k: int) -> Value:
    """``x * k`` for a constant ``k >= 0`` as shifts and adds of ``x`` (the canonical signed digits
    of ``k``), exact at full width, so that Yosys needs no DSP48 for it (issue 17: the output
    stage's 15 constant products were 15 of the engine's 35 DSP48s)."""
    terms, s = [], 0
    while k:
        if k & 1:
            digit = 2 - (k & 3)  # +1 or -1
            terms.append((x << s) if digit > 0 else -(x << s))
            k -= digit
        k >>= 1
        s += 1
    if not terms:
        return Const(0)
    out = terms[0]
    for t in terms[1:]:
        out = out + t
    return out


def disparity_layout(cfg: Config) -> data.ArrayLayout:
    """One output beat: N(x) = d_i * m + (d_(i+1) - d_i) * r of ``lanes`` consecutive pixels."""
    return data.ArrayLayout(signed(cfg.disparity_bits), cfg.lanes)


class OutStep(enum.IntEnum):
    """Sub-steps of OUT, the output stage."""

    ADDRESS = 0  #: paper GA: r_data holds the best citizen (addressed in CHECK and here): into ``best``
    LOAD = 1     #: the first beat's gene pair from ``best``
    EMIT = 2     #: one beat into the two-stage pipeline per cycle, W / lanes cycles
    DRAIN = 3    #: the last beat is in the second stage
    DONE = 4     #: the last beat is on ``disp``; ``done``


class LineEngine(wiring.Component):
    """One scan line through the GA, bit for bit what :func:`golden.ga.match_lines` computes.

    Ties the line memories, the random source, the fitness module, create-gene, crossover, mutation,
    the gene bank and the one-hot control unit together; ``cfg.algorithm`` selects the paper's GA
    or the segment GA at elaboration.

    Protocol
        1. Load the line: the left camera's smoothed pixels into ``left_pixels`` and the right
           camera's into ``right_pixels`` (word_layout flows; the line memories write pixel k at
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

    ``out_hold=True`` (as the Top uses every engine: their turns on the shared output, issue 17, and
    room in the output FIFO under back-pressure, issue 18) adds ``out_request`` (out: the line is
    matched and waits in OUT's first step) and ``out_hold`` (in: while high, the engine keeps
    waiting there; low for one cycle lets it emit its beats); the results and, with ``out_hold``
    low, the cycles are those of the engine without it.

    Latency: ``cycles`` from ``start`` to ``done``, set by the GA and the line; for the segment GA
    :func:`golden.cycles.line_cycles` is the exact count (``tb/test_line_engine.py`` checks every
    line) and :func:`golden.cycles.line_cycle_bound` its maximum. Measured on the
    motorcycle pair at 640 pixels and 20 lanes (README): the paper's GA about 47,300 cycles for a
    line that runs all 100 generations, 715 cycles for one that stops early after generation 1; the
    segment GA about 5,300 (median, 10 generations). The output takes W/lanes + 4 of these cycles
    (OUT: two cycles to fetch the best citizen, then the beats through a two-stage pipeline), and
    ``done`` comes with the last beat. The gene pair of a beat is a register loaded a cycle ahead
    (with the segment number's next value), so the gene select and the multiply by the spacing are
    in separate cycles without a cycle more (issue 15). The paper GA addresses the best citizen in
    the gene bank from CHECK on, so ``best`` takes it from the block RAM in OUT's first step and the
    first beat's gene pair comes from ``best``, a register (issue 15, no cycle more).

    Throughput: one line at a time; the next ``start`` is accepted in the IDLE cycle after ``done``.
    With ``banks=2`` the next line is loaded while one is matched, so lines follow each other at the
    engine's pace; with ``banks=1`` loading (W cycles) and matching alternate.

    Reset: synchronous. The control unit goes to IDLE, the counters and registers of the line, the
    line-memory pair selection and the random FIFO are cleared (``best`` is all zeros, so the first
    line after reset is started with ``seeded`` low); the block RAMs (line memories, gene bank) keep
    their contents, which no line reads before writing.
    """

    def __init__(self, cfg: Config, *, tag_bits: int = 4, banks: int = 1, camera_order: bool = False,
                 out_hold: bool = False):
        if cfg.algorithm == "segment" and cfg.seed_prev_line and cfg.seed_lag != 1:
            raise ValueError(f"the engine keeps one previous line; seed_lag must be 1, not {cfg.seed_lag}")
        if cfg.population > (1 << tag_bits):
            raise ValueError(f"tag_bits {tag_bits} cannot name {cfg.population} citizens")
        self._banks = LineBanks(cfg, banks=banks)
        self._cfg = cfg
        self._tag_bits = tag_bits
        self._camera_order = camera_order
        self._out_hold = out_hold
        px = word_layout(cfg)  # the line memories' words
        # issues 17 and 18 (the Top): with ``out_hold`` the engine waits in OUT's first step while
        # ``out_hold`` is high (``out_request`` says it waits), so that engines take turns on the
        # shared output and wait for room in its FIFO; without it the ports do not exist
        hold = {"out_request": Out(1), "out_hold": In(1)} if out_hold else {}
        super().__init__({**hold,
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
        n, lanes, msp = cfg.n_genes, cfg.lanes, cfg.spacing

        m.submodules.rng = rng = RandomSource(cfg)
        m.submodules.bank = bank = GeneBank(cfg)
        m.submodules.fit = fit = Fitness(cfg, tag_bits=self._tag_bits)
        m.submodules.create = create = CreateGene(cfg)
        m.submodules.ctl = ctl = Control()
        st, cond = ctl.state, ctl.cond

        wiring.connect(m, wiring.flipped(self.rnd), rng.i)
        self._banks.elaborate_into(m, self, fit, st)
        m.d.comb += [
            self.rnd_level.eq(rng.level), self.rnd_almost_empty.eq(rng.almost_empty),
            self.state.eq(st), fit.threshold.eq(cfg.good_threshold),
            create.rnd.value.eq(rng.rnd256.value), create.rnd.valid.eq(rng.rnd256.valid),
            cond.start.eq(self.start), cond.paper.eq(int(paper)), cond.sweep.eq(int(cfg.init_sweep)),
        ]

        # ---- state shared by both algorithms -----------------------------------------------
        d = EngineDatapath.build(cfg, tag_bits=self._tag_bits, ctl=ctl, rng=rng, bank=bank, fit=fit,
                                 create=create)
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
            m.d.sync += [d.issued.eq(0), d.collected.eq(0), d.gen.eq(0), d.step.eq(FIRST_STEP), cycles.eq(1),
                         draws.eq(0), d.seeded.eq(self.seeded & int(cfg.seed_prev_line and not paper))]

        if paper:
            best_idx = PaperGA(cfg).elaborate_into(m, d)
        else:
            best_idx = Const(0)  # the segment GA's result is already in best
            SegmentGA(cfg).elaborate_into(m, d)

        # ---- OUT: the best citizen's dense disparity, lanes pixels per beat ------------------
        beats, per_seg = cfg.width // lanes, msp // lanes
        beat = Signal(range(beats))
        seg_i = Signal(range(n))
        sub = Signal(range(max(per_seg, 2)))
        g0, g1 = Signal(signed(cfg.gene_bits)), Signal(signed(cfg.gene_bits))
        nxt = [d.best[k + 1] for k in range(n - 1)] + [d.best[n - 1]]  # d_n holds d_(n-1)
        # timing (issue 15): g0 and g1 are registers, loaded with the gene pair of the segment
        # seg_i is about to hold (seg_nx), so the gene select and the multiply behind it are
        # separate cycles without a cycle more. In LOAD the pair is the first segment's, from best,
        # which the paper GA loads from the gene bank in ADDRESS (below), so that the bank's block
        # RAM ends at best's register and never feeds the gene select.
        seg_nx = Signal.like(seg_i)
        m.d.comb += seg_nx.eq(seg_i)
        rev = self._camera_order
        first_seg, first_sub = (n - 1, per_seg - 1) if rev else (0, 0)
        with m.If(st.OUT & (d.step == OutStep.LOAD)):
            m.d.sync += [g0.eq(d.best[first_seg]), g1.eq(d.best[min(first_seg + 1, n - 1)])]
        with m.Else():
            m.d.sync += [g0.eq(Array(d.best[k] for k in range(n))[seg_nx]), g1.eq(Array(nxt)[seg_nx])]
        # two stages: the gene pair of the beat, then N = d_i * m + (d_(i+1) - d_i) * r per lane
        base = Signal(signed(cfg.disparity_bits))
        delta = Signal(signed(cfg.gene_bits + 1))
        sub_q = Signal.like(sub)
        m.d.sync += [base.eq(times_const(g0, msp)), delta.eq(g1 - g0), sub_q.eq(sub)]
        disp = Signal(disparity_layout(cfg))
        for r in range(lanes):
            # a lane's offset is a constant when a beat is one segment: shifts and adds, no DSP48
            prod = delta * (sub_q * lanes + r) if per_seg > 1 else times_const(delta, r)
            m.d.sync += disp[lanes - 1 - r if rev else r].eq(base + prod)
        step_seg = -1 if rev else 1
        emitting = Signal()
        m.d.sync += [emitting.eq(st.OUT & (d.step == OutStep.EMIT)), self.disp.valid.eq(emitting)]
        m.d.comb += [self.disp.payload.eq(disp), self.done.eq(st.OUT & (d.step == OutStep.DONE)),
                     cond.emitted.eq(st.OUT & (d.step == OutStep.DONE))]
        with m.If(st.OUT):
            with m.If(d.step == OutStep.ADDRESS):
                m.d.comb += d.rd_addr.eq(best_idx)
                if paper:  # r_data holds the best citizen (addressed in CHECK, then here)
                    m.d.sync += d.best.eq(bank.r_data)
                if self._out_hold:  # issue 17: wait for the Top's turn on the shared output
                    m.d.comb += self.out_request.eq(1)
                    with m.If(~self.out_hold):
                        m.d.sync += d.step.eq(OutStep.LOAD)
                else:
                    m.d.sync += d.step.eq(OutStep.LOAD)
            with m.Elif(d.step == OutStep.LOAD):
                m.d.sync += [d.step.eq(OutStep.EMIT), beat.eq(0), seg_i.eq(first_seg), sub.eq(first_sub)]
            with m.Elif(d.step == OutStep.EMIT):
                m.d.sync += beat.eq(beat + 1)
                if per_seg > 1:
                    wrap = sub == (0 if rev else per_seg - 1)
                    m.d.sync += sub.eq(Mux(wrap, first_sub, sub + step_seg))
                    with m.If(wrap):
                        m.d.comb += seg_nx.eq(seg_i + step_seg)
                else:
                    m.d.comb += seg_nx.eq(seg_i + step_seg)
                m.d.sync += seg_i.eq(seg_nx)
                with m.If(beat == beats - 1):
                    m.d.sync += d.step.eq(OutStep.DRAIN)
            with m.Elif(d.step == OutStep.DRAIN):  # the last beat is in the second stage
                m.d.sync += d.step.eq(OutStep.DONE)
            with m.Else():  # OutStep.DONE: the last beat is on disp
                m.d.sync += d.step.eq(FIRST_STEP)
        return m
