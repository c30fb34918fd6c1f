"""GeneBank (rtl/gene_bank.py), on Verilator and Icarus.

The scoreboard checks every cycle against a reference bank that applies the block's contract: the
read address is ``rnd10`` when ``sel_random`` else ``c_addr_in`` (seen on ``addr_out`` in the same
cycle), ``r_data`` in the next cycle is that citizen after the cycle's write (write-first), and a
write changes only the genes whose ``w_mask`` bit is set. A monitored cycle is the transaction
``(addr_out, *r_data, w_en, addr_in, *w_mask, *w_data, c_addr_in, rnd10, sel_random)``: outputs
first, so a mismatch at index 0 is the address multiplexer and at index 1 + g gene g.
"""

from __future__ import annotations

import numpy as np
import pytest

from common import SIMULATORS, BlockTB, checked_scoreboard, env_json, run_block, unpack
from golden.config import Config
from rtl.common import citizen_layout
from rtl.gene_bank import GeneBank

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly
    from cocotb_bus.monitors import Monitor
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None


class GeneBankModel:
    """``depth`` citizens of ``n_genes`` signed genes, written and read as the docstring says."""

    def __init__(self, depth: int, n_genes: int):
        self.mem = np.zeros((depth, n_genes), dtype=np.int64)

    def step(self, w_en, addr_in, w_mask, w_data, read_addr):
        if w_en:
            sel = np.asarray(w_mask, dtype=bool)
            self.mem[addr_in, sel] = np.asarray(w_data)[sel]
        return [int(v) for v in self.mem[read_addr]]


# ---- cocotb side ----------------------------------------------------------------------------
class _BankMonitor(Monitor if cocotb else object):
    def __init__(self, bench):
        self.bench = bench
        self.name = "gene bank"
        self.prev = None
        super().__init__()

    async def _monitor_recv(self):
        b, dut = self.bench, self.bench.dut
        while True:
            await FallingEdge(dut.clk)
            await ReadOnly()
            if self.prev is not None:
                addr_out, inputs = self.prev
                self._recv((addr_out, *b.genes(int(dut.r_data.value)), *inputs))
            self.prev = None
            if b.armed and not int(dut.rst.value):  # the contents survive a reset; reads go on
                mask = int(dut.w_mask.value)
                inputs = (int(dut.w_en.value), int(dut.addr_in.value),
                          *[(mask >> g) & 1 for g in range(b.n)], *b.genes(int(dut.w_data.value)),
                          int(dut.c_addr_in.value), int(dut.rnd10.value), int(dut.sel_random.value))
                self.prev = (int(dut.addr_out.value), inputs)


class GeneBankTB(BlockTB):
    """Clock, reset, the write and read driver (:meth:`cycle`, :meth:`random_cycles`), the cycle
    monitor and its scoreboard against :class:`GeneBankModel`."""

    def __init__(self, dut, corrupt=False):
        super().__init__(dut)
        cfg = self.cfg
        self.depth = int(env_json("GENE_BANK_DEPTH"))
        self.n = cfg.n_genes
        self.layout = citizen_layout(cfg)
        self.lo, self.hi = -(1 << (cfg.gene_bits - 1)), (1 << (cfg.gene_bits - 1)) - 1
        self.idle_inputs()
        self.model = GeneBankModel(self.depth, self.n)
        self.armed = False
        self.corrupt_at = 500 if corrupt else None
        self.checked = 0
        self.mon = _BankMonitor(self)
        self.board = checked_scoreboard(dut, "gene bank cycle")
        self.board.add_interface(self.mon, self.expect)

    def genes(self, bits: int) -> list[int]:
        fields = unpack(self.layout, bits)
        return [fields[g] for g in range(self.n)]

    def pack_genes(self, genes) -> int:
        return self.layout.const([int(g) for g in genes]).as_bits()

    def expect(self, got):
        inputs = got[1 + self.n:]
        w_en, addr_in = inputs[0], inputs[1]
        w_mask = inputs[2:2 + self.n]
        w_data = inputs[2 + self.n:2 + 2 * self.n]
        c_addr_in, rnd10, sel_random = inputs[2 + 2 * self.n:]
        read_addr = rnd10 if sel_random else c_addr_in
        data = self.model.step(w_en, addr_in, w_mask, w_data, read_addr)
        exp = (read_addr, *data, *inputs)
        self.checked += 1
        if self.checked == self.corrupt_at:
            exp = (exp[0], exp[1] + 1 if exp[1] < self.hi else exp[1] - 1, *exp[2:])
        return exp

    def idle_inputs(self):
        for name in ("w_en", "addr_in", "w_mask", "w_data", "c_addr_in", "rnd10", "sel_random"):
            getattr(self.dut, name).value = 0

    async def start(self):
        """Reset, then read every citizen (left by an earlier test) as the model's start."""
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        await self.reset()
        for c in range(self.depth + 1):
            await FallingEdge(self.dut.clk)
            self.dut.c_addr_in.value = min(c, self.depth - 1)
            if c:
                await ReadOnly()
                self.model.mem[c - 1] = self.genes(int(self.dut.r_data.value))
        self.armed = True

    async def cycle(self, write=None, read=(0, 0, 0)):
        """One cycle: ``write`` = (addr_in, genes, mask bits) or None; ``read`` = (c_addr_in, rnd10,
        sel_random)."""
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        if write is not None:
            addr, genes, mask = write
            self.dut.w_en.value = 1
            self.dut.addr_in.value = int(addr)
            self.dut.w_data.value = self.pack_genes(genes)
            self.dut.w_mask.value = sum(int(bool(m)) << g for g, m in enumerate(mask))
        c_addr, rnd10, sel = read
        self.dut.c_addr_in.value, self.dut.rnd10.value = int(c_addr), int(rnd10)
        self.dut.sel_random.value = int(sel)

    def random_genes(self):
        genes = self.rng.integers(self.lo, self.hi + 1, self.n)
        extremes = self.rng.random(self.n) < 0.2
        genes[extremes] = self.rng.choice([self.lo, self.hi, 0, -1], int(extremes.sum()))
        return genes

    def random_mask(self):
        r = self.rng.random()
        if r < 0.3:
            return np.ones(self.n, dtype=int)
        if r < 0.6:
            m = np.zeros(self.n, dtype=int)
            m[self.rng.integers(0, self.n)] = 1
            return m
        return self.rng.integers(0, 2, self.n)

    async def random_cycles(self, n, p_write=0.5, p_same=0.3):
        for _ in range(n):
            write = None
            waddr = int(self.rng.integers(0, self.depth))
            if self.rng.random() < p_write:
                write = (waddr, self.random_genes(), self.random_mask())
            raddr = waddr if self.rng.random() < p_same else int(self.rng.integers(0, self.depth))
            other = int(self.rng.integers(0, self.depth))
            sel = int(self.rng.random() < 0.5)
            read = (other, raddr, 1) if sel else (raddr, other, 0)
            await self.cycle(write, read)

    async def finish(self):
        await self.cycle()
        await self.cycle()
        assert self.checked > 0, "the scoreboard saw no cycle"
        self.board.result  # noqa: B018 - raises on recorded errors


