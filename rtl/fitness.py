"""The fitness module: the integer cost of equation (7) as a pipeline (section 3.3, figure 7).

Golden model: :func:`golden.fitness.evaluate` (segment costs) and :func:`golden.fitness.total`.
Architecture, timing and resources: ``docs/fitness.md``.
"""

from __future__ import annotations

import numpy as np
from amaranth.hdl import Array, Cat, Const, Module, Mux, Signal, signed, unsigned
from amaranth.lib import data, memory, stream, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config
from golden.spline import round_table

from .common import LINE_READ_LATENCY, citizen_layout, lane_read, strobe, word_read

__all__ = ["tagged_citizen_layout", "segment_layout", "total_layout", "supported_lanes", "min_depth",
           "lane_tables", "Fitness"]

#: Adder-tree levels between two pipeline registers (two carry chains in series per stage).
TREE_LEVELS_PER_STAGE = 2


def tagged_citizen_layout(cfg: Config, tag_bits: int) -> data.StructLayout:
    """One citizen as the gene bank delivers it: all genes at once, and a tag naming it."""
    return data.StructLayout({"genes": citizen_layout(cfg), "tag": unsigned(tag_bits)})


def segment_layout(cfg: Config, tag_bits: int) -> data.StructLayout:
    """One segment's cost S_i: the citizen's tag, the segment number i and the cost."""
    return data.StructLayout({
        "tag": unsigned(tag_bits),
        "index": unsigned(max(1, (cfg.n_genes - 1).bit_length())),
        "cost": unsigned(cfg.segment_cost_bits),
    })


def total_layout(cfg: Config, tag_bits: int) -> data.StructLayout:
    """A citizen's total cost and its good/bad decision (``good`` = cost <= threshold)."""
    return data.StructLayout({"tag": unsigned(tag_bits), "cost": unsigned(cfg.cost_bits), "good": 1})


def supported_lanes(cfg: Config) -> tuple[int, ...]:
    """Lane counts the module can be built with: the divisors of the spacing, largest first."""
    return tuple(k for k in range(cfg.spacing, 0, -1) if cfg.spacing % k == 0)


def _is_power_of_two(v: int) -> bool:
    return v > 0 and v & (v - 1) == 0


def _tree_levels(cfg: Config, lanes: int) -> tuple[int, int]:
    """Adder levels of the block's sum: ``(in the tree stages, in the accumulate stage)``.

    Timing (issue 15): when the penalty is folded into the tree (``w1`` a power of two, no scale
    stage) and the tree has an odd number of levels, its last level (two operands) is added in the
    accumulate stage in front of the accumulators, which then has two carry chains in series like
    every tree stage; this saves the tree stage that would hold that one level (at 20 lanes: 21
    operands, 5 levels, 2 tree stages instead of 3), the cycle the line memories' read register
    takes."""
    folded = _is_power_of_two(cfg.w1)  # w1 is a shift: the penalty joins the adder tree
    operands = lanes + (1 if folded else 0)
    levels = (operands - 1).bit_length()
    spill = 1 if folded and levels % TREE_LEVELS_PER_STAGE == 1 else 0
    return levels - spill, spill


