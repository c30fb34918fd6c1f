"""Shared testbench pieces: configuration hand-over, the testbench base (clock, reset, idle and
back-pressure generators), packing of Amaranth layouts, monitors and scoreboards on cocotb-bus, and the
pytest side that builds each block once (``sim.hdl.build``'s cache) and runs it in a folder of its own.

A test file ``tb/test_<block>.py`` holds both halves: pytest functions ``test_*`` (run on the host,
one per simulator and parameter set) that elaborate the block and call :func:`run_block`, and cocotb
coroutines ``check_*`` that run inside the simulator. The configuration crosses over as JSON in
``SEEING_EYE_CONFIG``; the random seed in ``SEEING_EYE_SEED`` (printed by both sides).

Testbenches follow the shape of Forencich's cocotb testbenches: a ``TB`` class (a :class:`BlockTB`)
owns the clock, the reset, the sources and the sinks; the driver and the in-order checker of a stream
are separate coroutines; idle cycles on a source and back-pressure on a sink come from generators
given as parameters (:func:`no_pause`, :func:`random_pause`, :func:`random_gaps` or any iterator,
``itertools.cycle([0, 0, 3])`` for a fixed pattern).
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import os
import re
from pathlib import Path

import numpy as np
from amaranth.hdl import Shape, ShapeCastable

from golden.config import Config
from sim.hdl import SIMULATORS, SimSettings, random_init_plusargs, run_cocotb

__all__ = ["SIMULATORS", "config_env", "build_dir", "run_block", "env_config", "env_seed", "env_json",
           "pack", "unpack", "mismatch", "no_pause", "random_pause", "random_gaps", "Clocked", "BlockTB",
           "checked_scoreboard"]

BUILD_TB = Path(__file__).resolve().parent.parent / "build" / "tb"


# ---- host side ------------------------------------------------------------------------------
def config_env(cfg: Config) -> str:
    d = dataclasses.asdict(cfg)
    d["steps"] = list(cfg.steps)
    return json.dumps(d)


def build_dir(request) -> Path:
    """build/tb/<test id>, for a test's own files (lint input); simulation runs get fresh folders."""
    name = re.sub(r"[^A-Za-z0-9_.-]+", "_", request.node.name).strip("_")
    return BUILD_TB / name


def run_block(sim: str, request, component, toplevel: str, module: str, cfg: Config,
              seed: int | None = None, testcase=None, random_init: int | None = None, **env):
    """Elaborate ``component`` (built once per Verilog text and simulator, then reused), run the
    cocotb tests of ``module`` on ``sim`` in a fresh run folder. ``random_init=N``: from a random
    initial state (:class:`sim.hdl.SimSettings`; Verilator's random values seeded with N, Icarus's X)."""
    seed = int(os.environ.get("SEEING_EYE_SEED", "0")) if seed is None else seed
    print(f"{toplevel} on {sim}: seed {seed}" + ("" if random_init is None else f", random initial state "
                                                 f"{random_init if sim == 'verilator' else 'X'}"))
    extra = {"SEEING_EYE_CONFIG": config_env(cfg), "SEEING_EYE_SEED": str(seed)}
    extra.update({k: v if isinstance(v, str) else json.dumps(v) for k, v in env.items()})
    # The testbenches drive and read the top level's ports only: Verilator makes those public
    # (--public-depth 1), not every signal of the design (--public-flat-rw, cocotb's default), which
    # keeps the model's C++ a quarter smaller and its run about twice as fast.
    ports_only = {"public_all": False, "build_args": ("--public-depth", "1")}
    settings = SimSettings(sim, toplevel, **ports_only)
    if random_init is not None:
        settings = SimSettings(sim, toplevel, random_init=True, **ports_only,
                               plusargs=random_init_plusargs(random_init) if sim == "verilator" else ())
    run = run_cocotb(settings, module, component, env=extra, testcase=testcase)
    reuse = "reused" if run.model.reused else f"built in {run.model.build_s:.1f} s"
    print(f"{toplevel} on {sim}: model {run.model.folder.name} {reuse}, ran in {run.run_s:.1f} s")
    return run


# ---- simulator side -------------------------------------------------------------------------
def env_config() -> Config:
    d = json.loads(os.environ["SEEING_EYE_CONFIG"])
    d["steps"] = tuple(d["steps"])
    return Config(**d)


def env_seed() -> int:
    return int(os.environ.get("SEEING_EYE_SEED", "0"))


def env_json(name: str, default=None):
    v = os.environ.get(name)
    return default if v is None else json.loads(v)


#: id(layout) -> (layout, {field name: (offset, width, signed, plain)}), see :func:`_fields`
_FIELDS: dict = {}


def _fields(layout) -> dict:
    """Each field of an Amaranth layout as (offset, width, signed, plain), ``plain`` when its shape
    is a plain (un)signed shape rather than a layout or an enum. Worked out once per layout object:
    a testbench packs or unpacks a port every cycle, and Amaranth's ``Layout.const`` and field
    iteration cost some 0.2 ms a call, most of the control test's 28 s."""
    hit = _FIELDS.get(id(layout))
    if hit is None or hit[0] is not layout:
        if len(_FIELDS) > 1024:  # layouts made afresh in a loop: keep the table small
            _FIELDS.clear()
        table = {}
        for name, field in layout:
            shape = Shape.cast(field.shape)
            plain = not isinstance(field.shape, ShapeCastable)
            table[name] = (field.offset, shape.width, shape.signed, plain)
        hit = _FIELDS[id(layout)] = (layout, table)
    return hit[1]


