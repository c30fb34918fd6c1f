"""Fitness (rtl/fitness.py) against golden.fitness.evaluate, on Verilator and Icarus.

The DUT is :class:`FitnessHarness`: the Fitness module with plain Amaranth memories behind its Left
(``lanes`` read ports) and Right (one word-wide read port) signatures, and a load port writing
``lanes`` pixels of both lines per cycle. :class:`FitnessTB` loads lines between bursts; its driver
offers citizens (back to back, or with idle cycles from an idle generator), its input monitor checks
``ready`` and turns each accepted citizen into expectations, and its checker compares in order every
segment beat and every total with the golden model, including the cycle it arrives in: segment i of
a citizen accepted in cycle t in cycle t + (i + 1) * P - 1 + depth, its total in t + II - 1 + depth,
and ``ready`` low for exactly II - 1 cycles after an acceptance.
"""

from __future__ import annotations

import dataclasses
import re
from collections import deque

import numpy as np
import pytest
from amaranth.hdl import Module, unsigned
from amaranth.lib import data, memory, stream, wiring
from amaranth.lib.wiring import In, Out

from common import SIMULATORS, BlockTB, build_dir, env_json, pack, random_gaps, run_block, unpack
from golden.config import Config, preset
from golden.fitness import evaluate
from rtl.common import citizen_layout, read_register, strobe
from rtl.fitness import Fitness, min_depth, segment_layout, tagged_citizen_layout, total_layout

# ---- the harness ----------------------------------------------------------------------------