async def _random(dut, corrupt=False):
    b = GeneBankTB(dut, corrupt=corrupt)
    await b.start()
    await b.random_cycles(1500)
    await b.finish()


if cocotb:

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_random(dut):
        """Random writes (whole citizens, single genes, random masks; genes -128, 127, 0, -1 often)
        and reads through either multiplexer input, a third of them of the citizen being written."""
        await _random(dut)

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_directed(dut):
        """Every citizen written whole, then read back by c_addr_in and by rnd10; a chain of
        single-gene writes to one citizen on consecutive cycles, read in each of them (write-first);
        a masked write read in its own cycle shows new and old genes side by side."""
        b = GeneBankTB(dut)
        await b.start()
        ones = np.ones(b.n, dtype=int)
        for c in range(b.depth):
            await b.cycle((c, [((c * 37 + g * 11) % 256) + b.lo for g in range(b.n)], ones), (c, 0, 0))
        for c in range(b.depth):
            await b.cycle(None, (c, 0, 0))
            await b.cycle(None, (0, b.depth - 1 - c, 1))
        target = b.depth // 2
        for g in range(b.n):
            mask = np.zeros(b.n, dtype=int)
            mask[g] = 1
            await b.cycle((target, [b.hi if g % 2 else b.lo] * b.n, mask), (target, 0, 0))
        half = np.arange(b.n) % 2
        await b.cycle((target, [0] * b.n, half), (0, target, 1))
        await b.cycle(None, (target, 0, 0))
        await b.finish()
        assert list(b.model.mem[target]) == [0 if g % 2 else b.lo for g in range(b.n)]

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_reset_mid_work(dut):
        """Reset in the middle of random traffic: the contents stay, the bank works on at once."""
        b = GeneBankTB(dut)
        await b.start()
        await b.random_cycles(200)
        await FallingEdge(dut.clk)
        b.idle_inputs()
        await b.reset()
        await b.random_cycles(200)
        for c in range(b.depth):
            await b.cycle(None, (c, 0, 0))
        await b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one gene of one cycle) must fail the scoreboard."""
        await _random(dut, corrupt=True)


# ---- pytest side ----------------------------------------------------------------------------
@pytest.mark.parametrize("sim", SIMULATORS)
def test_gene_bank(sim, request):
    cfg = Config()
    bank = GeneBank(cfg)
    run_block(sim, request, bank, "gene_bank", "test_gene_bank", cfg, GENE_BANK_DEPTH=bank.depth)


def test_gene_bank_refuses_bad_parameters():
    cfg = Config()
    assert GeneBank(cfg).depth == cfg.population and GeneBank(cfg).rams == 4
    assert GeneBank(cfg, depth=16).depth == 16
    for bad in (9, 0, "10", True):
        with pytest.raises(ValueError, match=r"^depth must be an integer of at least the population 10 "
                                             rf"\(Rnd10 addresses any citizen\), not {bad!r}$"):
            GeneBank(cfg, depth=bad)
    with pytest.raises(TypeError, match=r"^cfg must be a golden.config.Config, not None$"):
        GeneBank(None)
