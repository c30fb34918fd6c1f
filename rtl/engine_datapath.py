"""What the parts of the scan-line engine share: the blocks they drive and the registers of a line.

:class:`rtl.line_engine.LineEngine` instantiates the blocks (random source, gene bank, fitness module,
create-gene, control unit), builds one :class:`EngineDatapath` around them and hands it to the GA
variant (:class:`rtl.paper_ga.PaperGA` or :class:`rtl.segment_ga.SegmentGA`) and to its own output
stage. The datapath is a namespace, not hardware: its registers and wires elaborate into the engine's
module.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from amaranth.hdl import Signal, Value

from golden.config import Config

from .common import citizen_layout

__all__ = ["FIRST_STEP", "CreateStep", "sweep_levels", "EngineDatapath"]

#: Every control state begins at sub-step 0 of :attr:`EngineDatapath.step`; whoever leaves a state
#: for one that counts steps sets it back to this.
FIRST_STEP = 0


class CreateStep(enum.IntEnum):
    """Sub-steps of a state that asks create-gene for one citizen (paper INSERT, segment BASECREATE)."""

    START = 0  #: pulse create-gene's ``start``
    WAIT = 1   #: wait for its citizen on ``o``


def sweep_levels(cfg: Config) -> int:
    """Constant citizens of the segment GA's initial sweep: every ``sweep_step``-th disparity level."""
    return (cfg.disp_max - cfg.disp_min) // cfg.sweep_step + 1


@dataclass(eq=False)
class EngineDatapath:
    """The blocks of the engine and the registers and wires both GA variants and the output use.

    Blocks (submodules of the engine, shared by every part)
        ``state`` and ``cond`` are the control unit's one-hot state and its condition inputs;
        ``rng`` (:class:`rtl.rng.RandomSource`), ``bank`` (:class:`rtl.gene_bank.GeneBank`), ``fit``
        (:class:`rtl.fitness.Fitness`) and ``create`` (:class:`rtl.operators.CreateGene`).

    Round counters (cleared by ``start``)
        ``issued`` counts the citizens of the round the fitness module has accepted, ``collected``
        those whose cost has come out; ``gen`` counts finished generations; ``step`` is the sub-step
        inside the current state (each part names its steps with an :class:`enum.IntEnum`).

    The line's result
        ``best`` and ``best_cost``: the best citizen and its cost (the segment GA's elite, which
        survives into the next line as its seed); ``seeded``: this line starts from that seed.

    Wires with one driver per cycle (combinational, default 0)
        ``rd_addr`` is the gene bank's read address (C_Addr_In), ``rd_q`` the address ``r_data``
        belongs to (registered here); ``fit_genes``, ``fit_tag`` and ``fit_valid`` drive the fitness
        module's input, ``accept`` is its handshake; ``take256`` .. ``take10`` take a Rnd register
        (create-gene takes Rnd256 by itself as well); ``op_done`` ends CROSS, MUTATE, INSERT and
        UPDATE.

    The signals are anonymous in the netlist (Amaranth's default ``$signal``), as they were before
    the engine was split into parts: naming them would rename wires of the generated Verilog.
    """

    cfg: Config
    state: Value
    cond: Value
    rng: object
    bank: object
    fit: object
    create: object
    issued: Signal
    collected: Signal
    gen: Signal
    step: Signal
    best: Signal
    best_cost: Signal
    seeded: Signal
    rd_addr: Signal
    rd_q: Signal
    fit_genes: Signal
    fit_tag: Signal
    fit_valid: Signal
    take256: Signal
    take100: Signal
    take32: Signal
    take10: Signal
    op_done: Signal
    accept: Value

    @classmethod
    def build(cls, cfg: Config, *, tag_bits: int, ctl, rng, bank, fit, create) -> EngineDatapath:
        """The registers and wires for ``cfg`` around the engine's blocks (``ctl`` the control unit)."""
        p_count = cfg.population
        rounds = range(max(p_count, sweep_levels(cfg)) + 1)
        return cls(
            cfg=cfg, state=ctl.state, cond=ctl.cond, rng=rng, bank=bank, fit=fit, create=create,
            issued=Signal(rounds), collected=Signal(rounds), gen=Signal(range(cfg.generations + 1)),
            step=Signal(range(8)), best=Signal(citizen_layout(cfg)), best_cost=Signal(cfg.cost_bits),
            seeded=Signal(), rd_addr=Signal(range(p_count)), rd_q=Signal(range(p_count)),
            fit_genes=Signal(citizen_layout(cfg)), fit_tag=Signal(tag_bits), fit_valid=Signal(),
            take256=Signal(), take100=Signal(), take32=Signal(), take10=Signal(), op_done=Signal(),
            accept=fit.i.valid & fit.i.ready,
        )
