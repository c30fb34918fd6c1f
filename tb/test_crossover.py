"""Crossover (rtl/operators.py) against golden.ga, on Verilator and Icarus."""

from __future__ import annotations

import numpy as np
import pytest

from common import SIMULATORS, Clocked, env_config, env_seed, mismatch, run_block
from golden.config import Config, preset
from golden.ga import crossover

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge
except ImportError:  # pragma: no cover
    cocotb = None


def pack_citizen(genes, cfg) -> int:
    w = cfg.gene_bits
    return sum((int(g) & ((1 << w) - 1)) << (k * w) for k, g in enumerate(genes))


def unpack_citizen(bits, cfg):
    w = cfg.gene_bits
    out = []
    for k in range(cfg.n_genes):
        v = (int(bits) >> (k * w)) & ((1 << w) - 1)
        out.append(v - (1 << w) if v >> (w - 1) else v)
    return out


def citizens(rng, cfg, count):
    """Random citizens in the disparity limit, and the extremes."""
    lo, hi = cfg.disp_min, cfg.disp_max
    out = [np.full(cfg.n_genes, lo), np.full(cfg.n_genes, hi), np.tile([lo, hi], cfg.n_genes)[:cfg.n_genes]]
    out += [rng.integers(lo, hi + 1, cfg.n_genes) for _ in range(count)]
    return out


async def _stream(dut, items, drive, read, expect, what, corrupt=False):
    """Present one item per cycle (on falling edges) and check each output one cycle later."""
    for k, item in enumerate(items):
        await FallingEdge(dut.clk)
        drive(item)
        dut.valid.value = 1
        await RisingEdge(dut.clk)
        await ReadOnly()
        assert int(dut.child_valid.value), f"{what} {k}: child_valid low"
        exp = list(expect(item))
        if corrupt and k == 3:
            exp[0] += 1
        msg = mismatch(f"{what} {k} ({item[-1]})", read(), exp)
        assert msg is None, msg
    await FallingEdge(dut.clk)
    dut.valid.value = 0
    await RisingEdge(dut.clk)
    await ReadOnly()
    assert not int(dut.child_valid.value), f"{what}: child_valid without input"


async def operator_setup(dut):
    """Reset an operator with its input idle; return the configuration and the seeded generator."""
    cfg = env_config()
    rng = np.random.default_rng(env_seed())
    dut.valid.value = 0
    await Clocked(dut).reset()
    return cfg, rng


async def _crossover(dut, corrupt=False):
    cfg, rng = await operator_setup(dut)
    n = cfg.n_genes
    cs = citizens(rng, cfg, 40)
    items = []
    for k in range(len(cs)):
        start = [0, n - 1, int(rng.integers(0, n))][k % 3]
        items.append((cs[k], cs[(k * 7 + 1) % len(cs)], start, f"start {start}"))

    def drive(item):
        own, partner, start, _ = item
        dut.own.value = pack_citizen(own, cfg)
        dut.partner.value = pack_citizen(partner, cfg)
        dut.start.value = start

    await _stream(dut, items, drive, lambda: unpack_citizen(dut.child.value, cfg),
                  lambda it: crossover(it[0], it[1], it[2]), "crossover", corrupt)


if cocotb:

    @cocotb.test(timeout_time=5, timeout_unit="ms")
    async def check_crossover(dut):
        """Random and extreme citizens, start genes 0, n-1 and random, one per cycle."""
        await _crossover(dut)

    @cocotb.test(timeout_time=5, timeout_unit="ms", expect_fail=True)
    async def check_crossover_checker_fails(dut):
        """A deliberately wrong expected child must fail the check."""
        await _crossover(dut, corrupt=True)


#: the paper configuration on both simulators; a signed disparity limit on Icarus, which builds in a second
OPERATOR_CASES = [(s, "paper") for s in SIMULATORS] + [("icarus", "signed")]


def operator_cfg(name: str) -> Config:
    return preset("paper") if name == "paper" else Config(width=200, disp_min=-30, disp_max=60)


@pytest.mark.parametrize("sim,cfg_name", OPERATOR_CASES)
def test_crossover(sim, cfg_name, request):
    from rtl.operators import Crossover

    cfg = operator_cfg(cfg_name)
    run_block(sim, request, Crossover(cfg), "crossover", "test_crossover", cfg)

