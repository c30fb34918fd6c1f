"""Interface signatures shared by the blocks."""

from __future__ import annotations

from amaranth.hdl import Signal, signed, unsigned
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config

__all__ = ["LINE_READ_LATENCY", "read_register", "citizen_layout", "strobe", "lane_read", "word_read"]

#: Cycles from a line-memory read address to its data (:func:`lane_read`, :func:`word_read`): the
#: block RAM's synchronous read and a register on its output (timing, issue 15: the DP16KD's read data
#: without a register, 4.3 ns clock-to-out, then a long route and the line-pair multiplexer into the
#: census popcount, was the segment board's critical path). The fitness module's ``memory`` stage.
LINE_READ_LATENCY = 2


def read_register(m, data, name: str):
    """``data`` (a block RAM's read data) delayed by ``LINE_READ_LATENCY - 1`` registers without reset,
    so that the RAM's clock-to-out ends at a register beside it, before any multiplexer or logic;
    the line memories' read ports, and the test harnesses that stand in for them."""
    for j in range(LINE_READ_LATENCY - 1):
        q = Signal.like(data, name=f"{name}_q{j}", reset_less=True)
        m.d.sync += q.eq(data)
        data = q
    return data


def citizen_layout(cfg: Config) -> data.ArrayLayout:
    """One citizen: ``n_genes`` signed genes of ``gene_bits`` (disparities at the control points),
    gene 0 in the lowest bits, as the gene bank stores them and the operators exchange them."""
    return data.ArrayLayout(signed(cfg.gene_bits), cfg.n_genes)


def strobe(payload) -> wiring.Signature:
    """A valid-strobed flow without back-pressure (``valid``, ``payload``), seen from the producer.

    Used where the consumer cannot stall the producer: a camera's pixels, a pipeline's results.
    (``amaranth.lib.stream`` with ``always_ready`` would do, but Amaranth 0.5 cannot export its
    constant ``ready`` as a port of a top-level component.)
    """
    return wiring.Signature({"valid": Out(1), "payload": Out(payload)})


def lane_read(cfg: Config, lanes: int) -> wiring.Signature:
    """``lanes`` independent read ports into a line of pixels, seen from the reader.

    ``addr[k]`` (a pixel position 0 .. W-1) in cycle t gives ``data[k]`` in cycle
    t + :data:`LINE_READ_LATENCY` (a block RAM's synchronous read and its output register; a pixel is
    a line-memory word of ``cfg.word_bits``). The "Left" line
    memory (the paper's I_l) serves the fitness module through it.
    """
    return wiring.Signature({
        "addr": Out(data.ArrayLayout(unsigned(cfg.x_bits), lanes)),
        "data": In(data.ArrayLayout(unsigned(cfg.word_bits), lanes)),
    })


def word_read(cfg: Config, lanes: int) -> wiring.Signature:
    """One read port returning ``lanes`` consecutive pixels, seen from the reader.

    ``addr`` = k in cycle t gives pixels ``k * lanes .. k * lanes + lanes - 1`` (``data[r]`` is
    pixel ``k * lanes + r``) in cycle t + :data:`LINE_READ_LATENCY`. The "Right" line memory (the
    paper's I_r) serves the fitness module through it.
    """
    return wiring.Signature({
        "addr": Out(unsigned(max(1, (cfg.width // lanes - 1).bit_length()))),
        "data": In(data.ArrayLayout(unsigned(cfg.word_bits), lanes)),
    })
