"""Random initial state: every block gives the same results after reset, whatever it powered up in.

The Amaranth Verilog loses its registers' initial values (:func:`sim.hdl.strip_initial_values`):
Icarus starts every register at X, Verilator (``--x-assign unique --x-initial unique``) at random
values, seeded with ``+verilator+seed+N +verilator+rand+reset+2`` (three seeds here). Each block's
own cocotb checks then run unchanged: they reset first and compare with the golden model bit for
bit. The random source (all its checks), the fitness module (random lines) and the line engine (a
real scan line of the segment GA, small configuration, and its reset mid-line) are covered.

A reset-less register shows that the power-up state really is random (Verilator) or X (Icarus), so
the other tests are not vacuous.
"""

from __future__ import annotations

import os

import pytest
from amaranth.hdl import Module, Signal
from amaranth.lib import wiring
from amaranth.lib.wiring import Out
from test_fitness import FitnessHarness
from test_line_engine import engine_cfg, harness

from common import run_block
from golden.config import Config
from rtl.rng import RandomSource

try:
    import cocotb
    from cocotb.triggers import Timer
except ImportError:  # pragma: no cover
    cocotb = None

SEEDS = (1, 2, 3)


class PowerUp(wiring.Component):
    """One reset-less register with an initial value of 0x5A: what it shows before any clock edge is
    the simulator's power-up state."""

    def __init__(self):
        super().__init__({"o": Out(8)})

    def elaborate(self, platform):
        m = Module()
        r = Signal(8, init=0x5A, reset_less=True)
        m.d.sync += r.eq(r + 1)
        m.d.comb += self.o.eq(r)
        return m


if cocotb:

    @cocotb.test(timeout_time=1, timeout_unit="ms")
    async def check_power_up(dut):
        """Write the power-up value of ``o`` (or ``x``) to POWER_UP_FILE."""
        dut.rst.value = 0
        await Timer(1, unit="ns")
        v = dut.o.value
        with open(os.environ["POWER_UP_FILE"], "w") as f:
            f.write(str(int(v)) if v.is_resolvable else "x")


def _runs():
    for seed in SEEDS:
        yield pytest.param("verilator", seed, id=f"verilator-seed{seed}")
    yield pytest.param("icarus", 0, id="icarus-x")


def test_power_up_state_is_random(request, tmp_path):
    seen = []
    for sim, seed in [("verilator", s) for s in SEEDS] + [("icarus", 0)]:
        path = tmp_path / f"{sim}{seed}.txt"
        run_block(sim, request, PowerUp(), "power_up", "test_random_init", Config(), random_init=seed,
                  testcase="check_power_up", POWER_UP_FILE=str(path))
        seen.append(path.read_text())
    assert seen[-1] == "x", f"Icarus powered up at {seen[-1]}, not X"
    verilator = seen[:-1]
    assert len(set(verilator)) > 1 and "90" not in verilator, \
        f"Verilator's power-up values {verilator} are not random (the initial value is 90)"


@pytest.mark.parametrize("sim,seed", list(_runs()))
def test_rng_from_random_state(sim, seed, request):
    cfg = Config()
    run_block(sim, request, RandomSource(cfg), "random_source", "test_rng", cfg, random_init=seed)


@pytest.mark.parametrize("sim,seed", list(_runs()))
def test_fitness_from_random_state(sim, seed, request):
    cfg = Config()
    dut = FitnessHarness(cfg, lanes=20, depth=cfg.fitness_depth, tag_bits=4)
    run_block(sim, request, dut, "fitness_harness", "test_fitness", cfg, random_init=seed,
              testcase=["check_random_lines", "check_reset_in_flight"], FITNESS_LANES=20,
              FITNESS_DEPTH=cfg.fitness_depth, FITNESS_TAG_BITS=4)


def _engine_runs():
    # the engine's random-init model is a build of its own: one Verilator seed in make test, the
    # other seeds and Icarus (minutes on the engine) in make test-all
    for k, p in enumerate(_runs()):
        yield p if k == 0 else pytest.param(*p.values, id=p.id, marks=pytest.mark.slow)


@pytest.mark.parametrize("sim,seed", list(_engine_runs()))
def test_line_engine_from_random_state(sim, seed, request):
    cfg = engine_cfg("segment-small")
    run_block(sim, request, harness(cfg), "engine_harness", "test_line_engine", cfg, random_init=seed,
              testcase=["check_real_lines", "check_reset_mid_line"], ENGINE_LINES=[60])
