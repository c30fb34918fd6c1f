"""The clock cycles the RTL takes, as a function of the configuration and the golden model's results.

The model is derived from the segment GA's state machine (``rtl/segment_ga.py`` on the control unit
of :mod:`golden.control`) and checked against the engine's own ``cycles`` counter on Verilator
(``tb/test_line_engine.py``) and the co-simulation's frame count (``tests/test_cycles.py``,
``sim/cosim.py``). It assumes the host keeps the random FIFO from running empty (the host model and
the co-simulation write one byte per cycle); a missing byte only stalls the engine.

One line of the segment GA (``cfg.algorithm == "segment"``), with ``II = width // lanes`` the
fitness module's initiation interval, ``D = fitness_depth``, ``L`` the sweep levels
(``(disp_max - disp_min) // sweep_step + 1``), ``P = population``, ``a_g`` the active genes of
generation g (``ceil(n/2)`` for even g, ``floor(n/2)`` for odd g), ``T`` the registered stages of
the four-input sum tree over the n segment costs (``ceil(log4 n)``, at least 1) and ``G`` the
generations the line ran::

    line = 1                          the start cycle (IDLE)
         + L * II + D + 1             SWEEP (without the sweep: BASECREATE, not modelled)
         + II + D + 1                 BASE: the elite through the fitness module
         + sum over g < G of gen(g)   MUTANTS, WAIT, UPDATE
         + width // lanes + 4         OUT: fetch, the beats, the pipeline's two stages
    gen(g) = first(g) + (P - 2) * max(II, a_g + 2) + II + D + 1 + T + 2
    first(g) = 1 in generations 0 and 1 of a seeded line (mutant 0 is the block match), else a_g + 1

This is ``LineEngine.cycles`` read after ``done``: the cycles from the one that takes ``start`` to
the one with ``done``, both included; the next line can start in the cycle after. The top level's
``line_cycles`` (the co-simulation's per-line count) samples the counter in the ``done`` cycle
itself, one less.

The frame (``rtl/top.py`` under the harness ``sim/verilog/cosim_tb.v``): the cameras send a line in
``width`` cycles plus one, as soon as a line-memory pair is free; the engine starts a line when its
last pixel is in (the smoothers' latency behind the camera) and the engine is idle, so while the
engine is slower than the cameras the lines follow each other with one idle cycle between them::

    frame = lead + width + sum over lines of line       (every line longer than the camera's)
    lead  = FRAME_LEAD (+ pixel_bits // 2 + 1 with match="census" or "census_ssd": the census blocks)

and a line faster than the cameras waits for its pixels instead (the bound takes the larger).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .config import Config

__all__ = ["FRAME_LEAD", "frame_lead", "CAMERA_GAP", "OUT_EXTRA", "sweep_levels", "sum_tree_stages",
           "active_genes",
           "generation_cycles", "line_cycles", "line_cycle_bound", "camera_line", "frame_cycles",
           "frame_cycle_bound", "frame_fps_bound", "has_model", "cap_for_rate"]

#: Cycles of the frame besides its ``width`` pixels and its lines: reset release to the first pixel,
#: the smoothers' three-cycle latency, the start cycle, and the top level's output FIFO (the last
#: beat reaches ``disp`` one cycle after it leaves the engine; ``rtl.top.OUT_LATENCY``).
FRAME_LEAD = 8
#: The camera's idle cycle between two lines (``cosim_tb.v``: one cycle to see ``line_ready``).
CAMERA_GAP = 1
#: OUT takes ``width // lanes`` beats plus this: address, load, drain, done.
OUT_EXTRA = 4


def sweep_levels(cfg: Config) -> int:
    """Constant citizens of the initial sweep (``rtl.engine_datapath.sweep_levels``)."""
    return (cfg.disp_max - cfg.disp_min) // cfg.sweep_step + 1


def sum_tree_stages(n: int) -> int:
    """Registered stages of the segment GA's sum tree of four-input adders over ``n`` values."""
    stages = 0
    while n > 1:
        n = -(-n // 4)
        stages += 1
    return max(stages, 1)


def active_genes(cfg: Config, g: int) -> int:
    """Genes the mutants of generation ``g`` change: those of parity g mod 2."""
    return (cfg.n_genes + 1 - g % 2) // 2


def has_model(cfg: Config) -> bool:
    """The cycle model covers ``cfg``: the segment GA with the initial sweep."""
    # one line engine: several (issue 17, paper mode) share the cameras and the output
    return cfg.algorithm == "segment" and cfg.init_sweep and cfg.engines == 1


def _check_segment(cfg: Config) -> None:
    if cfg.algorithm != "segment":
        raise ValueError(f"the cycle model covers the segment GA, not algorithm {cfg.algorithm!r}")
    if not cfg.init_sweep:
        raise ValueError("the cycle model covers the segment GA with init_sweep")


def generation_cycles(cfg: Config, g: int, seeded: bool) -> int:
    """Cycles of generation ``g`` (MUTANTS, WAIT and UPDATE) of a line, ``seeded`` or not."""
    _check_segment(cfg)
    ii, a = cfg.width // cfg.lanes, active_genes(cfg, g)
    first = 1 if seeded and cfg.seed_prev_line and g < 2 else a + 1
    issue = first + (cfg.population - 2) * max(ii, a + 2)
    return issue + ii + cfg.fitness_depth + 1 + sum_tree_stages(cfg.n_genes) + 2


def line_cycles(cfg: Config, generations: int, seeded: bool) -> int:
    """The engine's ``cycles`` for a line that ran ``generations`` generations (0: it stopped after
    evaluating the elite), ``seeded`` from the line before or not."""
    _check_segment(cfg)
    ii, depth = cfg.width // cfg.lanes, cfg.fitness_depth
    fixed = 1 + (sweep_levels(cfg) * ii + depth + 1) + (ii + depth + 1) + cfg.width // cfg.lanes + OUT_EXTRA
    return fixed + sum(generation_cycles(cfg, g, seeded) for g in range(int(generations)))


def line_cycle_bound(cfg: Config) -> int:
    """The most cycles any line can take: all ``cfg.generations`` generations, unseeded (the slower
    start)."""
    return max(line_cycles(cfg, cfg.generations, s) for s in (False, True))


def frame_lead(cfg: Config) -> int:
    """Cycles of the frame before the first line is matched, besides its ``width`` pixels:
    :data:`FRAME_LEAD`, and with the census codes (``match="census"`` or ``"census_ssd"``,
    :attr:`golden.config.Config.uses_census`) the census blocks' latency behind the smoothers
    (``rtl/census.py``: the last code of a line leaves R + 1 cycles after its last pixel)."""
    return FRAME_LEAD + (cfg.pixel_bits // 2 + 1 if cfg.uses_census else 0)


def camera_line(cfg: Config) -> int:
    """Cycles the cameras take to send one line."""
    return cfg.width + CAMERA_GAP


def frame_cycles(cfg: Config, per_line) -> int:
    """Cycles of a frame whose matched lines took ``per_line`` cycles each (:func:`line_cycles`), in
    processing order, from reset to the last disparity beat (the co-simulation's ``cycles_total``),
    when lines 0, 1, ... are all matched (the cameras never wait on skipped lines): a full frame or
    its top lines."""
    per_line = np.asarray(per_line, dtype=np.int64)
    return int(frame_lead(cfg) + cfg.width + np.maximum(per_line, camera_line(cfg) + 1).sum())


def frame_cycle_bound(cfg: Config, lines=None) -> int:
    """The most cycles any frame can take: every line of ``cfg.height`` matched (``lines`` None or all
    of them, in order), else the selected ``lines`` only. A selection is bounded loosely, as if the
    cameras' lines up to the last selected one and the engine's lines took turns."""
    sel = np.arange(cfg.height) if lines is None else np.asarray(lines, dtype=np.int64).reshape(-1)
    if np.array_equal(sel, np.arange(cfg.height)):
        return frame_cycles(cfg, [line_cycle_bound(cfg)] * cfg.height)
    if not len(sel):
        return 0
    streamed = int(sel.max()) + 1
    return frame_lead(cfg) + cfg.width + streamed * camera_line(cfg) + len(sel) * line_cycle_bound(cfg)


def frame_fps_bound(cfg: Config, clock_hz: float = 100e6) -> float:
    """The guaranteed frame rate at ``clock_hz``: clock / :func:`frame_cycle_bound`."""
    return clock_hz / frame_cycle_bound(cfg)


def cap_for_rate(cfg: Config, fps: float = 30.0, clock_hz: float = 100e6) -> int:
    """The largest generation cap whose frame bound keeps ``fps`` at ``clock_hz`` for ``cfg`` (its own
    ``generations`` ignored); 0 when even a line without generations is too slow. A wider disparity
    range makes the sweep longer and the cap smaller."""
    g = 0
    while frame_cycle_bound(dataclasses.replace(cfg, generations=g + 1)) * fps <= clock_hz:
        g += 1
    return g
