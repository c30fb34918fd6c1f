"""The genetic algorithm of one scan line: the paper's (section 3.1, figure 3) and the segment GA.

Both run on the same blocks: create-gene, crossover and mutation write citizens into the gene bank,
the fitness module returns each citizen's per-segment costs (:mod:`golden.fitness`), the Rnd
registers supply every random choice (:mod:`golden.rng`). Everything below is integer arithmetic; the
order of the random draws is part of the specification, because the RTL must make the same draws.

Operators (the golden function of each RTL block)
    * create-gene: one Rnd256 draw per gene, read as a signed byte s (-128..127) and scaled into the
      disparity limit by the table ``CREATE[b] = disp_min + ((s + 128) * levels) >> 8`` (for the
      paper's 64 levels, ``(b ^ 0x80) >> 2``); a citizen draws its genes 0 .. n-1 in order.
    * crossover: ``child = own[:start] + partner[start:]``: the bad citizen keeps its genes before
      the start gene and takes the partner's from the start gene on.
    * mutation: ``child = source`` with gene ``pos`` replaced by ``MUTATE[u] = disp_min +
      (u * levels) >> 8`` of an Rnd256 draw u read as unsigned (0..255).
    * step mutation (segment GA): ``clamp(gene + steps[b >> 3], disp_min, disp_max)`` for an Rnd256
      draw b.

Paper GA, per line
    1. create ``population`` citizens (citizen 0 first).
    2. for each generation g = 0, 1, ...: evaluate every citizen; the best is the lowest cost, the
       lowest index on ties. Stop if the best cost is below ``stop_threshold`` or g is the last
       generation. Otherwise visit the citizens in index order; a *good* one (cost <=
       ``good_threshold``) is kept;
       for a bad one draw Rnd100 r1: if r1 < p_crossover, draw Rnd10 (partner) and Rnd32 (start) and
       cross over; else draw Rnd100 r2: if r2 < p_mutation, draw Rnd10 (source), Rnd32 (position)
       and Rnd256 (value) and mutate; else insert a new citizen (n Rnd256 draws). Operators read the
       bank as it stands, so a partner replaced earlier in the same generation gives its new genes.
    3. the line's result is the best citizen of the last evaluation.

Segment GA, per line (the improved mode; issue 3)
    1. sweep (``init_sweep``): for every ``sweep_step``-th disparity level v from ``disp_min`` up,
       evaluate the constant citizen (v, v, ..., v). Gene i's local cost of v is
       ``L_i(v) = S_(i-1)(v) + S_i(v)`` (``S_0`` alone for gene 0): the two segments gene i shapes.
       The block-match citizen takes for each gene the v of lowest L_i (the lowest v on ties).
       Without the sweep it is a create-gene citizen.
    2. the elite starts as the seed (the best citizen of the line ``seed_lag`` lines earlier) when
       there is one, else as the block-match citizen; evaluate it (its segment costs are kept).
    3. generation g: the active genes are those of parity g mod 2. Mutants k = 0 .. P-2 copy the
       elite and change only the active genes: in generations 0 and 1 of a seeded line mutant 0
       takes the block-match citizen's active genes; every other mutant draws one Rnd256 per active
       gene, in gene order, and steps that gene. Evaluate the mutants. For each active gene i, choose
       among the elite and the mutants the one with the lowest L_i (elite first, then mutant
       order, on ties) and give the elite its gene i and its costs of segments i - 1 and i.
       Because segment j depends only on genes j and j + 1, of which exactly one is active, the
       elite's new segment costs are exact (the elite never needs re-evaluation) and its cost
       never rises.
    4. stop when the elite's cost is below ``stop_threshold``, after ``stall_generations``
       generations without a change (when > 0), or after ``generations`` generations. The result is
       the elite.

    Costs: with ``couple_weight`` > 0 every citizen of a seeded line is costed with the coupling to
    the seed (:func:`golden.fitness.evaluate`), the sweep's constant citizens included.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .config import Config
from .fitness import evaluate
from .rng import RND10, RND32, RND100, RND256, Registers, Streams
from .spline import numerator

__all__ = ["create_table", "mutate_table", "step_table", "create", "crossover", "mutate", "step",
           "max_bytes", "local_costs", "LineResults", "match_lines"]


def create_table(cfg: Config) -> np.ndarray:
    """Create-gene table: raw Rnd256 byte -> gene (signed byte scaled into the disparity limit)."""
    b = np.arange(256)
    signed = b - ((b & 0x80) << 1)
    return (cfg.disp_min + (((signed + 128) * cfg.disp_levels) >> 8)).astype(np.int16)


def mutate_table(cfg: Config) -> np.ndarray:
    """Mutation table: raw Rnd256 byte read as unsigned -> gene."""
    return (cfg.disp_min + ((np.arange(256) * cfg.disp_levels) >> 8)).astype(np.int16)


def step_table(cfg: Config) -> np.ndarray:
    """Step-mutation table: raw Rnd256 byte -> signed step ``steps[b >> 3]``."""
    return np.asarray(cfg.steps, dtype=np.int16)[np.arange(256) >> 3]


def create(raw: np.ndarray, cfg: Config) -> np.ndarray:
    """Genes of new citizens from their Rnd256 bytes."""
    return create_table(cfg)[np.asarray(raw, dtype=np.uint8)]


def crossover(own: np.ndarray, partner: np.ndarray, start) -> np.ndarray:
    """Child of a bad citizen ``own`` (..., n) and ``partner``: partner's genes from ``start`` on."""
    own, partner = np.asarray(own), np.asarray(partner)
    gene = np.arange(own.shape[-1])
    return np.where(gene >= np.asarray(start)[..., None], partner, own)


