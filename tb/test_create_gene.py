"""CreateGene (rtl/operators.py) against golden.ga.create, on Verilator and Icarus."""

from __future__ import annotations

import numpy as np
import pytest

from common import SIMULATORS, Clocked, env_config, env_seed, mismatch, run_block
from golden.config import Config, preset
from golden.ga import create

try:
    import cocotb
    from cocotb.triggers import ReadOnly, RisingEdge
except ImportError:  # pragma: no cover
    cocotb = None


async def _create(dut, tb, stream, rng, gap, corrupt=False, count=6):
    """Create ``count`` citizens from ``stream``; bytes offered with probability 1 - gap."""
    cfg = env_config()
    n = cfg.n_genes
    pos = 0
    for c in range(count):
        dut.start.value = 1
        await RisingEdge(dut.clk)
        dut.start.value = 0
        got = None
        for _ in range(20 * n + 50):
            offer = rng.random() >= gap and pos < len(stream)
            dut.rnd__valid.value = int(offer)
            dut.rnd__value.value = int(stream[pos]) if offer else int(rng.integers(0, 256))
            await ReadOnly()
            taken = int(dut.rnd__take.value)
            assert not taken or offer, "took a byte that was not offered"
            if int(dut.o__valid.value):
                got = [int(v) for v in _genes(dut, cfg)]
                break
            await RisingEdge(dut.clk)
            pos += taken
        assert got is not None, f"citizen {c} not created within {20 * n + 50} cycles"
        expected = create(stream[c * n:(c + 1) * n], cfg).tolist()
        if corrupt and c == 2:
            expected[5] += 1
        msg = mismatch(f"citizen {c} genes", got, expected)
        assert msg is None, msg
        assert pos == (c + 1) * n, f"citizen {c}: {pos} bytes taken, expected {(c + 1) * n}"
        await RisingEdge(dut.clk)
        dut.rnd__valid.value = 0


def _genes(dut, cfg):
    bits = int(dut.o__payload.value)
    w = cfg.gene_bits
    out = []
    for g in range(cfg.n_genes):
        v = (bits >> (g * w)) & ((1 << w) - 1)
        out.append(v - (1 << w) if v >> (w - 1) else v)
    return out


async def _setup(dut):
    tb = Clocked(dut)
    dut.start.value = 0
    dut.rnd__valid.value = 0
    dut.rnd__value.value = 0
    await tb.reset()
    return tb


if cocotb:

    @cocotb.test(timeout_time=5, timeout_unit="ms")
    async def check_back_to_back_bytes(dut):
        """Bytes on every cycle: one gene per cycle, every byte value including 0x00, 0x7F, 0x80, 0xFF."""
        tb = await _setup(dut)
        rng = np.random.default_rng(env_seed())
        n = env_config().n_genes
        stream = np.concatenate([np.arange(256), rng.integers(0, 256, 8 * n)]).astype(np.uint8)
        await _create(dut, tb, stream, rng, gap=0.0, count=(256 + 8 * n) // n)

    @cocotb.test(timeout_time=5, timeout_unit="ms")
    async def check_fifo_stalls(dut):
        """The FIFO runs dry at random (60 % of cycles): the citizen is unchanged, only later."""
        tb = await _setup(dut)
        rng = np.random.default_rng(env_seed() + 1)
        stream = rng.integers(0, 256, 6 * env_config().n_genes).astype(np.uint8)
        await _create(dut, tb, stream, rng, gap=0.6)

    @cocotb.test(timeout_time=5, timeout_unit="ms")
    async def check_reset_mid_citizen(dut):
        """Reset halfway through a citizen abandons it; the next one starts from gene 0."""
        tb = await _setup(dut)
        rng = np.random.default_rng(env_seed() + 2)
        dut.start.value = 1
        await RisingEdge(dut.clk)
        dut.start.value = 0
        dut.rnd__valid.value = 1
        for _ in range(5):
            await RisingEdge(dut.clk)
        dut.rnd__valid.value = 0
        await tb.reset()
        await ReadOnly()
        assert not int(dut.busy.value) and not int(dut.o__valid.value)
        await RisingEdge(dut.clk)
        stream = rng.integers(0, 256, 2 * env_config().n_genes).astype(np.uint8)
        await _create(dut, tb, stream, rng, gap=0.2, count=2)

    @cocotb.test(timeout_time=5, timeout_unit="ms", expect_fail=True)
    async def check_checker_fails(dut):
        """A deliberately wrong expected gene must fail the check."""
        tb = await _setup(dut)
        rng = np.random.default_rng(env_seed() + 3)
        stream = rng.integers(0, 256, 6 * env_config().n_genes).astype(np.uint8)
        await _create(dut, tb, stream, rng, gap=0.1, corrupt=True)


# the paper configuration on both simulators; the others on Icarus, which builds in a second
@pytest.mark.parametrize("sim,cfg_name", [(s, "paper") for s in SIMULATORS] + [("icarus", "narrow")])
def test_create_gene(sim, cfg_name, request):
    from rtl.operators import CreateGene

    cfg = preset("paper") if cfg_name == "paper" else Config(width=200, disp_min=-20, disp_max=40)
    run_block(sim, request, CreateGene(cfg), "create_gene", "test_create_gene", cfg)