def load_layout(cfg: Config, lanes: int) -> data.StructLayout:
    """One load beat: word ``addr`` (pixels addr*lanes ..) of both lines (line-memory words of
    ``cfg.word_bits``: with ``match="census_ssd"`` a pixel and its census code)."""
    return data.StructLayout({
        "addr": unsigned(max(1, (cfg.width // lanes - 1).bit_length())),
        "left": data.ArrayLayout(unsigned(cfg.word_bits), lanes),
        "right": data.ArrayLayout(unsigned(cfg.word_bits), lanes),
    })


def word_max(cfg: Config) -> int:
    """The largest line-memory word (every bit set: with census_ssd the largest pixel and the code
    that differs from zero in every bit)."""
    return (1 << cfg.word_bits) - 1


class FitnessHarness(wiring.Component):
    """Fitness with its two line memories (synchronous reads with a register on the read data, like
    :mod:`rtl.line_memory`: ``LINE_READ_LATENCY`` cycles) and a load port."""

    def __init__(self, cfg: Config, *, lanes: int, depth: int, tag_bits: int):
        self.fitness = Fitness(cfg, lanes=lanes, depth=depth, tag_bits=tag_bits)
        self._cfg, self._lanes = cfg, lanes
        super().__init__({
            "i": In(stream.Signature(tagged_citizen_layout(cfg, tag_bits))),
            "threshold": In(unsigned(cfg.cost_bits)),
            "seg": Out(strobe(segment_layout(cfg, tag_bits))),
            "total": Out(strobe(total_layout(cfg, tag_bits))),
            "load": In(strobe(load_layout(cfg, lanes))),
            **({"prior": In(citizen_layout(cfg)), "couple": In(1)} if cfg.couple_weight else {}),
        })

    def elaborate(self, platform):
        m = Module()
        cfg, lanes = self._cfg, self._lanes
        m.submodules.fitness = fit = self.fitness
        wiring.connect(m, wiring.flipped(self.i), fit.i)
        wiring.connect(m, fit.seg, wiring.flipped(self.seg))
        wiring.connect(m, fit.total, wiring.flipped(self.total))
        m.d.comb += fit.threshold.eq(self.threshold)
        if cfg.couple_weight:
            m.d.comb += [fit.prior.eq(self.prior), fit.couple.eq(self.couple)]

        m.submodules.left = left = memory.Memory(shape=unsigned(cfg.word_bits), depth=cfg.width, init=[])
        for k in range(lanes):
            wp = left.write_port()
            m.d.comb += [wp.addr.eq(self.load.payload.addr * lanes + k),
                         wp.data.eq(self.load.payload.left[k]), wp.en.eq(self.load.valid)]
        for k in range(lanes):
            rp = left.read_port()
            m.d.comb += [rp.addr.eq(fit.left.addr[k]),
                         fit.left.data[k].eq(read_register(m, rp.data, f"left{k}_data"))]

        m.submodules.right = right = memory.Memory(shape=data.ArrayLayout(unsigned(cfg.word_bits), lanes),
                                                   depth=cfg.width // lanes, init=[])
        wp = right.write_port()
        m.d.comb += [wp.addr.eq(self.load.payload.addr), wp.data.eq(self.load.payload.right),
                     wp.en.eq(self.load.valid)]
        rp = right.read_port()
        m.d.comb += [rp.addr.eq(fit.right.addr), fit.right.data.eq(read_register(m, rp.data, "right_data"))]
        return m


# ---- cocotb side ----------------------------------------------------------------------------
try:
    import cocotb
    from cocotb.triggers import ReadOnly, RisingEdge
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


class FitnessTB(BlockTB):
    """The Fitness harness's testbench: clock, reset, the line loader, the citizen source (driver
    :meth:`drive`, idle cycles from :attr:`idle`), the input monitor :meth:`monitor_input` (checks
    ``ready`` and turns every accepted citizen into expected segment beats and a total, with the cycle
    each must arrive in) and the in-order checker :meth:`check_outputs` of both outputs.

    The monitor and the checker run from :meth:`start` to the end of the test, loads and resets
    included: an output nobody expects fails at once. A reset drops what is in flight. Measured
    and public: :attr:`intervals`, :attr:`latencies`, :attr:`seg_offsets`, :attr:`goods`.
    """

    def __init__(self, dut):
        super().__init__(dut)
        cfg = self.cfg
        self.lanes = env_json("FITNESS_LANES")
        self.depth = env_json("FITNESS_DEPTH")
        self.tag_bits = env_json("FITNESS_TAG_BITS")
        self.ii = cfg.width // self.lanes
        self.per_seg = cfg.spacing // self.lanes
        self.cit_layout = tagged_citizen_layout(cfg, self.tag_bits)
        self.seg_layout = segment_layout(cfg, self.tag_bits)
        self.tot_layout = total_layout(cfg, self.tag_bits)
        self.load_layout = load_layout(cfg, self.lanes)
        self.tag_mask = (1 << self.tag_bits) - 1
        self.cycle = 0            # cycles since start(), counted by the input monitor
        self.accepted = 0         # citizens accepted so far (a driven tag is this count mod 2**tag_bits)
        self.first_of_call = 0    # number of the first citizen of the current run()
        self.corrupt = None       # (citizen number in the run, segment) expected one too high
        self.expected_segments = deque()
        self.expected_totals = deque()
        self.latencies = []    # measured: total cycle - (accept cycle + II - 1)
        self.seg_offsets = []  # measured: beat cycle - (accept cycle + (i + 1) * P - 1)
        self.intervals = []    # cycles between acceptances of citizens offered back to back
        self.goods = []
        self.il = self.ir = None
        self.prior, self.couple = np.zeros(cfg.n_genes, int), False  # the coupling (couple_weight)

    async def start(self):
        d = self.dut
        d.i__valid.value = 0
        d.load__valid.value = 0
        d.threshold.value = 0
        d.i__payload.value = 0
        d.load__payload.value = 0
        await self.reset()
        await RisingEdge(d.clk)
        cocotb.start_soon(self.monitor_input())
        cocotb.start_soon(self.check_outputs())

    def set_coupling(self, prior=None, couple=None):
        """With ``couple_weight``: the prior genes (default random in the limit) and whether to
        couple (default random), held until the next call."""
        cfg = self.cfg
        if not cfg.couple_weight:
            return
        self.prior = (self.rng.integers(cfg.disp_min, cfg.disp_max + 1, cfg.n_genes) if prior is None
                      else np.asarray(prior, int))
        self.couple = bool(self.rng.integers(0, 4)) if couple is None else bool(couple)
        self.dut.prior.value = citizen_layout(cfg).const([int(v) for v in self.prior]).as_bits()
        self.dut.couple.value = int(self.couple)

    async def load(self, il, ir):
        """Write both lines, ``lanes`` pixels a cycle, through the harness load port, and set a new
        random coupling (:meth:`set_coupling`)."""
        self.set_coupling()
        il, ir = np.asarray(il, int), np.asarray(ir, int)
        assert il.shape == ir.shape == (self.cfg.width,)
        d, lanes = self.dut, self.lanes
        for a in range(self.ii):
            d.load__valid.value = 1
            d.load__payload.value = pack(self.load_layout, addr=a,
                                         left=[int(v) for v in il[a * lanes:(a + 1) * lanes]],
                                         right=[int(v) for v in ir[a * lanes:(a + 1) * lanes]])
            await RisingEdge(d.clk)
        d.load__valid.value = 0
        self.il, self.ir = il, ir

    async def load_random(self):
        """Load a random pair of lines (full word range)."""
        top = word_max(self.cfg)
        await self.load(self.rng.integers(0, top + 1, self.cfg.width),
                        self.rng.integers(0, top + 1, self.cfg.width))

    def expected(self, genes, coupled=None):
        """Golden segment costs of ``genes`` on the loaded lines, with the coupling set (or not)."""
        coupled = self.couple if coupled is None else coupled
        return evaluate(self.il[None], self.ir[None], np.asarray(genes, np.int16)[None, None], self.cfg,
                        self.prior[None], [coupled])[0, 0].astype(int)

    # -- source: the driver -------------------------------------------------------------------
    def _drive_idle(self):
        """An idle cycle: valid low under a random payload and threshold, which must be ignored."""
        cfg, d = self.cfg, self.dut
        d.i__valid.value = 0
        d.i__payload.value = pack(self.cit_layout, genes=[int(v) for v in self.rng.integers(
            cfg.disp_min, cfg.disp_max + 1, cfg.n_genes)], tag=int(self.rng.integers(0, self.tag_mask + 1)))
        d.threshold.value = int(self.rng.integers(0, 1 << cfg.cost_bits))

    async def drive(self, citizens):
        """Offer each (genes, threshold) after :attr:`idle`'s count of idle cycles, hold it until
        accepted. Returns the number of idle cycles inserted."""
        d = self.dut
        idle_total = 0
        for genes, thr in citizens:
            gap = next(self.idle)
            idle_total += gap
            for _ in range(gap):
                self._drive_idle()
                await RisingEdge(d.clk)
            d.i__valid.value = 1
            d.i__payload.value = pack(self.cit_layout, genes=[int(g) for g in genes],
                                      tag=self.accepted & self.tag_mask)
            d.threshold.value = int(thr)
            while True:
                await ReadOnly()
                taken = int(d.i__ready.value)
                await RisingEdge(d.clk)
                if taken:
                    break
        self._drive_idle()
        return idle_total

    # -- the input monitor: ready, and what each accepted citizen must give --------------------
    async def monitor_input(self):
        d, ii, per_seg, depth = self.dut, self.ii, self.per_seg, self.depth
        last_accept = offered_at = None
        while True:
            await ReadOnly()
            t = self.cycle
            if int(d.rst.value):  # a reset drops what is in flight
                last_accept = offered_at = None
                self.expected_segments.clear()
                self.expected_totals.clear()
                await RisingEdge(d.clk)
                self.cycle += 1
                continue
            ready, valid = int(d.i__ready.value), int(d.i__valid.value)
            want_ready = last_accept is None or t >= last_accept + ii
            assert ready == want_ready, (f"cycle {t}: ready is {ready}, expected {int(want_ready)} "
                                         f"(last acceptance in cycle {last_accept}, II {ii})")
            if valid and offered_at is None:
                offered_at = t
            if valid and ready:
                cit = data.Const(self.cit_layout, int(d.i__payload.value))
                genes = np.array([cit.genes[k] for k in range(self.cfg.n_genes)])
                thr, tag = int(d.threshold.value), int(cit.tag)
                n = self.accepted
                segs = self.expected(genes)
                total = int(segs.sum())
                beats = [dict(citizen=n, tag=tag, index=i, cost=int(c), accept=t,
                              cycle=t + (i + 1) * per_seg - 1 + depth, genes=genes)
                         for i, c in enumerate(segs)]
                if self.corrupt is not None and n - self.first_of_call == self.corrupt[0]:
                    beats[self.corrupt[1]]["cost"] += 1
                self.expected_segments.extend(beats)
                self.expected_totals.append(dict(citizen=n, tag=tag, cost=total, good=int(total <= thr),
                                                 accept=t, cycle=t + ii - 1 + depth, genes=genes, thr=thr))
                if last_accept is not None and offered_at <= last_accept + 1:
                    self.intervals.append(t - last_accept)
                last_accept, offered_at = t, None
                self.accepted += 1
            await RisingEdge(d.clk)
            self.cycle += 1  # the cycle count, read by everyone in the ReadOnly phase

    # -- the in-order checker of both outputs -------------------------------------------------
    async def check_outputs(self):
        d, ii, per_seg, depth = self.dut, self.ii, self.per_seg, self.depth
        exp_seg, exp_tot = self.expected_segments, self.expected_totals
        while True:
            await ReadOnly()
            t = self.cycle
            if int(d.rst.value):  # the monitor drops what was in flight; reset_in_flight checks the rest
                await RisingEdge(d.clk)
                continue
            if int(d.seg__valid.value):
                got = unpack(self.seg_layout, int(d.seg__payload.value))
                assert exp_seg, f"cycle {t}: segment beat {got} when none was expected"
                e = exp_seg.popleft()
                self.seg_offsets.append(t - (e["accept"] + (e["index"] + 1) * per_seg - 1))
                where = f"citizen {e['citizen']} segment {e['index']} (genes {list(map(int, e['genes']))})"
                assert t == e["cycle"], (f"{where}: beat in cycle {t}, expected in {e['cycle']} "
                                         f"(offset {self.seg_offsets[-1]}, configured {depth})")
                for f in ("tag", "index", "cost"):
                    assert got[f] == e[f], f"{where}: {f} is {got[f]}, expected {e[f]}"
            elif exp_seg:
                e = exp_seg[0]
                assert t < e["cycle"], (f"citizen {e['citizen']} segment {e['index']}: "
                                        f"no beat in cycle {e['cycle']}")
            if int(d.total__valid.value):
                got = unpack(self.tot_layout, int(d.total__payload.value))
                assert exp_tot, f"cycle {t}: total {got} when none was expected"
                e = exp_tot.popleft()
                self.latencies.append(t - (e["accept"] + ii - 1))
                where = f"citizen {e['citizen']} (threshold {e['thr']}, genes {list(map(int, e['genes']))})"
                assert t == e["cycle"], (f"{where}: total in cycle {t}, expected in {e['cycle']} "
                                         f"(latency {self.latencies[-1]}, configured {depth})")
                for f in ("tag", "cost", "good"):
                    assert got[f] == e[f], f"{where}: {f} is {got[f]}, expected {e[f]}"
                self.goods.append(e["good"])
            elif exp_tot:
                e = exp_tot[0]
                assert t < e["cycle"], f"citizen {e['citizen']}: no total in cycle {e['cycle']}"
            await RisingEdge(d.clk)

    async def run(self, citizens, corrupt=None):
        """Drive ``citizens`` (pairs of genes and threshold) and wait until every result has been
        checked. ``corrupt``: (citizen number in this call, segment) whose expected cost is made
        wrong by one."""
        citizens = list(citizens)
        start = self.cycle
        self.first_of_call, self.corrupt = self.accepted, corrupt
        idle_cycles = await self.drive(citizens)
        # each citizen waits at most II cycles for ready after its idle cycles; then the pipeline drains
        bound = start + idle_cycles + len(citizens) * (self.ii + 2) + self.depth + self.ii + 16
        while self.expected_segments or self.expected_totals:
            assert self.cycle <= bound, (f"cycle {self.cycle}: gave up waiting "
                                         f"({len(self.expected_segments)} segment beats and "
                                         f"{len(self.expected_totals)} totals missing)")
            await RisingEdge(self.dut.clk)
        await ReadOnly()
        await RisingEdge(self.dut.clk)
        self.corrupt = None


# ---- stimulus -------------------------------------------------------------------------------
def _random_genes(rng, cfg, k=1):
    return rng.integers(cfg.disp_min, cfg.disp_max + 1, (k, cfg.n_genes))


def _thresholds(rng, tb, genes_list):
    """Around the golden cost (equal: good; one less: bad), the configured one, and the extremes."""
    out = []
    for g in genes_list:
        cost = int(tb.expected(g).sum())
        kind = rng.integers(0, 6)
        thr = [cost, max(cost - 1, 0), cost + 1, tb.cfg.good_threshold, 0, (1 << tb.cfg.cost_bits) - 1][kind]
        out.append((np.asarray(g), min(thr, (1 << tb.cfg.cost_bits) - 1)))
    return out


def _directed_genes(cfg):
    """Constant fields at the limits, ramps, alternating extremes, one-to-many and descents."""
    n, lo, hi, m = cfg.n_genes, cfg.disp_min, cfg.disp_max, cfg.spacing
    idx = np.arange(n)
    fields = [
        np.full(n, lo), np.full(n, hi),                            # the limits; hi pushes Y past W-1
        np.where(idx % 2 == 0, hi, lo), np.where(idx % 2 == 0, lo, hi),  # non-monotone: |D| = R
        np.clip(lo + idx, lo, hi), np.clip(hi - idx, lo, hi),      # monotone ramps
        np.clip(hi - m * idx, lo, hi),                             # D = -m: pixels map to one position
        np.clip(hi - (m + 1) * idx, lo, hi), np.clip(hi - (m - 1) * idx, lo, hi),
        np.clip(hi - 2 * m * idx, lo, hi),                         # D = -2m: every pair out of order
        np.concatenate([np.full(n // 2, lo), np.full(n - n // 2, hi)]),
        np.concatenate([np.full(n // 2, hi), np.full(n - n // 2, lo)]),
    ]
    return [np.asarray(f, int) for f in fields]


def _worst_genes(cfg):
    """Genes that make every pixel pair violate with the larger penalty weight, if the limit allows."""
    n, m = cfg.n_genes, cfg.spacing
    step = m if cfg.w3 >= cfg.w2 else 2 * m  # D = -m: duplicates; D = -2m: out of order
    genes = cfg.disp_max - step * np.arange(n)
    return genes if genes.min() >= cfg.disp_min else None


if cocotb:

    @cocotb.test(timeout_time=2, timeout_unit="ms")
    async def check_random_lines(dut):
        """Random lines, random citizens back to back; II and latency measured."""
        tb = FitnessTB(dut)
        await tb.start()
        for _ in range(env_json("FITNESS_RANDOM_LINES", 2)):
            await tb.load_random()
            genes = _random_genes(tb.rng, tb.cfg, env_json("FITNESS_CITIZENS", 6))
            await tb.run(_thresholds(tb.rng, tb, genes))
        assert tb.intervals and set(tb.intervals) == {tb.ii}, f"II measured {sorted(set(tb.intervals))}"
        assert set(tb.latencies) == {tb.depth}, f"latency measured {sorted(set(tb.latencies))}"
        assert set(tb.seg_offsets) == {tb.depth}, f"segment offsets measured {sorted(set(tb.seg_offsets))}"
        dut._log.info(f"measured II {tb.ii} over {len(tb.intervals)} back-to-back pairs, latency "
                      f"{tb.depth} over {len(tb.latencies)} citizens, segment offset {tb.depth}")

    @cocotb.test(timeout_time=2, timeout_unit="ms")
    async def check_motorcycle(dut):
        """Real scan lines of the motorcycle pair: the exact optimum, perturbed optima, random citizens."""
        from accuracy.io import demo_pair
        from golden.dp import solve
        from golden.frame import matcher_lines

        tb = FitnessTB(dut)
        await tb.start()
        cfg = tb.cfg
        left, right, _, _ = demo_pair(cfg)
        il_all, ir_all = matcher_lines(left, right, cfg)
        for row in env_json("FITNESS_ROWS", [0.3, 0.6]):
            y = int(row * (cfg.height - 1))
            il, ir = il_all[y].astype(int), ir_all[y].astype(int)
            await tb.load(il, ir)
            opt, opt_cost = solve(il, ir, cfg)
            assert int(tb.expected(opt, coupled=False).sum()) == opt_cost, \
                "golden: DP optimum disagrees with evaluate"
            genes = [opt]
            for _ in range(3):
                g = opt.astype(int) + tb.rng.integers(-2, 3, cfg.n_genes) * (tb.rng.random(cfg.n_genes) < 0.3)
                genes.append(np.clip(g, cfg.disp_min, cfg.disp_max))
            genes += list(_random_genes(tb.rng, cfg, 2))
            cits = [(opt, opt_cost), (opt, opt_cost - 1)] + _thresholds(tb.rng, tb, genes)
            await tb.run(cits)
        assert 0 in tb.goods and 1 in tb.goods, "both good and bad citizens must occur"

    @cocotb.test(timeout_time=2, timeout_unit="ms")
    async def check_extremes(dut):
        """Limits of the disparity range, positions past both line ends, ordering and uniqueness
        fields, on random lines and on lines that differ by the maximum at every pixel."""
        tb = FitnessTB(dut)
        await tb.start()
        cfg = tb.cfg
        top = word_max(cfg)
        fields = _directed_genes(cfg)
        lines = [(np.full(cfg.width, top), np.zeros(cfg.width, int)),
                 (tb.rng.integers(0, top + 1, cfg.width), tb.rng.integers(0, top + 1, cfg.width)),
                 (np.arange(cfg.width) % (top + 1), np.zeros(cfg.width, int) + top // 2)]
        for il, ir in lines:
            await tb.load(il, ir)
            await tb.run(_thresholds(tb.rng, tb, fields))

    @cocotb.test(timeout_time=2, timeout_unit="ms")
    async def check_worst_case(dut):
        """I_l all maximum, I_r all zero and every pair violating: the widths must hold the exact cost."""
        tb = FitnessTB(dut)
        await tb.start()
        cfg = tb.cfg
        genes = _worst_genes(cfg)
        if genes is None:
            genes = np.where(np.arange(cfg.n_genes) % 2 == 0, cfg.disp_max, cfg.disp_min)
        il, ir = np.full(cfg.width, word_max(cfg)), np.zeros(cfg.width, int)
        await tb.load(il, ir)
        mid = (cfg.disp_min + cfg.disp_max) // 2  # the farthest prior: the largest coupling
        tb.set_coupling(np.where(genes > mid, cfg.disp_min, cfg.disp_max), couple=True)
        segs = tb.expected(genes)
        total = int(segs.sum())
        assert total >= 1 << (cfg.cost_bits - 1), f"worst case {total} leaves bit {cfg.cost_bits - 1} unused"
        assert int(segs.max()) >= 1 << (cfg.segment_cost_bits - 1), "segment top bit unused"
        dut._log.info(f"worst case: total {total} (cost_bits {cfg.cost_bits}, max {cfg.max_cost}), "
                      f"largest segment {int(segs.max())} (max {cfg.max_segment_cost})")
        await tb.run([(genes, total), (genes, total - 1), (genes, (1 << cfg.cost_bits) - 1)] * 2)

    @cocotb.test(timeout_time=2, timeout_unit="ms")
    async def check_idle_cycles(dut):
        """Idle cycles (up to 2 II) before half of the citizens, so the pipeline also drains."""
        tb = FitnessTB(dut)
        await tb.start()
        await tb.load_random()
        genes = _random_genes(tb.rng, tb.cfg, env_json("FITNESS_CITIZENS", 6) * 2)
        tb.set_idle_generator(random_gaps(tb.rng, 0.5, 2 * tb.ii))
        await tb.run(_thresholds(tb.rng, tb, genes))
        assert set(tb.latencies) == {tb.depth}

    @cocotb.test(timeout_time=2, timeout_unit="ms")
    async def check_reset_in_flight(dut):
        """Reset with citizens in the pipeline: nothing of them comes out, the next ones are exact."""
        tb = FitnessTB(dut)
        await tb.start()
        d, cfg = tb.dut, tb.cfg
        await tb.load_random()
        d.i__payload.value = pack(tb.cit_layout, genes=[int(v) for v in _random_genes(tb.rng, cfg)[0]], tag=1)
        d.i__valid.value = 1
        for _ in range(tb.ii + tb.depth // 2):  # one citizen accepted, the next one half walked
            await RisingEdge(d.clk)
        d.i__valid.value = 0
        await tb.reset()
        for j in range(tb.ii + tb.depth + 2):
            await ReadOnly()
            assert int(d.i__ready.value), f"cycle {j} after reset: not ready"
            assert not (int(d.seg__valid.value) or int(d.total__valid.value)), f"output {j} after reset"
            await RisingEdge(d.clk)
        await tb.run(_thresholds(tb.rng, tb, _random_genes(tb.rng, cfg, 3)))

    @cocotb.test(timeout_time=2, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one segment cost off by one) must fail the check."""
        tb = FitnessTB(dut)
        await tb.start()
        await tb.load_random()
        await tb.run(_thresholds(tb.rng, tb, _random_genes(tb.rng, tb.cfg, 3)),
                     corrupt=(1, tb.cfg.n_genes // 2))


# ---- pytest side ----------------------------------------------------------------------------
#: name: (Config overrides, lanes, depth or None for cfg.fitness_depth or "min", extra knobs)
CASES = {
    "paper": (dict(), 20, None, {}),
    "lanes5": (dict(width=160, lanes=5), 5, None, {}),
    "spacing2": (dict(width=64, spacing=2, lanes=2), 2, 13, {}),
    "spacing1": (dict(width=32, spacing=1, lanes=1, w2=300, w3=200), 1, "min", {}),
    "sad": (dict(match="sad", w1=3, w2=40, w3=25, disp_min=-8, disp_max=23, spacing=10, width=200, lanes=10),
            10, None, {}),
    # census codes and the coupling to a prior citizen (the segment preset's cost), weight 3 capped
    # at 20, over -4..27, two blocks a segment
    "census-couple": (dict(algorithm="segment", match="census", w2=4, w3=5, couple_weight=3, couple_cap=20,
                           disp_min=-4, disp_max=27, spacing=10, width=200, lanes=5), 5, None, {}),
    # census Hamming distance at a weight that is no power of two plus the squared difference clipped
    # at 20, each word a pixel and its code (the segment preset's cost at other weights), with the
    # coupling, over -4..27, two blocks a segment
    "census_ssd-couple": (dict(algorithm="segment", match="census_ssd", census_weight=48, ssd_clip=20, w2=256,
                               w3=200, couple_weight=3, couple_cap=20, disp_min=-4, disp_max=27, spacing=10,
                               width=200, lanes=5), 5, None, {}),
}


def _case(name):
    over, lanes, depth, knobs = CASES[name]
    cfg = dataclasses.replace(Config(), **over)
    if depth == "min":
        depth = min_depth(cfg, lanes)
    return cfg, lanes, cfg.fitness_depth if depth is None else depth, knobs


#: Icarus builds in a second and runs every case; a Verilator build takes about 30 s, so the default
#: suite builds it for the paper configuration and the census + clipped SSD one with coupling (the
#: segment preset's cost), the rest in ``make test-all``.
VERILATOR_DEFAULT = ("paper", "census_ssd-couple")


#: Cases only in the slow suite on Icarus too: the census-only cost (the preset's before census_ssd,
#: whose case covers the Hamming distance and the coupling in make test).
ICARUS_SLOW = ("census-couple",)


def _sim_cases():
    for sim in SIMULATORS:
        for case in CASES:
            slow = (sim == "verilator" and case not in VERILATOR_DEFAULT) or case in ICARUS_SLOW
            yield pytest.param(sim, case, id=f"{sim}-{case}", marks=[pytest.mark.slow] if slow else [])


@pytest.mark.parametrize("sim, case", list(_sim_cases()))
def test_fitness(sim, case, request):
    cfg, lanes, depth, knobs = _case(case)
    dut = FitnessHarness(cfg, lanes=lanes, depth=depth, tag_bits=4)
    run_block(sim, request, dut, "fitness_harness", "test_fitness", cfg,
              FITNESS_LANES=lanes, FITNESS_DEPTH=depth, FITNESS_TAG_BITS=4, **knobs)


def test_minimum_depth():
    """The paper configuration needs 11 cycles at 20 lanes; fewer are refused, more are padded."""
    cfg = Config()
    assert [min_depth(cfg, k) for k in (20, 10, 5, 4, 2, 1)] == [11, 11, 10, 10, 10, 9]
    assert Fitness(cfg).depth == 11 and Fitness(cfg).stages["pad"] == 0
    assert Fitness(cfg, depth=12).stages["pad"] == 1
    with pytest.raises(ValueError, match="^depth 10 is too short"):
        Fitness(cfg, depth=10)
    sad = dataclasses.replace(cfg, match="sad", w1=3)
    assert min_depth(sad, 20) == 12  # no square stage, one w1 x E stage, the tree's 5 levels in 3
    census = preset("segment", match="census")
    assert min_depth(census, 20) == 10 and Fitness(census).stages["pad"] == 1  # no square stage
    segment = preset("segment")  # census_ssd: the paper's stages, its weighted Hamming in the square
    assert segment.match == "census_ssd" and min_depth(segment, 20) == 11
    assert Fitness(segment).stages["pad"] == 0


_LANES = "lanes must be a divisor of the spacing 20 (20, 10, 5, 4, 2, 1), not "


@pytest.mark.parametrize("kwargs, error, message", [
    (dict(lanes=3), ValueError, _LANES + "3"),
    (dict(lanes=40), ValueError, _LANES + "40"),
    (dict(lanes=True), ValueError, _LANES + "True"),
    (dict(lanes="20"), ValueError, _LANES + "'20'"),
    (dict(depth=0), ValueError, "depth must be a positive integer, not 0"),
    (dict(depth=8), ValueError, "depth 8 is too short for 20 lanes: this configuration needs at least 11 "
                                "pipeline cycles"),
    (dict(lanes=1, depth=6), ValueError, "depth 6 is too short for 1 lanes: this configuration needs at "
                                         "least 9 pipeline cycles"),
    (dict(tag_bits=0), ValueError, "tag_bits must be a positive integer, not 0"),
], ids=["lanes3", "lanes40", "lanes_bool", "lanes_str", "depth0", "depth_short", "depth_short_lanes1",
        "tag0"])
def test_parameters_refused(kwargs, error, message):
    with pytest.raises(error, match=f"^{re.escape(message)}$"):
        Fitness(Config(), **kwargs)


def test_config_type_refused():
    with pytest.raises(TypeError, match=r"^cfg must be a golden.config.Config, not \{\}$"):
        Fitness({})


def test_ports():
    """The port names and widths of the generated Verilog, which other blocks wire to."""
    from sim.hdl import verilog

    cfg = Config()
    text = verilog(Fitness(cfg), "fitness")
    ports = dict((name, int(hi) + 1 if hi else 1) for _, hi, name in
                 re.findall(r"^\s*(input|output)\s+(?:\[(\d+):0\]\s+)?(\w+);", text, re.M))
    assert ports == {
        "clk": 1, "rst": 1,
        "i__valid": 1, "i__ready": 1, "i__payload": cfg.n_genes * cfg.gene_bits + 4,
        "threshold": cfg.cost_bits,
        "left__addr": 20 * cfg.x_bits, "left__data": 20 * cfg.pixel_bits,
        "right__addr": 5, "right__data": 20 * cfg.pixel_bits,
        "seg__valid": 1, "seg__payload": 4 + 5 + cfg.segment_cost_bits,
        "total__valid": 1, "total__payload": 4 + cfg.cost_bits + 1,
    }


@pytest.mark.parametrize("lanes", [20, 5, 1])
def test_lint(lanes, request):
    """verilator --lint-only -Wall with the project's waivers."""
    from sim.hdl import lint, write_verilog

    path = write_verilog(Fitness(Config(), lanes=lanes), "fitness", build_dir(request))
    res = lint(path, "fitness")
    assert res.returncode == 0, res.stdout + res.stderr