def _stages(cfg: Config, lanes: int) -> dict:
    """The pipeline stages (name: cycles) the datapath needs, before padding."""
    folded = _is_power_of_two(cfg.w1)  # w1 is a shift: the penalty joins the adder tree
    tree_levels, _ = _tree_levels(cfg, lanes)
    return {
        "issue": 1,      # gene pair (the input on acceptance, else the shift register) into registers
        "table": 1,      # D = d_(i+1) - d_i addresses the lane table ROM (timing, issue 15)
        "table_out": 1,  # the ROM's output into fabric registers (timing, issue 15)
        "address": 1,    # Y = x + d(x), clamped to the line, into the Left address registers
        "memory": LINE_READ_LATENCY,  # the line memories' synchronous read and its output register
                                      # (timing, issue 15; rtl.common.LINE_READ_LATENCY)
        "difference": 1,  # I_l(Y) - I_r(x) (SAD: its absolute value; census: the Hamming distance;
                          # census_ssd: the clipped absolute difference and the Hamming distance)
        "square": 1 if cfg.match in ("ssd", "census_ssd") else 0,  # census_ssd: + weight x Hamming
        "tree": -(-tree_levels // TREE_LEVELS_PER_STAGE),
        "scale": 0 if folded else 1,  # w1 x E + penalty when w1 is not a power of two
        "accumulate": 1,  # (an odd tree's last level, _tree_levels) segment and citizen sums, the
                          # threshold decision
    }


def min_depth(cfg: Config, lanes: int) -> int:
    """The fewest pipeline cycles the datapath can be built in for ``lanes`` lanes."""
    return sum(_stages(cfg, lanes).values())


def lane_tables(cfg: Config, lanes: int):
    """Contents of the lane table ROM, indexed by ``(phase, D mod 2**dbits)``.

    Entry ``t[k]`` = k + q_r(D) with r = phase x lanes + k, so that ``Y = (x0 + d_i) + t[k]`` for
    the pixel x = x0 + k of a block starting at x0; ``pen`` = w2 x O + w3 x U of the block's pixel
    pairs. A block's pairs are (x, x + 1) for its lanes; the right neighbour of the last lane is
    r + 1 = phase x lanes + lanes, which is the next segment's first pixel when it equals m, where
    q_m(D) = D gives d_(i+1) (equation 5). The penalty therefore depends on D and the phase alone.
    Entries for D outside -R..R are unreachable (genes lie in the disparity limit) and hold 0.
    """
    m, big_r = cfg.spacing, cfg.disp_levels - 1
    q = round_table(cfg).astype(np.int64)  # q[r, D + R]
    dbits = big_r.bit_length() + 1
    phases = m // lanes
    t = np.zeros((phases, 1 << dbits, lanes), dtype=np.int64)
    pen = np.zeros((phases, 1 << dbits), dtype=np.int64)
    for p in range(phases):
        r = p * lanes + np.arange(lanes)
        for dv in range(-big_r, big_r + 1):
            col = dv + big_r
            qr = q[r, col]
            nxt = np.append(qr[1:], q[r[-1] + 1, col] if r[-1] + 1 < m else dv)
            step = 1 + nxt - qr  # Y(x + 1) - Y(x)
            key = dv & ((1 << dbits) - 1)
            t[p, key] = np.arange(lanes) + qr
            pen[p, key] = cfg.w2 * int((step < 0).sum()) + cfg.w3 * int((step == 0).sum())
    return dbits, t, pen


def _signed_bits(lo: int, hi: int) -> int:
    return max(lo.bit_length(), hi.bit_length()) + 1


class Fitness(wiring.Component):
    """Equation (7) for one citizen at a time: per-segment costs, the total and good/bad.

    The module walks a citizen's line in ``II = cfg.width // lanes`` blocks of ``lanes`` consecutive
    pixels, one block per cycle, all blocks of a segment in a row (a segment is
    ``P = cfg.spacing // lanes`` blocks). Per block it drives one address per lane into the Left
    line memory (I_l at x + d(x), clamped to the line) and the block number into the Right one
    (I_r at x), both read one cycle later.

    Parameters
    ----------
    cfg : Config
        Geometry, weights, matching term and disparity limit; every width derives from it.
    lanes : int
        Pixels per cycle, a divisor of ``cfg.spacing`` (default ``cfg.lanes``).
    depth : int
        Pipeline cycles (default ``cfg.fitness_depth``, the paper's 11); at least
        :func:`min_depth`, the rest are delay registers before the accumulators.
    tag_bits : int
        Width of the tag that travels with a citizen to its results (default 4).

    Members
    -------
    i : In(stream.Signature(tagged_citizen_layout))
        Citizens. ``ready`` is a register, high whenever no citizen is being walked: a citizen
        accepted in cycle t occupies the input until t + II - 1 and the next one can be accepted in
        t + II, so citizens go back to back with initiation interval II. Any number of idle cycles
        may separate citizens. The genes must lie in the disparity limit (otherwise the costs are
        unspecified, as in the golden model, which refuses such citizens).
    threshold : In(unsigned(cfg.cost_bits))
        Sampled with the citizen, in the cycle it is accepted: ``good = cost <= threshold``.
    left : Out(lane_read(cfg, lanes)), right : Out(word_read(cfg, lanes))
        Read ports into the Left and Right line memories; addresses come straight from registers.
    seg : Out(strobe(segment_layout))
        One beat per segment, in segment order: S_i of the citizen with ``tag`` in cycle
        ``t + (i + 1) * P - 1 + depth``, i.e. ``depth`` cycles after the segment's last block entered.
    total : Out(strobe(total_layout))
        The total cost and ``good`` in cycle ``t + II - 1 + depth`` (together with the last segment).
    prior : In(citizen_layout), couple : In(1)
        Only with ``cfg.couple_weight`` > 0: while ``couple`` is high, segment i's cost includes
        the coupling term ``min(couple_weight * |d_i - prior_i|, couple_cap)`` of its left gene
        (:func:`golden.fitness.coupling`; ``prior`` must lie in the disparity limit). Both are read
        while a citizen's blocks are issued (cycles t .. t + II - 1) and must be held steady while a
        citizen is in the module; the engine holds them for a whole line.

    Latency is ``depth`` cycles from the cycle a citizen's last block enters (t + II - 1) to its
    total; a citizen costs II cycles of the module. Reset is synchronous and drops any citizen in
    flight.

    Raises
    ------
    TypeError, ValueError
        On a parameter of the wrong type or out of range, or a depth below :func:`min_depth`.
    """

    def __init__(self, cfg: Config, *, lanes: int | None = None, depth: int | None = None,
                 tag_bits: int = 4):
        if not isinstance(cfg, Config):
            raise TypeError(f"cfg must be a golden.config.Config, not {cfg!r}")
        lanes = cfg.lanes if lanes is None else lanes
        depth = cfg.fitness_depth if depth is None else depth
        choices = supported_lanes(cfg)
        if not isinstance(lanes, int) or isinstance(lanes, bool) or lanes not in choices:
            raise ValueError(f"lanes must be a divisor of the spacing {cfg.spacing} "
                             f"({', '.join(map(str, choices))}), not {lanes!r}")
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < 1:
            raise ValueError(f"depth must be a positive integer, not {depth!r}")
        need = min_depth(cfg, lanes)
        if depth < need:
            raise ValueError(f"depth {depth} is too short for {lanes} lanes: this configuration "
                             f"needs at least {need} pipeline cycles")
        if not isinstance(tag_bits, int) or isinstance(tag_bits, bool) or tag_bits < 1:
            raise ValueError(f"tag_bits must be a positive integer, not {tag_bits!r}")
        self._cfg, self._lanes, self._depth, self._tag_bits = cfg, lanes, depth, tag_bits
        super().__init__({
            "i": In(stream.Signature(tagged_citizen_layout(cfg, tag_bits))),
            "threshold": In(unsigned(cfg.cost_bits)),
            "left": Out(lane_read(cfg, lanes)),
            "right": Out(word_read(cfg, lanes)),
            "seg": Out(strobe(segment_layout(cfg, tag_bits))),
            "total": Out(strobe(total_layout(cfg, tag_bits))),
            **({"prior": In(citizen_layout(cfg)), "couple": In(1)} if cfg.couple_weight else {}),
        })

    # ---- read-only parameters ----------------------------------------------------------------
    @property
    def cfg(self) -> Config:
        return self._cfg

    @property
    def lanes(self) -> int:
        return self._lanes

    @property
    def depth(self) -> int:
        """Cycles from a citizen's last block entering to its total being valid."""
        return self._depth

    @property
    def tag_bits(self) -> int:
        return self._tag_bits

    @property
    def ii(self) -> int:
        """Initiation interval: cycles per citizen, ``cfg.width // lanes``."""
        return self._cfg.width // self._lanes

    @property
    def blocks_per_segment(self) -> int:
        return self._cfg.spacing // self._lanes

    @property
    def seg_offset(self) -> int:
        """Cycles from a segment's last block entering to its ``seg`` beat (equals ``depth``)."""
        return self._depth

    @property
    def min_depth(self) -> int:
        return min_depth(self._cfg, self._lanes)

    @property
    def stages(self) -> dict:
        """Cycles per pipeline stage, padding included (``"pad"``)."""
        st = _stages(self._cfg, self._lanes)
        st["pad"] = self._depth - self.min_depth
        return st

    # ---- the datapath ----------------------------------------------------------------------------
    def elaborate(self, platform):
        m = Module()
        cfg, lanes, ii, per_seg = self._cfg, self._lanes, self.ii, self.blocks_per_segment
        n, w, pb = cfg.n_genes, cfg.width, cfg.pixel_bits
        stages = self.stages

        ctrl_layout = data.StructLayout({
            "first": 1, "last": 1,            # the citizen's first / last block
            "seg_first": 1, "seg_last": 1,    # the segment's first / last block
            "seg": unsigned(max(1, (n - 1).bit_length())),
            "block": unsigned(max(1, (ii - 1).bit_length())),
            "tag": unsigned(self._tag_bits),
            "thr": unsigned(cfg.cost_bits),
        })

        def stage_regs(valid, ctrl, name):
            """The next stage's valid (reset) and control (no reset) registers."""
            v = Signal(name=f"{name}_valid")
            c = Signal(ctrl_layout, name=f"{name}_ctrl", reset_less=True)
            m.d.sync += [v.eq(valid), c.eq(ctrl)]
            return v, c

        # ---- stage 0: issue one block per cycle; D addresses the lane table ROM ------------------
        busy = Signal()
        block = Signal(range(ii))
        phase = Signal(range(per_seg)) if per_seg > 1 else Const(0, 1)
        seg = Signal(range(n))
        x0 = Signal(range(w))
        genes = Signal(citizen_layout(cfg), reset_less=True)
        tag = Signal(self._tag_bits, reset_less=True)
        thr = Signal(cfg.cost_bits, reset_less=True)

        accept = Signal()
        m.d.comb += [self.i.ready.eq(~busy), accept.eq(self.i.valid & ~busy)]
        issue = accept | busy
        cur_block = Mux(accept, 0, block)
        cur_phase = Mux(accept, 0, phase)
        cur_seg = Mux(accept, 0, seg)
        cur_x0 = Mux(accept, 0, x0)
        cur_genes = Signal.like(genes)
        m.d.comb += cur_genes.eq(Mux(accept, self.i.payload.genes, genes))
        cur_tag = Mux(accept, self.i.payload.tag, tag)
        cur_thr = Mux(accept, self.threshold, thr)
        seg_last = cur_phase == per_seg - 1
        d0, d1 = cur_genes[0], cur_genes[1]  # the segment's genes; the last segment has d1 = d0

        with m.If(issue):
            m.d.sync += [
                busy.eq(cur_block != ii - 1),
                block.eq(cur_block + 1),
                seg.eq(cur_seg + seg_last),
                x0.eq(cur_x0 + lanes),
                tag.eq(cur_tag),
                thr.eq(cur_thr),
            ]
            if per_seg > 1:
                m.d.sync += phase.eq(Mux(seg_last, 0, cur_phase + 1))
            with m.If(seg_last):  # on to the next segment; the last gene stays (d_n := d_(n-1))
                m.d.sync += [genes[j].eq(cur_genes[min(j + 1, n - 1)]) for j in range(n)]
            with m.Else():
                m.d.sync += genes.eq(cur_genes)

        ctrl0 = Signal(ctrl_layout)
        m.d.comb += [
            ctrl0.first.eq(accept), ctrl0.last.eq(cur_block == ii - 1),
            ctrl0.seg_first.eq(~cur_phase.any()), ctrl0.seg_last.eq(seg_last),
            ctrl0.seg.eq(cur_seg), ctrl0.block.eq(cur_block), ctrl0.tag.eq(cur_tag), ctrl0.thr.eq(cur_thr),
        ]

        # timing (issue 15): the issued block's gene pair, position and control are registered
        # before D = d1 - d0 addresses the table ROM, so the path from the citizen's source (the
        # gene bank's block RAM in the paper GA) to the ROM's address is cut; one pad cycle fewer
        # keeps the depth
        q_d0 = Signal(signed(cfg.gene_bits), name="issue_d0", reset_less=True)
        q_d1 = Signal(signed(cfg.gene_bits), name="issue_d1", reset_less=True)
        q_x0 = Signal.like(x0, name="issue_x0", reset_less=True)
        q_phase = Signal.like(phase, name="issue_phase", reset_less=True) if per_seg > 1 else Const(0, 1)
        m.d.sync += [q_d0.eq(d0), q_d1.eq(d1), q_x0.eq(cur_x0)]
        if per_seg > 1:
            m.d.sync += q_phase.eq(cur_phase)
        v0, c0 = stage_regs(issue, ctrl0, "s1")

        dbits, t_table, pen_table = lane_tables(cfg, lanes)
        big_r = cfg.disp_levels - 1
        t_bits = _signed_bits(-big_r, lanes - 1 + big_r)
        rom_pen_bits = max(1, int(pen_table.max()).bit_length())
        pen_max = int(pen_table.max()) + cfg.max_couple  # the block's penalty, coupling included
        pen_bits = max(1, pen_max.bit_length())
        rom_layout = data.StructLayout({"t": data.ArrayLayout(signed(t_bits), lanes),
                                        "pen": unsigned(rom_pen_bits)})
        rom_init = [{"t": [int(v) for v in t_table[p, key]], "pen": int(pen_table[p, key])}
                    for p in range(per_seg) for key in range(1 << dbits)]
        m.submodules.lane_table = rom = memory.Memory(shape=rom_layout, depth=len(rom_init), init=rom_init)
        rom_rd = rom.read_port()
        diff_d = Signal(signed(cfg.gene_bits + 1))
        m.d.comb += [diff_d.eq(q_d1 - q_d0),
                     rom_rd.addr.eq(Cat(diff_d[:dbits], q_phase if per_seg > 1 else Cat()))]

        pos_bits = cfg.position_bits  # Y = x + d(x) with d(x) in the disparity limit
        base_rd = Signal(signed(pos_bits), name="base_rd", reset_less=True)  # x0 + d_i, beside the ROM read
        m.d.sync += base_rd.eq(q_x0 + q_d0)
        if cfg.couple_weight:  # d_i - p_i of the segment's left gene, and whether to couple
            prior_diff = Signal(signed(cfg.gene_bits + 1), reset_less=True)
            coupled = Signal(reset_less=True)
            prior_i = Array(self.prior[j] for j in range(n))[c0.seg]
            m.d.sync += [prior_diff.eq(q_d0 - prior_i), coupled.eq(self.couple & c0.seg_first)]
        v1, c1 = stage_regs(v0, c0, "s2")

        # timing (issue 15): the lane table ROM's output (a DP16KD read port without its output
        # register, 4.1-4.3 ns clock-to-out on the ECP5) is registered before the lane adders and
        # the clamp; the stage takes a pad cycle, so the depth is unchanged
        table = Signal(rom_layout, name="table_q", reset_less=True)
        base = Signal(signed(pos_bits), reset_less=True)  # x0 + d_i; Y of lane k = base + t[k]
        m.d.sync += [table.eq(rom_rd.data), base.eq(base_rd)]
        if cfg.couple_weight:  # min(weight x |d_i - p_i|, cap) of the segment's first block, in two steps
            dist = Signal(cfg.gene_bits + 1, name="couple_dist", reset_less=True)
            dist_on = Signal(name="couple_on", reset_less=True)
            m.d.sync += [dist.eq(Mux(prior_diff < 0, -prior_diff, prior_diff)), dist_on.eq(coupled)]
        v, c = stage_regs(v1, c1, "s3")
        pen = table.pen  # w2 x O + w3 x U of the block, carried along to the adder tree
        if cfg.couple_weight:
            scaled_dist = dist * cfg.couple_weight
            couple_term = Signal(range(cfg.max_couple + 1), reset_less=True)
            m.d.sync += couple_term.eq(Mux(dist_on, Mux(scaled_dist > cfg.max_couple, cfg.max_couple,
                                                        scaled_dist), 0))
        stage = 3  # the stage whose inputs v, c, pen (and the datapath registers) are

        def advance():
            """The registers of valid, control and penalty into the next stage."""
            nonlocal v, c, pen, stage
            stage += 1
            p = Signal(pen_bits, name=f"pen{stage}", reset_less=True)
            m.d.sync += p.eq(pen)
            pen = p
            v, c = stage_regs(v, c, f"s{stage}")

        # ---- stage 1: Y = x + d(x), clamped to the line, into the address registers -------------
        for k in range(lanes):
            y = Signal(signed(pos_bits), name=f"y{k}")
            m.d.comb += y.eq(base + table.t[k])
            clamped = y
            if cfg.disp_max > 0:
                clamped = Mux(y > w - 1, w - 1, clamped)
            if cfg.disp_min < 0:
                clamped = Mux(y < 0, 0, clamped)
            m.d.sync += self.left.addr[k].eq(clamped[:cfg.x_bits])
        m.d.sync += self.right.addr.eq(c.block)
        advance()

        # ---- stage 2: the line memories read (LINE_READ_LATENCY cycles: the block RAM and the
        # register on its read data, inside the memories; their data registers end the stage) ----
        if cfg.couple_weight:  # the coupling joins the block's penalty
            with_couple = Signal(pen_bits)
            m.d.comb += with_couple.eq(pen + couple_term)
            pen = with_couple
        for _ in range(LINE_READ_LATENCY):
            advance()

        # ---- stage 3: the difference (SAD: its absolute value; census: the codes' Hamming distance;
        # census_ssd: min(|pixel difference|, ssd_clip) and the codes' Hamming distance)
        terms = []  # (signal, largest value)
        hamming = []  # census_ssd: the lanes' Hamming distances, weighted in the square stage
        for k in range(lanes):
            left, right = self.left.data[k], self.right.data[k]
            if cfg.match == "census_ssd":  # a word is Cat(pixel, code), golden.census.pack
                pl, pr = left[:pb], right[:pb]
                xor = left[pb:] ^ right[pb:]
                absdiff = Signal(pb, name=f"absdiff{k}")
                m.d.comb += absdiff.eq(Mux(pl >= pr, pl - pr, pr - pl))
                e = Signal(range(cfg.ssd_clip + 1), name=f"clipped{k}", reset_less=True)
                h = Signal(range(pb + 1), name=f"hamming{k}", reset_less=True)
                m.d.sync += [e.eq(Mux(absdiff > cfg.ssd_clip, cfg.ssd_clip, absdiff)),
                             h.eq(sum(xor[b] for b in range(pb)))]
                terms.append((e, cfg.ssd_clip))
                hamming.append(h)
                continue
            if cfg.match == "ssd":
                e = Signal(signed(pb + 1), name=f"diff{k}", reset_less=True)
                m.d.sync += e.eq(left - right)
            elif cfg.match == "census":  # the Hamming distance of the two codes
                e = Signal(range(pb + 1), name=f"hamming{k}", reset_less=True)
                xor = left ^ right
                m.d.sync += e.eq(sum(xor[b] for b in range(pb)))
                terms.append((e, pb))
                continue
            else:
                e = Signal(pb, name=f"absdiff{k}", reset_less=True)
                m.d.sync += e.eq(Mux(left >= right, left - right, right - left))
            terms.append((e, cfg.max_pixel))
        advance()

        # ---- stage 4 (SSD): the square, in the device's DSP48 multipliers ---------------------
        if cfg.match == "ssd":
            squared = []
            for k, (e, e_max) in enumerate(terms):
                sq = Signal(2 * pb, name=f"sq{k}", reset_less=True)
                m.d.sync += sq.eq(e * e)
                squared.append((sq, e_max * e_max))
            terms = squared
            advance()
        elif cfg.match == "census_ssd":  # clipped square + census_weight x Hamming (a DSP48 and its adder)
            squared = []
            pixel_max = cfg.ssd_clip ** 2 + cfg.census_weight * pb
            for k, ((e, _), h) in enumerate(zip(terms, hamming)):
                sq = Signal(range(pixel_max + 1), name=f"sq{k}", reset_less=True)
                m.d.sync += sq.eq(e * e + h * cfg.census_weight)
                squared.append((sq, pixel_max))
            terms = squared
            advance()

        # ---- adder tree, TREE_LEVELS_PER_STAGE levels per stage; with an odd number of levels
        # (the penalty folded in) the last one is left to the accumulate stage (_tree_levels) ----
        folded = stages["scale"] == 0
        tree_levels, spill = _tree_levels(cfg, lanes)
        if folded:
            shift = cfg.w1.bit_length() - 1
            terms = [(sig if shift == 0 else Cat(Const(0, shift), sig), mx * cfg.w1) for sig, mx in terms]
            terms.append((pen, pen_max))
        level = 0
        for _ in range(stages["tree"]):
            for _ in range(TREE_LEVELS_PER_STAGE):
                if level == tree_levels:
                    break
                nxt = []
                for j in range(0, len(terms) - 1, 2):
                    (a, ma), (b, mb) = terms[j], terms[j + 1]
                    s = Signal(max(1, (ma + mb).bit_length()), name=f"sum{level}_{j // 2}")
                    m.d.comb += s.eq(a + b)
                    nxt.append((s, ma + mb))
                if len(terms) % 2:
                    nxt.append(terms[-1])
                terms = nxt
                level += 1
            regs = []
            for j, (sig, mx) in enumerate(terms):
                r = Signal(max(1, mx.bit_length()), name=f"tree{stage}_{j}", reset_less=True)
                m.d.sync += r.eq(sig)
                regs.append((r, mx))
            terms = regs
            advance()
        assert len(terms) == 1 + spill, (len(terms), spill)

        # ---- w1 x E + penalty when w1 is not a power of two ---------------------------------
        if not folded:
            (cost, cost_max), = terms
            cost_max = cost_max * cfg.w1 + pen_max
            scaled = Signal(cost_max.bit_length(), name="block_cost", reset_less=True)
            m.d.sync += scaled.eq(cost * cfg.w1 + pen)
            terms = [(scaled, cost_max)]
            advance()
        cost_max = sum(mx for _, mx in terms)
        assert cost_max <= lanes * cfg.max_pixel_cost + cfg.max_couple, \
            "block cost bound exceeds the configuration's"

        # ---- padding to the configured depth (the tree's last pair, if any, padded as a pair) ----
        for j in range(stages["pad"]):
            regs = []
            for t, (sig, mx) in enumerate(terms):
                r = Signal(sig.shape(), name=f"pad{j}" if len(terms) == 1 else f"pad{j}_{t}", reset_less=True)
                m.d.sync += r.eq(sig)
                regs.append((r, mx))
            terms = regs
            advance()
        assert stage == self._depth - 1, (stage, self._depth)
        if len(terms) == 1:
            (cost, _), = terms
        else:  # the tree's last level, in front of the accumulators (_tree_levels)
            (a, _), (b, _) = terms
            cost = Signal(max(1, cost_max.bit_length()), name="block_cost")
            m.d.comb += cost.eq(a + b)

        # ---- accumulate: segment cost, total cost and (total - threshold - 1) < 0 -------------
        seg_acc = Signal(cfg.segment_cost_bits, reset_less=True)
        if per_seg == 1:
            m.d.sync += seg_acc.eq(cost)
        else:
            m.d.sync += seg_acc.eq(Mux(c.seg_first, 0, seg_acc) + cost)
        total = Signal(cfg.cost_bits, reset_less=True)
        m.d.sync += total.eq(Mux(c.first, 0, total) + cost)
        # good = total <= thr  <=>  total + ~thr < 0, with ~thr = -thr - 1 in cost_bits + 1 bits
        over = Signal(signed(cfg.cost_bits + 1), reset_less=True)
        m.d.sync += over.eq(Mux(c.first, (~Cat(c.thr, Const(0, 1))).as_signed(), over) + cost)
        seg_valid, total_valid = Signal(), Signal()
        seg_index = Signal.like(self.seg.payload.index, reset_less=True)
        seg_tag = Signal(self._tag_bits, reset_less=True)
        m.d.sync += [seg_valid.eq(v & c.seg_last), total_valid.eq(v & c.last),
                     seg_index.eq(c.seg), seg_tag.eq(c.tag)]
        m.d.comb += [
            self.seg.valid.eq(seg_valid),
            self.seg.payload.tag.eq(seg_tag),
            self.seg.payload.index.eq(seg_index),
            self.seg.payload.cost.eq(seg_acc),
            self.total.valid.eq(total_valid),
            self.total.payload.tag.eq(seg_tag),
            self.total.payload.cost.eq(total),
            self.total.payload.good.eq(over[-1]),
        ]
        return m
