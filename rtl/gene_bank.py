"""The gene BRAM bank of figure 7 (section 3.3): every citizen's genes in parallel block RAMs."""

from __future__ import annotations

from amaranth.hdl import Module, Mux, unsigned
from amaranth.lib import memory, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config

from .common import citizen_layout

__all__ = ["GENES_PER_RAM", "GeneBank"]

#: Genes per block RAM word: "four parallel block RAMs of 8 genes x 8 bits" (section 3.3).
GENES_PER_RAM = 8

# Yosys would put a memory of ten words in LUT RAM by its own cost estimate; the paper uses block RAM.
_BLOCK_RAM = {"ram_style": "block"}


class GeneBank(wiring.Component):
    """``depth`` citizens of ``n_genes`` genes, one whole citizen read and written per cycle.

    Storage: ``ceil(n_genes / 8)`` block RAMs side by side, RAM b holding genes 8b .. 8b + 7 of every
    citizen (64-bit words for the paper's 8-bit genes), all at the same address, so one access
    reaches all genes of a citizen. On a Virtex-4 each 64-bit RAM takes two RAMB16s: their ports are
    at most 36 bits wide.

    Write: in a cycle with ``w_en``, gene g of citizen ``addr_in`` becomes ``w_data[g]`` where
    ``w_mask[g]`` is set; genes with a clear mask bit keep their value (the segment GA rewrites single
    genes).

    Read: ``addr_out`` = ``rnd10`` if ``sel_random`` else ``c_addr_in`` (figure 7's 2:1 multiplexer:
    a random citizen from the Rnd10 register, or a specific one), and ``r_data`` in the next cycle is
    citizen ``addr_out``. Latency 1, one read and one write per cycle, at any addresses below ``depth``.

    Read during write (the same citizen read and written in one cycle): write-first, the read returns
    the genes as they are after the write (the masked genes new, the others old). A block RAM
    cannot pass the data written on one port to a read on its other port in the same cycle, so this
    is a bypass in the fabric: a comparison of the two addresses and a register of the genes written.

    Contents: all genes are 0 after configuration; reset does not change the contents (block RAM)
    nor ``r_data``, which always shows the last citizen read.

    Parameters
    ----------
    cfg : Config
        Genes per citizen and their width.
    depth : int, keyword-only
        Citizens held (default ``cfg.population``); at least the population, which Rnd10 spans.
    """

    def __init__(self, cfg: Config, *, depth: int | None = None):
        if not isinstance(cfg, Config):
            raise TypeError(f"cfg must be a golden.config.Config, not {cfg!r}")
        depth = cfg.population if depth is None else depth
        if not isinstance(depth, int) or isinstance(depth, bool) or depth < cfg.population:
            raise ValueError(f"depth must be an integer of at least the population {cfg.population} "
                             f"(Rnd10 addresses any citizen), not {depth!r}")
        self._cfg, self._depth = cfg, depth
        layout = citizen_layout(cfg)
        super().__init__({
            "addr_in": In(range(depth)),
            "w_data": In(layout),
            "w_mask": In(cfg.n_genes),
            "w_en": In(1),
            "c_addr_in": In(range(depth)),
            "rnd10": In(range(depth)),
            "sel_random": In(1),
            "addr_out": Out(range(depth)),
            "r_data": Out(layout),
        })

    @property
    def depth(self) -> int:
        return self._depth

    @property
    def rams(self) -> int:
        return -(-self._cfg.n_genes // GENES_PER_RAM)

    def elaborate(self, platform):
        m = Module()
        cfg, gb = self._cfg, self._cfg.gene_bits
        m.d.comb += self.addr_out.eq(Mux(self.sel_random, self.rnd10, self.c_addr_in))
        w_bits, r_bits = self.w_data.as_value(), self.r_data.as_value()
        for b in range(self.rams):
            lo, hi = b * GENES_PER_RAM, min(cfg.n_genes, (b + 1) * GENES_PER_RAM)
            mem = memory.Memory(shape=unsigned((hi - lo) * gb), depth=self._depth, init=[],
                                attrs=_BLOCK_RAM)
            m.submodules[f"ram{b}"] = mem
            wp = mem.write_port(granularity=gb)
            rp = mem.read_port(transparent_for=(wp,))
            m.d.comb += [
                wp.addr.eq(self.addr_in),
                wp.data.eq(w_bits[lo * gb:hi * gb]),
                wp.en.eq(self.w_mask[lo:hi] & self.w_en.replicate(hi - lo)),
                rp.addr.eq(self.addr_out),
                r_bits[lo * gb:hi * gb].eq(rp.data),
            ]
        return m
