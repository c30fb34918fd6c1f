"""Mutation (rtl/operators.py) against golden.ga.mutate and golden.ga.step, on Verilator and Icarus."""

from __future__ import annotations

import numpy as np
import pytest
from test_crossover import (
    OPERATOR_CASES,
    _stream,
    citizens,
    operator_cfg,
    operator_setup,
    pack_citizen,
    unpack_citizen,
)

from common import env_config, env_seed, mismatch, run_block
from golden.ga import mutate, step

try:
    import cocotb
    from cocotb.triggers import ReadOnly, Timer
except ImportError:  # pragma: no cover
    cocotb = None


async def _replace(dut, corrupt=False):
    cfg, rng = await operator_setup(dut)
    n = cfg.n_genes
    items = []
    for k, c in enumerate(citizens(rng, cfg, 40)):
        pos = [0, n - 1, int(rng.integers(0, n))][k % 3]
        raw = [0, 255, 127, 128, int(rng.integers(0, 256))][k % 5]
        items.append((c, pos, raw, f"pos {pos} byte {raw}"))

    def drive(item):
        dut.source.value = pack_citizen(item[0], cfg)
        dut.pos.value = item[1]
        dut.raw.value = item[2]

    await _stream(dut, items, drive, lambda: unpack_citizen(dut.child.value, cfg),
                  lambda it: mutate(it[0], it[1], it[2], cfg), "mutation", corrupt)


if cocotb:

    @cocotb.test(timeout_time=5, timeout_unit="ms")
    async def check_replace(dut):
        """Replace mutation: random and extreme citizens, positions 0, n-1, bytes 0, 127, 128, 255."""
        await _replace(dut)

    @cocotb.test(timeout_time=5, timeout_unit="ms")
    async def check_step_every_gene_and_byte(dut):
        """Step mutation: every byte on genes at both limits, the middle and random genes."""
        cfg = env_config()
        rng = np.random.default_rng(env_seed() + 1)
        genes = [cfg.disp_min, cfg.disp_max, (cfg.disp_min + cfg.disp_max) // 2]
        genes += rng.integers(cfg.disp_min, cfg.disp_max + 1, 4).tolist()
        for g in genes:
            got, exp = [], []
            for raw in range(256):
                dut.gene.value = int(g)
                dut.step_raw.value = raw
                await Timer(1, unit="ns")
                await ReadOnly()
                got.append(dut.stepped.value.to_signed())
                exp.append(int(step(np.array([g]), np.array([raw]), cfg)[0]))
                await Timer(1, unit="ns")
            msg = mismatch(f"step of gene {g}", got, exp)
            assert msg is None, msg

    @cocotb.test(timeout_time=5, timeout_unit="ms", expect_fail=True)
    async def check_replace_checker_fails(dut):
        """A deliberately wrong expected child must fail the check."""
        await _replace(dut, corrupt=True)


@pytest.mark.parametrize("sim,cfg_name", OPERATOR_CASES)  # on both simulators (see test_crossover)
def test_mutation(sim, cfg_name, request):
    from rtl.operators import Mutation

    cfg = operator_cfg(cfg_name)
    run_block(sim, request, Mutation(cfg), "mutation", "test_mutation", cfg)
