"""Control (rtl/control.py) against the golden control table and the golden GA's paths."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from common import SIMULATORS, Clocked, env_seed, pack, run_block, unpack
from golden.config import preset
from golden.control import CONDITIONS, STATES, exit_conditions, expected_path, next_state

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge
except ImportError:  # pragma: no cover
    cocotb = None


@functools.cache
def _layouts():
    """The state and condition layouts, made once: the testbench reads and drives them every cycle."""
    from rtl.control import condition_layout, state_layout

    return state_layout(), condition_layout()


def _state(dut):
    bits = unpack(_layouts()[0], int(dut.state.value))
    on = [s for s in STATES if bits[s]]
    assert len(on) == 1, f"state not one-hot: {on}"
    return on[0]


async def _drive(dut, values):
    await FallingEdge(dut.clk)
    dut.cond.value = pack(_layouts()[1], **{k: int(v) for k, v in values.items()})


if cocotb:

    @cocotb.test(timeout_time=50, timeout_unit="ms")
    async def check_random_conditions(dut):
        """Random condition bits for thousands of cycles, with resets: the state follows
        golden.control.next_state and is one-hot in every cycle."""
        tb = Clocked(dut)
        rng = np.random.default_rng(env_seed())
        dut.cond.value = 0
        await tb.reset()
        state = "IDLE"
        for cycle in range(6000):
            values = {c: bool(rng.random() < 0.3) for c in CONDITIONS}
            await _drive(dut, values)
            reset = rng.random() < 0.002
            dut.rst.value = int(reset)
            await RisingEdge(dut.clk)
            await ReadOnly()
            got = _state(dut)
            expected = "IDLE" if reset else next_state(state, values)
            assert got == expected, f"cycle {cycle}: {state} with {values} went to {got}, not {expected}"
            state = got

    async def _replay(dut, mode, corrupt=False):
        from accuracy.io import demo_pair
        from golden.frame import matcher_lines
        from golden.ga import match_lines

        cfg = preset(mode)
        tb = Clocked(dut)
        rng = np.random.default_rng(env_seed())
        dut.cond.value = 0
        await tb.reset()
        left, right, _, _ = demo_pair(cfg)
        il, ir = matcher_lines(left, right, cfg)
        const = {"paper": cfg.algorithm == "paper", "sweep": cfg.init_sweep}
        for y in (120, 330):
            res = match_lines(il[y:y + 1], ir[y:y + 1], cfg, env_seed(), [y], trace=True)
            path = expected_path(res, 0, cfg, collapse=False)
            seen = ["IDLE"]
            for step, (s, t) in enumerate(zip(path, path[1:])):
                hold = {c: False for c in CONDITIONS} | const
                if next_state(s, hold) == s:  # the state can wait for its datapath
                    for _ in range(int(rng.integers(0, 3))):
                        await _drive(dut, hold)
                        await RisingEdge(dut.clk)
                        await ReadOnly()
                        assert _state(dut) == s, f"{s} did not hold"
                await _drive(dut, exit_conditions(s, t, const))
                await RisingEdge(dut.clk)
                await ReadOnly()
                got = _state(dut)
                if corrupt and step == len(path) // 2:  # expect the wrong state once
                    t = "INSERT" if t != "INSERT" else "CROSS"
                assert got == t, f"line {y}: step {step} of the golden path: {s} went to {got}, not {t}"
                seen.append(got)
            dut._log.info(f"{mode} line {y}: {len(path)} steps of the golden path")

    @cocotb.test(timeout_time=200, timeout_unit="ms")
    async def check_paper_path(dut):
        """The paper GA's path through the states for real lines (every select, crossover,
        mutation and insertion the golden trace shows)."""
        await _replay(dut, "paper")

    @cocotb.test(timeout_time=200, timeout_unit="ms")
    async def check_segment_path(dut):
        """The segment GA's path: sweep, base, then mutants / wait / update per generation."""
        await _replay(dut, "segment")

    @cocotb.test(timeout_time=200, timeout_unit="ms", expect_fail=True)
    async def check_wrong_path_fails(dut):
        """Expecting one wrong state halfway along the golden path must fail the check."""
        await _replay(dut, "paper", corrupt=True)


@pytest.mark.parametrize("sim", SIMULATORS)
def test_control(sim, request):
    from rtl.control import Control

    run_block(sim, request, Control(), "control", "test_control", preset("paper"))