def mutate(source: np.ndarray, pos, raw, cfg: Config) -> np.ndarray:
    """Copy of ``source`` (..., n) with gene ``pos`` set to ``MUTATE[raw]``."""
    source = np.asarray(source)
    gene = np.arange(source.shape[-1])
    value = mutate_table(cfg)[np.asarray(raw, dtype=np.uint8)]
    return np.where(gene == np.asarray(pos)[..., None], np.asarray(value)[..., None], source)


def step(genes: np.ndarray, raw, cfg: Config) -> np.ndarray:
    """Step mutation of ``genes`` by the steps of Rnd256 bytes ``raw`` (same shape)."""
    moved = np.asarray(genes, dtype=np.int16) + step_table(cfg)[np.asarray(raw, dtype=np.uint8)]
    return np.clip(moved, cfg.disp_min, cfg.disp_max)


def max_bytes(cfg: Config) -> int:
    """The most random bytes one line can pop from its FIFO (the 4 register loads included)."""
    p, n, g = cfg.population, cfg.n_genes, cfg.generations
    if cfg.algorithm == "paper":
        return 4 + p * n + (g - 1) * p * max(n + 2, 5)
    return 4 + (0 if cfg.init_sweep else n) + g * (p - 1) * ((n + 1) // 2)


def local_costs(seg: np.ndarray) -> np.ndarray:
    """L_i = S_(i-1) + S_i (S_0 for gene 0): the cost of the two segments each gene shapes."""
    loc = seg.copy()
    loc[..., 1:] += seg[..., :-1]
    return loc


@dataclass
class LineResults:
    """Results of a batch of B scan lines (row k is line ``lines[k]``).

    ``disparity`` is N(x), the spline's disparity in units of 1/spacing pixel, on the matcher's grid
    (the paper's I_r). ``history[k, g]`` is the best (paper) or elite (segment) cost after generation
    g, -1 past the last generation run; ``citizen_costs[k, g]`` the cost of every citizen evaluated
    in generation g (segment GA: the elite first, then the mutants), ``elite[k, g]`` the genes behind
    ``history[k, g]``. ``bytes_consumed`` counts the FIFO pops, ``evaluations`` the citizens the
    fitness module evaluated (each costs ``width`` pixel evaluations).
    """

    cfg: Config
    frame_seed: int
    lines: np.ndarray
    genes: np.ndarray
    cost: np.ndarray
    seg_costs: np.ndarray
    generations: np.ndarray
    evaluations: np.ndarray
    bytes_consumed: np.ndarray
    history: np.ndarray
    citizen_costs: np.ndarray
    elite: np.ndarray
    streams: Streams = field(repr=False)
    trace: list | None = field(default=None, repr=False)

    @property
    def disparity(self) -> np.ndarray:
        return numerator(self.genes, self.cfg).astype(np.int16)

    @property
    def pixel_evaluations(self) -> np.ndarray:
        return self.evaluations * self.cfg.width

    def consumed(self, k: int) -> np.ndarray:
        """The random bytes line k popped from its FIFO, in order."""
        return self.streams.buf[k, :self.bytes_consumed[k]].copy()


class _Run:
    """Book-keeping shared by both algorithms for a batch of lines."""

    def __init__(self, il, ir, cfg: Config, streams: Streams, trace: bool):
        self.il = np.asarray(il, dtype=np.int32)  # line-memory words (census_ssd: 16 bits)
        self.ir = np.asarray(ir, dtype=np.int32)
        self.cfg = cfg
        b = len(self.il)
        self.streams = streams
        streams.ensure(max_bytes(cfg))
        self.regs = Registers(self.streams, cfg.n_genes, cfg.population, trace=trace)
        g, p, n = cfg.generations, cfg.population, cfg.n_genes
        self.history = np.full((b, g), -1, dtype=np.int64)
        self.citizen_costs = np.full((b, g, p), -1, dtype=np.int64)
        self.elite = np.zeros((b, g, n), dtype=np.int16)
        self.generations = np.zeros(b, dtype=np.int64)
        self.evaluations = np.zeros(b, dtype=np.int64)
        self.prior = None  # the seeds the lines couple to (segment GA with couple_weight)
        self.coupled = None

    def evaluate(self, idx: np.ndarray, genes: np.ndarray) -> np.ndarray:
        """Segment costs of citizens ``genes`` (len(idx), K, n) on lines ``idx``; a seeded line
        couples them to its seed (``cfg.couple_weight``)."""
        self.evaluations[idx] += genes.shape[1]
        if self.prior is None:
            return evaluate(self.il[idx], self.ir[idx], genes, self.cfg)
        return evaluate(self.il[idx], self.ir[idx], genes, self.cfg, self.prior[idx], self.coupled[idx])

    def mask(self, idx: np.ndarray, sub=None) -> np.ndarray:
        m = np.zeros(len(self.il), dtype=bool)
        m[idx if sub is None else idx[sub]] = True
        return m

    def result(self, frame_seed, lines, genes, seg) -> LineResults:
        return LineResults(self.cfg, frame_seed, np.asarray(lines), genes.astype(np.int8),
                           seg.sum(-1), seg, self.generations, self.evaluations,
                           self.regs.ptr.copy(), self.history, self.citizen_costs, self.elite,
                           self.streams, self.regs.trace)


def _paper(run: _Run) -> tuple[np.ndarray, np.ndarray]:
    cfg, regs = run.cfg, run.regs
    b, p, n = len(run.il), cfg.population, cfg.n_genes
    pop = create(regs.draw(RND256, None, p * n), cfg).reshape(b, p, n)
    best_genes = np.zeros((b, n), dtype=np.int16)
    best_seg = np.zeros((b, n), dtype=np.int64)
    alive = np.arange(b)
    for gen in range(cfg.generations):
        seg = run.evaluate(alive, pop[alive])
        cost = seg.sum(-1)
        best = cost.argmin(-1)
        rows = np.arange(len(alive))
        best_genes[alive] = pop[alive, best]
        best_seg[alive] = seg[rows, best]
        run.history[alive, gen] = cost[rows, best]
        run.citizen_costs[alive, gen] = cost
        run.elite[alive, gen] = best_genes[alive]
        run.generations[alive] += 1
        go_on = (cost[rows, best] >= cfg.stop_threshold) & (gen + 1 < cfg.generations)
        alive, cost = alive[go_on], cost[go_on]
        if len(alive) == 0:
            break
        good = cost <= cfg.good_threshold
        for c in range(p):
            bad = ~good[:, c]
            r1 = np.zeros(len(alive), dtype=np.int64)
            r1[bad] = regs.draw(RND100, run.mask(alive, bad))[:, 0]
            cross = bad & (r1 < cfg.p_crossover)
            if cross.any():
                lines = alive[cross]
                partner = regs.draw(RND10, run.mask(alive, cross))[:, 0]
                start = regs.draw(RND32, run.mask(alive, cross))[:, 0]
                pop[lines, c] = crossover(pop[lines, c], pop[lines, partner], start)
            rest = bad & ~cross
            r2 = np.zeros(len(alive), dtype=np.int64)
            r2[rest] = regs.draw(RND100, run.mask(alive, rest))[:, 0]
            mut = rest & (r2 < cfg.p_mutation)
            if mut.any():
                lines = alive[mut]
                source = regs.draw(RND10, run.mask(alive, mut))[:, 0]
                pos = regs.draw(RND32, run.mask(alive, mut))[:, 0]
                raw = regs.draw(RND256, run.mask(alive, mut))[:, 0]
                pop[lines, c] = mutate(pop[lines, source], pos, raw, cfg)
            ins = rest & ~mut
            if ins.any():
                pop[alive[ins], c] = create(regs.draw(RND256, run.mask(alive, ins), n), cfg)
    return best_genes, best_seg


def _segment(run: _Run, seeds: np.ndarray | None, seeded: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    cfg, regs = run.cfg, run.regs
    b, p, n = len(run.il), cfg.population, cfg.n_genes
    everyone = np.arange(b)
    if cfg.couple_weight and seeds is not None:
        run.prior, run.coupled = np.asarray(seeds, dtype=np.int16), seeded
    if cfg.init_sweep:
        levels = np.arange(cfg.disp_min, cfg.disp_max + 1, cfg.sweep_step, dtype=np.int16)
        sweep = np.broadcast_to(levels[None, :, None], (b, len(levels), n))
        loc = local_costs(run.evaluate(everyone, sweep))
        matched = levels[loc.argmin(axis=1)]
    else:
        matched = create(regs.draw(RND256, None, n), cfg)
    elite = matched.copy()
    if seeds is not None:
        elite[seeded] = np.asarray(seeds, dtype=np.int16)[seeded]
    elite_seg = run.evaluate(everyone, elite[:, None])[:, 0]
    stall = np.zeros(b, dtype=np.int64)
    alive = everyone[elite_seg.sum(-1) >= cfg.stop_threshold]
    for gen in range(cfg.generations):
        if len(alive) == 0:
            break
        active = np.arange(gen % 2, n, 2)
        mutants = np.repeat(elite[alive, None], p - 1, axis=1)
        from_match = seeded[alive] & (gen < 2)
        # mutants draw one Rnd256 per active gene, mutant by mutant, skipping mutant 0 where it
        # takes the block-match genes: one batched draw per group of lines
        for skip in (False, True):
            group = from_match == skip
            if not group.any():
                continue
            first = 1 if skip else 0
            raw = regs.draw(RND256, run.mask(alive, group), (p - 1 - first) * len(active))
            rows = np.flatnonzero(group)
            old = mutants[rows, first:][:, :, active]
            mutants[rows[:, None, None], np.arange(first, p - 1)[None, :, None], active] = step(
                old, raw.reshape(old.shape), cfg)
        rows = np.flatnonzero(from_match)
        mutants[rows[:, None], 0, active] = matched[alive[rows]][:, active]
        seg = run.evaluate(alive, mutants)
        cand_genes = np.concatenate([elite[alive, None], mutants], axis=1)
        cand_seg = np.concatenate([elite_seg[alive, None], seg], axis=1)
        pick = local_costs(cand_seg)[:, :, active].argmin(axis=1)  # (alive, active)
        rows = np.arange(len(alive))[:, None]
        new = elite[alive].copy()
        new[:, active] = cand_genes[rows, pick, active]
        new_seg = elite_seg[alive].copy()
        new_seg[:, active] = cand_seg[rows, pick, active]
        left = active[active > 0]
        new_seg[:, left - 1] = cand_seg[rows, pick[:, active > 0], left - 1]
        changed = (new != elite[alive]).any(-1)
        elite[alive], elite_seg[alive] = new, new_seg
        stall[alive] = np.where(changed, 0, stall[alive] + 1)
        total = new_seg.sum(-1)
        run.history[alive, gen] = total
        run.citizen_costs[alive, gen] = np.concatenate([cand_seg[:, :1].sum(-1), seg.sum(-1)], axis=1)
        run.elite[alive, gen] = new
        run.generations[alive] += 1
        go_on = total >= cfg.stop_threshold
        if cfg.stall_generations:
            go_on &= stall[alive] < cfg.stall_generations
        alive = alive[go_on]
    return elite, elite_seg


def match_lines(il, ir, cfg: Config, frame_seed: int = 0, lines=None, seeds=None, seeded=None,
                trace: bool = False, streams: Streams | None = None) -> LineResults:
    """Run the GA on a batch of line pairs (the paper's I_l and I_r, shape ``(B, W)``, smoothed).

    ``lines`` gives each row's line index in the frame (default 0 .. B-1): with ``frame_seed`` it
    selects the row's random stream. For the segment GA, ``seeds`` (B, n) holds the previous line's
    best genes and boolean ``seeded`` (B,) says which rows have one. ``trace=True`` records every
    draw as (register, raw byte, stream position) in ``result.trace``. ``streams`` may pass the
    lines' random streams already generated (they must be those of ``frame_seed`` and ``lines``).
    """
    il = np.atleast_2d(np.asarray(il))
    ir = np.atleast_2d(np.asarray(ir))
    b = len(il)
    lines = np.arange(b) if lines is None else np.asarray(lines).reshape(-1)
    if len(lines) != b:
        raise ValueError(f"{len(lines)} line indices for {b} lines")
    if streams is None:
        streams = Streams(frame_seed, lines)
    elif streams.frame_seed != (int(frame_seed) & 0xFFFFFFFF) or not np.array_equal(streams.lines, lines):
        raise ValueError("streams were generated for another frame seed or other lines")
    run = _Run(il, ir, cfg, streams, trace)
    if cfg.algorithm == "paper":
        genes, seg = _paper(run)
    else:
        seeded = np.zeros(b, dtype=bool) if seeded is None or seeds is None else np.asarray(seeded, bool)
        genes, seg = _segment(run, seeds, seeded)
    return run.result(frame_seed, lines, genes, seg)