def pack(layout, **fields) -> int:
    """The bits of an Amaranth layout value with the given fields (others zero): ``layout.const``'s
    bits, worked out with shifts when every field is a plain shape given an integer (each value
    truncated to its field, as Amaranth's ``Const`` does), else by ``layout.const`` itself."""
    table = _fields(layout)
    bits = 0
    for name, value in fields.items():
        field = table.get(name)
        if field is None or not field[3] or not isinstance(value, (int, np.integer)):
            return layout.const(fields).as_bits()  # nested layouts, enums, Consts and its own errors
        offset, width = field[0], field[1]
        mask = ((1 << width) - 1) << offset
        bits = (bits & ~mask) | ((int(value) << offset) & mask)
    return bits


def unpack(layout, bits: int) -> dict:
    """The fields of an Amaranth layout value, as ints (signed fields sign-extended)."""
    bits = int(bits)
    out = {}
    for name, (offset, width, signed, _) in _fields(layout).items():
        v = (bits >> offset) & ((1 << width) - 1)
        if signed and v >> (width - 1):
            v -= 1 << width
        out[name] = v
    return out


def mismatch(what: str, got, expected) -> str | None:
    """None if equal, else a message naming the first differing index and both values."""
    got, expected = np.asarray(got), np.asarray(expected)
    if got.shape != expected.shape:
        return f"{what}: got {got.size} values, expected {expected.size}"
    bad = np.flatnonzero(got.reshape(-1) != expected.reshape(-1))
    if len(bad) == 0:
        return None
    k = int(bad[0])
    return (f"{what}: {len(bad)} of {got.size} differ; first at index {k}: "
            f"got {got.reshape(-1)[k]}, expected {expected.reshape(-1)[k]}")


def no_pause():
    """No idle cycle before any item (a source) and no back-pressure (a sink)."""
    return itertools.repeat(0)


def random_pause(rng, p: float):
    """Before each item, idle cycles one at a time while a draw falls below ``p`` (geometric)."""
    while True:
        n = 0
        while p and rng.random() < p:
            n += 1
        yield n


def random_gaps(rng, p: float, longest: int):
    """Before each item, with chance ``p``, a gap of 1 .. ``longest`` idle cycles."""
    while True:
        yield int(rng.integers(1, longest + 1)) if p and rng.random() < p else 0


class Clocked:
    """Clock and synchronous reset of a DUT with ``clk`` and ``rst``."""

    def __init__(self, dut, period_ns: int = 10):
        from cocotb.clock import Clock

        self.dut = dut
        # the simulator's own (C++) clock: no Python wake-up per edge
        Clock(dut.clk, period_ns, unit="ns", impl="gpi").start()

    async def reset(self, cycles: int = 2):
        from cocotb.triggers import RisingEdge

        self.dut.rst.value = 1
        for _ in range(cycles):
            await RisingEdge(self.dut.clk)
        self.dut.rst.value = 0

    async def cycles(self, n: int):
        from cocotb.triggers import RisingEdge

        for _ in range(n):
            await RisingEdge(self.dut.clk)


class BlockTB:
    """Base of a block's testbench: the configuration and seed handed over, a seeded generator, the
    clock and reset (:class:`Clocked`), and the idle generator of its source(s) and back-pressure
    generator of its sink(s). A subclass adds its sources, sinks, drivers and checkers."""

    def __init__(self, dut, cfg: Config | None = None):
        self.dut = dut
        self.cfg = env_config() if cfg is None else cfg
        self.seed = env_seed()
        self.rng = np.random.default_rng(self.seed)
        dut._log.info(f"seed {self.seed}")
        self.clock = Clocked(dut)
        self.idle = no_pause()
        self.backpressure = no_pause()

    def set_idle_generator(self, generator=None):
        """Idle cycles before each source item: an iterator of counts (None: none)."""
        self.idle = no_pause() if generator is None else iter(generator)

    def set_backpressure_generator(self, generator=None):
        """Cycles a sink holds ``ready`` low before each item: an iterator of counts (None: none)."""
        self.backpressure = no_pause() if generator is None else iter(generator)

    async def reset(self, cycles: int = 2):
        await self.clock.reset(cycles)

    async def cycles(self, n: int):
        await self.clock.cycles(n)


def checked_scoreboard(dut, name: str):
    """A cocotb-bus Scoreboard whose comparison names the transaction index and first difference."""
    from cocotb_bus.scoreboard import Scoreboard

    class _Board(Scoreboard):
        def __init__(self):
            super().__init__(dut, fail_immediately=True)
            self.count = 0

        def compare(self, got, exp, log, strict_type=True):
            msg = mismatch(f"{name} transaction {self.count}", got, exp)
            self.count += 1
            if msg:
                self.errors += 1
                log.error(msg)
                raise AssertionError(msg)

    return _Board()
