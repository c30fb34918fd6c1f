"""The one configuration object of the project.

Every parameter of the matcher lives here: the RTL, the golden model, the testbenches and the command
line all read a :class:`Config`. The defaults are the paper's configuration (``mode="paper"``,
Lee, Anderson and Archibald, EURASIP JASP 2008, sections 2-3) on one line engine; ``preset("paper")``
adds the engines that give the paper's frame rate (``engines``, issue 17). Other configurations are
made with :func:`preset` or :func:`dataclasses.replace`, never by forking code.

Derived quantities (bit widths, table contents, thresholds) are properties computed once from the
fields, so that a width is stated in exactly one place.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

__all__ = ["Config", "ConfigError", "MODES", "PAPER_ENGINES", "SEGMENT_GENERATION_CAP", "preset"]


class ConfigError(ValueError):
    """A configuration parameter is out of range or inconsistent with another one."""


#: Mutation step table of the segment GA, indexed by the top five bits of an Rnd256 draw (32 entries,
#: symmetric, no zero step).
#: Mostly +-1..3 pixel steps with a thin tail up to +-16: a gene near its optimum is refined by
#: small steps, while the tail lets it leave a wrong basin within a few generations.
SEGMENT_STEPS = (
    -16, -11, -8, -6, -5, -4, -3, -3, -2, -2, -2, -1, -1, -1, -1, -1,
    1, 1, 1, 1, 1, 2, 2, 2, 3, 3, 4, 5, 6, 8, 11, 16,
)


#: Line engines of the paper mode (issue 17): the paper's GA runs all 100 generations on real lines
#: (about 47,300 cycles a line, 4.55 frames per second on one engine at 100 MHz); three engines on
#: independent lines give the paper's upper figure of 11 fps and more. See ``docs/throughput.md``.
PAPER_ENGINES = 3
#: Matching terms: squared or absolute differences of the smoothed pixels, the Hamming distance of
#: their horizontal census codes (:mod:`golden.census`), or both: ``census_ssd``, ``census_weight`` x
#: the Hamming distance + the squared difference clipped at ``ssd_clip`` grey levels.
MATCHES = ("ssd", "sad", "census", "census_ssd")
#: The matching terms that need the census codes (the census blocks behind the smoothers).
CENSUS_MATCHES = ("census", "census_ssd")


#: Generation cap of the recommended (segment) mode: the largest cap whose frame bound
#: (:func:`golden.cycles.frame_cycle_bound`) keeps 30 frames per second at 100 MHz with a margin
#: (14: 3,192,173 cycles, 31.3 fps; 15 would give 29.9). See ``docs/throughput.md``.
SEGMENT_GENERATION_CAP = 14


@dataclass(frozen=True)
class Config:
    """All parameters of the spline-GA stereo matcher.

    Geometry
        ``width`` x ``height`` pixels of ``pixel_bits`` each; control points every ``spacing``
        pixels (paper: m = 20, equation 5), so ``width // spacing`` genes per citizen (32).

    Genetic algorithm (section 3.1, figure 3)
        ``population`` citizens (10), at most ``generations`` generations (100; the segment preset
        caps it at 14 for its frame-rate bound, below), crossover and
        mutation probabilities in percent compared with Rnd100 (50/50). Genes are ``gene_bits``
        signed integers (8) holding a disparity in whole pixels.

    Disparity limit (constraint 9 of section 2.3)
        ``disp_min`` .. ``disp_max`` pixels, inclusive. The paper does not give the value. We use
        0..63: a canonical (rectified, parallel) rig sees only non-negative disparities, and 63
        pixels is the disparity of an object 0.48 m away for the glasses' camera model (focal
        length 500 px, baseline 6 cm; :mod:`warner.camera`), closer than which a warning would
        come too late to matter. 64 levels also make the create-gene table a plain 2-bit shift.

    Cost, equation (7)
        ``w1`` x (sum of squared intensity differences; ``match="sad"`` uses absolute differences)
        + ``w2`` x ordering violations + ``w3`` x uniqueness violations. The paper gives no
        weights. w2 = w3 = 256 charge a violation like an intensity error of 16 grey levels, the
        size of a clear mismatch on the 5-pixel-smoothed line; at that weight the exact optimum of
        the cost (dynamic programming over the same spline) has the lowest bad-2 error of the
        weights tried (64, 256, 1024); see ``docs/evaluation.md``. ``match="census"`` (the segment
        preset, :data:`SEGMENT_COST`) matches 8-bit horizontal census codes of the smoothed lines by
        their Hamming distance (:mod:`golden.census`), robust to the cameras' exposure and gain.
        ``match="census_ssd"`` adds both: per pixel ``census_weight`` x the Hamming distance +
        ``min(|I_l - I_r|, ssd_clip)**2`` (the squared difference truncated at ``ssd_clip**2``), the
        line memories holding each smoothed pixel with its census code (``word_bits``).

    Coupling to the line before (segment GA, issue 19)
        ``couple_weight`` > 0 adds to each gene of a seeded line ``min(couple_weight x |d_i - p_i|,
        couple_cap)``, p the seed (the previous line's result): SGM's truncated smoothness term
        between control points one line apart (:func:`golden.fitness.coupling`). Off in the paper
        mode; the segment preset couples with 128 per pixel of gene difference, capped at 2048
        (:data:`SEGMENT_COST`).

    Stopping and selection (section 3.1)
        The paper stops when a citizen's cost falls below "a predetermined threshold" and keeps a
        citizen as *good* when it passes "a specified value"; both values are left open. We state
        them per pixel and scale by the line width: ``stop_cost_per_pixel`` = 16 (an RMS error of
        4 grey levels, the noise of two cameras after 5-pixel smoothing: a line this good cannot
        be improved by search) and ``good_cost_per_pixel`` = 256 (RMS error 16: the citizen
        matches most of the line). A citizen is good when its cost is at most
        ``good_threshold``; the fitness module makes that comparison.

    Hardware
        ``fitness_depth`` = 11 pipeline cycles (section 3.3), ``lanes`` pixels evaluated per
        fitness cycle (default one segment, 20), ``fifo_depth`` random bytes (at least 8000,
        "approximately 8000" in section 3.3; 8192 is the power of two that holds it).
        ``engines`` line engines in the Top (issue 17; default 1, the paper preset 3):
        the matched lines go to them in turn, each engine with its own line memories and random
        FIFO, fed by the host with that line's own stream; every line's result is the same as on
        one engine. More than one needs independent lines (not ``seed_prev_line``).

    Improved GA (``algorithm="segment"``, issue 3)
        ``init_sweep`` evaluates a constant citizen per disparity level (every ``sweep_step``-th)
        and starts from the per-control-point winner (a block match built from the fitness
        module's per-segment costs); ``seed_prev_line`` starts a line from the best citizen of the
        line ``seed_lag`` lines earlier in the processing order (default 1: the previous line), so
        up to ``seed_lag`` engines can work on consecutive lines at once, and one engine needs to
        keep only the last ``seed_lag`` results; ``steps`` is the mutation step table, indexed by
        the top five bits of an Rnd256 draw; ``stall_generations`` > 0 stops a line after that many
        generations without any change of the elite citizen.

    Cycles and the frame-rate bound (:mod:`golden.cycles`, ``docs/throughput.md``)
        ``generations`` caps every line, so the segment GA's cycles are bounded for any input. With
        ``II = width // lanes``, ``D = fitness_depth``, ``L = (disp_max - disp_min) // sweep_step + 1``
        sweep levels, ``a = ceil(n_genes / 2)`` and ``T = ceil(log4 n_genes)`` (at least 1), a line takes
        at most (exactly, for an even number of genes, when it runs every generation unseeded)::

            line_bound  = 1 + (L + 1) * II + 2 * (D + 1) + width // lanes + 4 + generations * gen_max
            gen_max     = a + 1 + (population - 2) * max(II, a + 2) + II + D + 1 + T + 2
            frame_bound = lead + width + height * line_bound
            lead        = 7, plus pixel_bits // 2 + 1 with match="census" or "census_ssd" (the census blocks)

        The recommended mode (640x480, 20 lanes, 64 levels, 10 citizens, 32 genes) has gen_max = 322
        and line_bound = 2,141 + 322 x generations; its cap of 14 generations gives 6,649 cycles a
        line and 3,192,173 a frame (lead 13 with the census cost): 31.3 frames per second at
        100 MHz, whatever the cameras see.
    """

    mode: str = "paper"
    algorithm: str = "paper"
    width: int = 640
    height: int = 480
    pixel_bits: int = 8
    spacing: int = 20
    population: int = 10
    generations: int = 100
    p_crossover: int = 50
    p_mutation: int = 50
    gene_bits: int = 8
    disp_min: int = 0
    disp_max: int = 63
    w1: int = 1
    w2: int = 256
    w3: int = 256
    match: str = "ssd"
    stop_cost_per_pixel: int = 16
    good_cost_per_pixel: int = 256
    fitness_depth: int = 11
    lanes: int = 20
    fifo_depth: int = 8192
    fifo_almost_empty: int = 64
    # segment GA
    init_sweep: bool = False
    sweep_step: int = 1
    seed_prev_line: bool = False
    seed_lag: int = 1
    steps: tuple = field(default=SEGMENT_STEPS)
    stall_generations: int = 0
    # issue 17, paper mode at camera rate: line engines side by side in the Top, each on its own
    # lines (round robin over the matched lines); the results do not depend on it
    engines: int = 1
    couple_weight: int = 0
    couple_cap: int = 0
    # match="census_ssd" (issue 19, the segment preset's cost): weight of a differing census bit, clip
    # of the absolute pixel difference before squaring (only census_ssd reads them)
    census_weight: int = 64
    ssd_clip: int = 22

    def __post_init__(self):
        def check(ok, msg):
            if not ok:
                raise ConfigError(msg)

        for name in ("width", "height", "pixel_bits", "spacing", "population", "generations",
                     "gene_bits", "fitness_depth", "lanes", "fifo_depth", "sweep_step", "seed_lag",
                     "engines"):
            v = getattr(self, name)
            check(isinstance(v, int) and not isinstance(v, bool) and v > 0,
                  f"{name} must be a positive integer, not {v!r}")
        check(self.algorithm in ("paper", "segment"),
              f"algorithm must be 'paper' or 'segment', not {self.algorithm!r}")
        check(self.match in MATCHES,
              f"match must be {', '.join(map(repr, MATCHES[:-1]))} or {MATCHES[-1]!r}, not {self.match!r}")
        check(self.match not in CENSUS_MATCHES or self.pixel_bits % 2 == 0,
              f"match {self.match!r} needs an even pixel_bits (one code bit per neighbour), "
              f"not {self.pixel_bits}")
        check(self.width % self.spacing == 0,
              f"width {self.width} must be a multiple of the control-point spacing {self.spacing}")
        check(self.n_genes >= 2, f"need at least 2 control points, width/spacing = {self.n_genes}")
        divisors = [k for k in range(self.spacing, 0, -1) if self.spacing % k == 0]
        check(self.lanes in divisors,
              f"lanes {self.lanes} must divide the spacing {self.spacing} "
              f"({', '.join(map(str, divisors))})")
        check(self.pixel_bits <= 16, f"pixel_bits must be at most 16, not {self.pixel_bits}")
        check(2 <= self.population <= 256, f"population must be 2..256, not {self.population}")
        lo, hi = -(1 << (self.gene_bits - 1)), (1 << (self.gene_bits - 1)) - 1
        check(lo <= self.disp_min <= self.disp_max <= hi,
              f"disparity limit {self.disp_min}..{self.disp_max} must lie in the signed "
              f"{self.gene_bits}-bit gene range {lo}..{hi}")
        check(self.disp_levels <= 256, f"at most 256 disparity levels, not {self.disp_levels}")
        check(0 <= self.p_crossover <= 100 and 0 <= self.p_mutation <= 100,
              "p_crossover and p_mutation are percentages 0..100")
        for name in ("w1", "w2", "w3", "stop_cost_per_pixel", "good_cost_per_pixel",
                     "stall_generations", "couple_weight", "couple_cap", "census_weight", "ssd_clip"):
            v = getattr(self, name)
            check(isinstance(v, int) and v >= 0, f"{name} must be a non-negative integer, not {v!r}")
        check(self.match != "census_ssd" or 1 <= self.ssd_clip <= self.max_pixel,
              f"ssd_clip must be 1..{self.max_pixel} (the largest pixel difference), not {self.ssd_clip}")
        check(self.fifo_depth >= 8000, f"fifo_depth must hold at least 8000 bytes, not {self.fifo_depth}")
        check(0 < self.fifo_almost_empty < self.fifo_depth, "fifo_almost_empty must be 1..fifo_depth-1")
        check(len(self.steps) == 32 and all(isinstance(s, int) for s in self.steps),
              "steps must be 32 integers (indexed by Rnd32)")
        check(self.engines <= 8, f"at most 8 line engines, not {self.engines}")
        check(self.engines == 1 or (self.algorithm == "paper" or not self.seed_prev_line),
              f"{self.engines} line engines need independent lines: the segment GA seeds each line "
              "from the one before (seed_prev_line), so it runs on one engine")
        check(self.couple_weight == 0 or self.algorithm == "segment",
              "couple_weight needs the segment GA (it couples a line to the line it seeds from)")
        check((self.couple_weight == 0) == (self.couple_cap == 0),
              f"couple_weight and couple_cap are both 0 or both positive, not {self.couple_weight} and "
              f"{self.couple_cap}")
        check(self.mode in MODES or self.mode == "custom",
              f"unknown mode {self.mode!r}; modes are {', '.join(MODES)}")

    # ---- geometry -------------------------------------------------------------------------
    @property
    def n_genes(self) -> int:
        """Genes (control points) per citizen: width / spacing."""
        return self.width // self.spacing

    @property
    def disp_levels(self) -> int:
        return self.disp_max - self.disp_min + 1

    @property
    def max_pixel(self) -> int:
        return (1 << self.pixel_bits) - 1

    @property
    def uses_census(self) -> bool:
        """Whether the matching term needs the census codes (the census blocks behind the smoothers)."""
        return self.match in CENSUS_MATCHES

    @property
    def word_bits(self) -> int:
        """Bits of a line-memory word: the smoothed pixel, its census code, or with
        ``match="census_ssd"`` both (the code above the pixel, :func:`golden.census.pack`)."""
        return 2 * self.pixel_bits if self.match == "census_ssd" else self.pixel_bits

    # ---- thresholds -----------------------------------------------------------------------
    @property
    def stop_threshold(self) -> int:
        """Early stop when the best cost is strictly below this (section 3.1)."""
        return self.stop_cost_per_pixel * self.width * self.w1

    @property
    def good_threshold(self) -> int:
        """A citizen is good when its cost is at most this (section 3.1)."""
        return self.good_cost_per_pixel * self.width * self.w1

    # ---- widths (derived once, read by RTL and testbenches) ---------------------------------
    @property
    def max_pixel_error(self) -> int:
        """Largest matching term of one pixel (census: every code bit differs)."""
        e = self.max_pixel
        return self.w1 * {"ssd": e * e, "sad": e, "census": self.pixel_bits,
                          "census_ssd": self.census_weight * self.pixel_bits + self.ssd_clip ** 2}[self.match]

    @property
    def max_pixel_cost(self) -> int:
        """Largest cost of one pixel: matching term plus one ordering or uniqueness penalty (a
        neighbour pair is either out of order or a duplicate, never both)."""
        return self.max_pixel_error + max(self.w2, self.w3)

    @property
    def max_couple(self) -> int:
        """Largest coupling term of one gene: min(couple_weight x the widest gene difference, cap)."""
        return min(self.couple_weight * (self.disp_levels - 1), self.couple_cap)

    @property
    def max_segment_cost(self) -> int:
        return self.spacing * self.max_pixel_cost + self.max_couple

    @property
    def max_cost(self) -> int:
        return self.width * self.max_pixel_cost + self.n_genes * self.max_couple

    @property
    def segment_cost_bits(self) -> int:
        return self.max_segment_cost.bit_length()

    @property
    def cost_bits(self) -> int:
        """Unsigned width of a citizen's total cost; the worst case cannot overflow it."""
        return self.max_cost.bit_length()

    @property
    def disparity_bits(self) -> int:
        """Signed width of the output disparity N = d_i*m + (d_(i+1) - d_i)*r (units of 1/m pixel)."""
        lo, hi = self.disp_min * self.spacing, self.disp_max * self.spacing
        return max(lo.bit_length(), hi.bit_length()) + 1

    @property
    def x_bits(self) -> int:
        return (self.width - 1).bit_length()

    @property
    def position_bits(self) -> int:
        """Signed width of Y(x) = x + d(x), which ranges over disp_min .. width - 1 + disp_max."""
        lo, hi = self.disp_min, self.width - 1 + self.disp_max
        return max(lo.bit_length(), hi.bit_length()) + 1

    # ---- paper GA: evaluations (pixel evaluations count the budget) -----------------------
    @property
    def budget_pixel_evaluations(self) -> int:
        """The paper's work per frame: population x generations x width x height."""
        return self.population * self.generations * self.width * self.height

    def describe(self) -> dict:
        d = dataclasses.asdict(self)
        d["steps"] = list(self.steps)
        d.update(n_genes=self.n_genes, cost_bits=self.cost_bits, stop_threshold=self.stop_threshold,
                 good_threshold=self.good_threshold)
        return d


#: The recommended mode's cost (issue 19): per pixel ``census_weight`` (64) x the Hamming distance of
#: 8-bit horizontal census codes of the smoothed lines (:mod:`golden.census`) + their squared
#: difference truncated at 22**2 = 484 (``ssd_clip`` 22), ordering and uniqueness violations at 256
#: (the census-only cost's 4 in its units), and no early stop on the cost (the stall stop and the cap
#: end a line). The truncation was chosen by the exact optimum (DP) on all 9 development pairs, every
#: 8th line: 484 has a mean bad-2 of 21.83 % against 22.48 % at 1024 and 23.05 % at 2025, and is the
#: lowest of the three on every pair (``docs/evaluation.md``, the cost study; the census codes alone
#: have 22.8 % and the paper's squared differences 29.0 % on every 4th line).
#:
#: Each gene of a seeded line is coupled to the same gene of the line before (the seed):
#: ``min(128 x |d_i - p_i|, 2048)`` (``couple_weight``, ``couple_cap``; powers of two, so a shift and a
#: compare in the fitness module). Chosen by the exact optimum of the chain of lines (DP, every line of
#: all 9 pairs: 21.79 % without, 20.26 % with, better on every pair) and checked on the GA itself
#: (seeds 0, 1, 2: 21.86 % mean without, 20.24 % with, better on every pair at every seed); 128/4096
#: lost teddy (16.1 % against 14.3 %), 192/1024 moebius. See the cost study in ``docs/evaluation.md``.
SEGMENT_COST = dict(match="census_ssd", w2=256, w3=256, stop_cost_per_pixel=0, couple_weight=128,
                    couple_cap=2048)

#: Named modes, the paper's first and the recommended one second.
MODES = {
    "paper": dict(engines=PAPER_ENGINES),
    "segment": dict(algorithm="segment", init_sweep=True, seed_prev_line=True, stall_generations=4,
                    generations=SEGMENT_GENERATION_CAP, **SEGMENT_COST),
}


def preset(mode: str = "paper", **overrides) -> Config:
    """The configuration of a named mode, with optional field overrides.

    Overrides that change the algorithm make the mode ``"custom"`` unless it is named explicitly.
    """
    if mode not in MODES:
        raise ConfigError(f"unknown mode {mode!r}; modes are {', '.join(MODES)}")
    fields = dict(MODES[mode])
    fields.update(overrides)
    fields.setdefault("mode", mode)
    return Config(**fields)
