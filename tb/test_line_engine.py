"""LineEngine (rtl/line_engine.py) against golden.ga.match_lines, line by line, on Verilator and Icarus.

The harness around the engine holds the host's random generator in hardware (sim/host_model.py)
and two small memories that record every citizen's cost and the output beats, so Python only loads
a line, starts it and waits for ``done``; it then reads the records and compares them with the
golden model. On a mismatch the message names the first generation and citizen whose cost differs.
Every segment-mode line's ``cycles`` must also equal the cycle model's (golden/cycles.py) and stay
within its line bound (not with the deliberately starved FIFO, which stalls the engine).
"""

from __future__ import annotations

import dataclasses
import json
import os

import numpy as np
import pytest
from amaranth.hdl import Module, Signal, unsigned
from amaranth.lib import memory, wiring
from amaranth.lib.wiring import In, Out

from common import Clocked, env_config, env_json, env_seed, pack, run_block
from golden.config import Config, preset
from golden.cycles import line_cycle_bound, line_cycles
from golden.fitness import total
from golden.ga import match_lines
from rtl.limits import check_hardware

TRACE_DEPTH = 2048

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly, RisingEdge, SimTimeoutError, with_timeout
except ImportError:  # pragma: no cover
    cocotb = None


def harness(cfg: Config, banks: int = 1):
    from rtl.common import citizen_layout, strobe
    from rtl.line_engine import LineEngine, disparity_layout
    from rtl.smoother import word_layout
    from sim.host_model import HostRandom

    beats = cfg.width // cfg.lanes

    class EngineHarness(wiring.Component):
        def __init__(self):
            super().__init__({
                "start": In(1), "seeded": In(1), "seed": In(32), "line": In(16), "gap": In(8),
                "rnd_enable": In(1),
                "left_pixels": In(strobe(word_layout(cfg))),
                "right_pixels": In(strobe(word_layout(cfg))),
                "busy": Out(1), "done": Out(1), "generations": Out(range(cfg.generations + 1)),
                "best_cost": Out(cfg.cost_bits), "best": Out(citizen_layout(cfg)), "cycles": Out(32),
                "draws": Out(32), "written": Out(32),
                "trace_count": Out(16), "trace_addr": In(range(TRACE_DEPTH)),
                "trace_data": Out(cfg.cost_bits),
                "disp_count": Out(16), "disp_addr": In(range(beats)), "disp_data": Out(disparity_layout(cfg)),
                "onehot_ok": Out(1),
            })

        def elaborate(self, platform):
            m = Module()
            m.submodules.engine = eng = LineEngine(cfg, banks=banks)
            m.submodules.host = host = HostRandom()
            wiring.connect(m, host.o, eng.rnd)
            wiring.connect(m, wiring.flipped(self.left_pixels), eng.left_pixels)
            wiring.connect(m, wiring.flipped(self.right_pixels), eng.right_pixels)
            m.d.comb += [
                host.seed.eq(self.seed), host.line.eq(self.line), host.go.eq(self.start),
                host.gap.eq(self.gap), host.enable.eq(self.rnd_enable), self.written.eq(host.written),
                eng.start.eq(self.start), eng.seeded.eq(self.seeded),
                self.busy.eq(eng.busy), self.done.eq(eng.done), self.generations.eq(eng.generations),
                self.best_cost.eq(eng.best_cost), self.best.eq(eng.best), self.cycles.eq(eng.cycles),
                self.draws.eq(eng.draws),
            ]
            # every cycle: exactly one state bit
            bits = eng.state.as_value()
            m.d.comb += self.onehot_ok.eq((bits != 0) & ((bits & (bits - 1)) == 0))
            m.submodules.trace = trace = memory.Memory(shape=unsigned(cfg.cost_bits), depth=TRACE_DEPTH,
                                                       init=[])
            tw, tr = trace.write_port(), trace.read_port(domain="comb")
            count = Signal(16)
            m.d.comb += [tw.addr.eq(count), tw.data.eq(eng.evaluated.payload), tw.en.eq(eng.evaluated.valid),
                         tr.addr.eq(self.trace_addr), self.trace_data.eq(tr.data), self.trace_count.eq(count)]
            m.submodules.out = out = memory.Memory(shape=disparity_layout(cfg), depth=beats, init=[])
            ow, orr = out.write_port(), out.read_port(domain="comb")
            dcount = Signal(16)
            m.d.comb += [ow.addr.eq(dcount), ow.data.eq(eng.disp.payload), ow.en.eq(eng.disp.valid),
                         orr.addr.eq(self.disp_addr), self.disp_data.eq(orr.data), self.disp_count.eq(dcount)]
            with m.If(self.start):
                m.d.sync += [count.eq(0), dcount.eq(0)]
            with m.Else():
                with m.If(eng.evaluated.valid):
                    m.d.sync += count.eq(count + 1)
                with m.If(eng.disp.valid):
                    m.d.sync += dcount.eq(dcount + 1)
            return m

    return EngineHarness()


# ---- golden side ------------------------------------------------------------------------------
def demo_lines(cfg):
    """Smoothed camera lines of the motorcycle pair (left, right) and the matcher's (I_l, I_r)."""
    from accuracy.io import demo_pair
    from golden.census import census
    from golden.census import pack as pack_words
    from golden.frame import matcher_lines
    from golden.smoother import smooth

    left, right, _, _ = demo_pair(cfg)
    il, ir = matcher_lines(left, right, cfg)
    sl, sr = smooth(left, cfg.pixel_bits), smooth(right, cfg.pixel_bits)
    if cfg.match == "census":  # the engine's line memories take the codes (the top's census blocks)
        sl, sr = census(sl, cfg.pixel_bits), census(sr, cfg.pixel_bits)
    elif cfg.match == "census_ssd":  # each pixel with its code (golden.census.pack)
        sl, sr = (pack_words(v, census(v, cfg.pixel_bits), cfg.pixel_bits) for v in (sl, sr))
    return sl, sr, il, ir


def expected_trace(res, k, il, ir, cfg, prior=None) -> tuple[list, list]:
    """Golden costs in the order the engine evaluates citizens, and a (generation, citizen) label each;
    ``prior``: the seed a seeded line's costs couple to (``couple_weight``)."""
    costs, where = [], []
    gens = int(res.generations[k])
    if cfg.algorithm == "paper":
        for g in range(gens):
            for c in range(cfg.population):
                costs.append(int(res.citizen_costs[k, g, c]))
                where.append(f"generation {g}, citizen {c}")
        return costs, where
    if cfg.init_sweep:
        levels = np.arange(cfg.disp_min, cfg.disp_max + 1, cfg.sweep_step)
        sweep = np.broadcast_to(levels[None, :, None], (1, len(levels), cfg.n_genes))
        seed = None if prior is None else np.asarray(prior, np.int16).reshape(1, -1)
        for v, cost in zip(levels, total(il[None], ir[None], sweep, cfg, seed)[0]):
            costs.append(int(cost))
            where.append(f"sweep level {v}")
    costs.append(int(res.citizen_costs[k, 0, 0]) if gens else int(res.cost[k]))
    where.append("the elite before generation 0")
    for g in range(gens):
        for c in range(1, cfg.population):
            costs.append(int(res.citizen_costs[k, g, c]))
            where.append(f"generation {g}, mutant {c - 1}")
    return costs, where


# ---- cocotb side ------------------------------------------------------------------------------
async def load_line(dut, cfg, left_line, right_line):
    from rtl.smoother import word_layout

    lay = word_layout(cfg)
    w = cfg.width
    for x in range(w):
        await FallingEdge(dut.clk)
        for port, line in ((dut.left_pixels__payload, left_line), (dut.right_pixels__payload, right_line)):
            port.value = pack(lay, pixel=int(line[x]), first=int(x == 0), last=int(x == w - 1))
        dut.left_pixels__valid.value = 1
        dut.right_pixels__valid.value = 1
    await FallingEdge(dut.clk)
    dut.left_pixels__valid.value = 0
    dut.right_pixels__valid.value = 0


async def run_line(dut, cfg, y, seeded, frame_seed, limit):
    await FallingEdge(dut.clk)
    dut.seed.value = frame_seed
    dut.line.value = int(y)
    dut.seeded.value = int(seeded)
    dut.start.value = 1
    await FallingEdge(dut.clk)
    dut.start.value = 0
    try:  # Python sleeps until done: no wake-up per clock cycle
        await with_timeout(RisingEdge(dut.done), limit * 10, "ns")
    except SimTimeoutError:
        raise AssertionError(f"line {y}: not done within {limit} cycles") from None
    await RisingEdge(dut.clk)


async def read_results(dut, cfg):
    await FallingEdge(dut.clk)
    n = int(dut.trace_count.value)
    trace = []
    for a in range(min(n, TRACE_DEPTH)):
        dut.trace_addr.value = a
        await ReadOnly()
        trace.append(int(dut.trace_data.value))
        await FallingEdge(dut.clk)
    w = cfg.disparity_bits
    disp = []
    for a in range(int(dut.disp_count.value)):
        dut.disp_addr.value = a
        await ReadOnly()
        bits = int(dut.disp_data.value)
        for r in range(cfg.lanes):
            v = (bits >> (r * w)) & ((1 << w) - 1)
            disp.append(v - (1 << w) if v >> (w - 1) else v)
        await FallingEdge(dut.clk)
    gw = cfg.gene_bits
    bits = int(dut.best.value)
    genes = [((bits >> (g * gw)) & ((1 << gw) - 1)) for g in range(cfg.n_genes)]
    genes = [v - (1 << gw) if v >> (gw - 1) else v for v in genes]
    return {"trace": trace, "count": n, "disp": disp, "genes": genes,
            "generations": int(dut.generations.value), "best_cost": int(dut.best_cost.value),
            "cycles": int(dut.cycles.value), "draws": int(dut.draws.value)}


def compare(y, got, res, k, il, ir, cfg, corrupt=False, prior=None):
    """Raise AssertionError naming the first divergence between the engine and the golden model."""
    costs, where = expected_trace(res, k, il, ir, cfg, prior)
    if corrupt:
        costs = list(costs)
        costs[len(costs) // 2] += 1
    for a, (g, e) in enumerate(zip(got["trace"], costs)):
        if g != e:
            raise AssertionError(f"line {y}: first divergence at {where[a]} (evaluation {a}): "
                                 f"RTL cost {g}, golden {e}")
    if got["count"] != len(costs):
        raise AssertionError(f"line {y}: RTL evaluated {got['count']} citizens, golden {len(costs)}")
    checks = [("generations", got["generations"], int(res.generations[k])),
              ("best cost", got["best_cost"], int(res.cost[k])),
              ("random draws", got["draws"], int(res.bytes_consumed[k]) - 4),
              ("best genes", got["genes"], res.genes[k].astype(int).tolist()),
              ("disparity", got["disp"], res.disparity[k].astype(int).tolist())]
    for name, g, e in checks:
        if g != e:
            if isinstance(g, list) and len(g) == len(e):
                x = next(i for i in range(len(g)) if g[i] != e[i])
                raise AssertionError(f"line {y}: {name} differ first at {x}: RTL {g[x]}, golden {e[x]}")
            raise AssertionError(f"line {y}: {name}: RTL {g}, golden {e}")


async def setup(dut):
    tb = Clocked(dut)
    for name in ("start", "seeded", "seed", "line", "gap", "left_pixels__valid", "right_pixels__valid"):
        getattr(dut, name).value = 0
    dut.rnd_enable.value = 1
    await tb.reset()
    return tb


async def run_lines(dut, ys, seeded_first=False, gap=0, corrupt=False, reload=True):
    """Match lines ``ys`` in order (a segment chain seeds each from the one before); check each.
    ``corrupt``: the first line's record is also compared with a corrupted golden trace, which must fail."""
    cfg = env_config()
    frame_seed = env_seed()
    sl, sr, il, ir = demo_lines(cfg)
    await FallingEdge(dut.clk)
    dut.gap.value = gap
    prev = None
    stats = []
    for j, y in enumerate(ys):
        seeded = cfg.algorithm == "segment" and cfg.seed_prev_line and (j > 0 or seeded_first)
        res = match_lines(il[y:y + 1], ir[y:y + 1], cfg, frame_seed, [y],
                          seeds=prev, seeded=np.array([seeded]))
        if reload:
            await load_line(dut, cfg, sl[y], sr[y])
        await run_line(dut, cfg, y, seeded, frame_seed, limit=400_000 * (gap + 1))
        got = await read_results(dut, cfg)
        prior = prev[0] if seeded and prev is not None else None
        compare(y, got, res, 0, il[y], ir[y], cfg, prior=prior)
        if corrupt and j == 0:
            # the check means something: the same RTL record against a golden trace with one cost
            # made one higher fails it, naming the divergence (no second simulation of the line)
            try:
                compare(y, got, res, 0, il[y], ir[y], cfg, corrupt=True, prior=prior)
            except AssertionError as exc:
                assert "first divergence" in str(exc), f"line {y}: the corrupted trace failed so: {exc}"
            else:
                raise AssertionError(f"line {y}: a corrupted golden cost passed the comparison")
        if cfg.algorithm == "segment" and gap == 0:  # the cycle model assumes the FIFO keeps ahead
            model = line_cycles(cfg, int(res.generations[0]), seeded)
            assert got["cycles"] == model, (f"line {y}: {got['cycles']} cycles, the cycle model "
                                            f"(golden/cycles.py) says {model}")
            assert model <= line_cycle_bound(cfg), f"line {y}: {model} cycles above the line bound"
        prev = res.genes.astype(np.int16)
        stats.append({"line": int(y), "cycles": got["cycles"], "generations": got["generations"]})
        dut._log.info(f"line {y}: {got['cycles']} cycles, {got['generations']} generations, "
                      f"cost {got['best_cost']}: bit-exact")
    return stats


if cocotb:

    @cocotb.test(timeout_time=60, timeout_unit="sec")
    async def check_real_lines(dut):
        """Real scan lines of the motorcycle pair, in order; every citizen's cost, the result and the
        disparity equal the golden model's. Exactly one control state bit is set throughout. On the
        first line the comparison is also shown to fail on a golden trace with one cost made wrong
        (this was the separate check_checker_fails, which simulated the line a second time)."""
        await setup(dut)
        ys = env_json("ENGINE_LINES")
        stats = await run_lines(dut, ys, corrupt=True)
        out = os.environ.get("ENGINE_STATS")
        if out:
            with open(out, "w") as f:
                json.dump(stats, f)

    @cocotb.test(timeout_time=60, timeout_unit="sec")
    async def check_fifo_runs_empty(dut):
        """The host writes one byte every 6 cycles: the FIFO runs empty, the engine stalls and the
        result is unchanged."""
        await setup(dut)
        await run_lines(dut, env_json("ENGINE_LINES")[:1], gap=5)

    @cocotb.test(timeout_time=60, timeout_unit="sec")
    async def check_reset_mid_line(dut):
        """Reset in the middle of a line, then the same line again from the start: exact."""
        tb = await setup(dut)
        cfg = env_config()
        sl, sr, il, ir = demo_lines(cfg)
        y = env_json("ENGINE_LINES")[0]
        await load_line(dut, cfg, sl[y], sr[y])
        await FallingEdge(dut.clk)
        dut.start.value = 1
        await FallingEdge(dut.clk)
        dut.start.value = 0
        for _ in range(3000):
            await RisingEdge(dut.clk)
        await tb.reset()
        await ReadOnly()
        assert not int(dut.busy.value), "busy after reset"
        await FallingEdge(dut.clk)
        await run_lines(dut, [y], reload=False)

    @cocotb.test(timeout_time=60, timeout_unit="sec")
    async def check_one_hot_every_cycle(dut):
        """Watch the control state on every cycle of a whole line: exactly one bit set."""
        await setup(dut)
        cfg = env_config()
        sl, sr, il, ir = demo_lines(cfg)
        y = env_json("ENGINE_LINES")[0]
        await load_line(dut, cfg, sl[y], sr[y])

        async def watch():
            while True:
                await RisingEdge(dut.clk)
                await ReadOnly()
                assert int(dut.onehot_ok.value), "control state not one-hot"

        w = cocotb.start_soon(watch())
        await run_line(dut, cfg, y, False, env_seed(), 400_000)
        w.cancel()


# ---- pytest side ------------------------------------------------------------------------------
#: Configurations other than the modes' own (issue 14), by name: (mode, overrides). Each is one model.
OTHER_CONFIGS = {
    # the paper GA on a finer grid (40 control points every 16 pixels, 8 lanes: 80 beats a citizen)
    # over a range that reaches behind the rig (-8..40)
    "paper-s16-l8-range": ("paper", dict(spacing=16, lanes=8, disp_min=-8, disp_max=40)),
    # the segment GA over 128 levels (0..127: a 128-level sweep, 13-bit disparities) on 160-pixel
    # lines, small enough for Icarus (at spacing 16 and 8 lanes, 20 beats a citizen, Icarus takes
    # minutes a line; that grid runs on Verilator above), with the coupling to the seed (issue 19)
    "segment-wide-160": ("segment", dict(width=160, height=120, disp_max=127, couple_weight=2,
                                         couple_cap=16)),
}


def engine_cfg(name: str) -> Config:
    """A configuration by name: a mode, ``stop`` (the paper GA with a threshold real lines reach in
    their first generation), ``<mode>-small`` (160x120 lines of the same pair, 16 disparity
    levels, 8 genes: every check in a fraction of the cycles, for Icarus), or one of
    :data:`OTHER_CONFIGS` (checked against the hardware's limits, as the commands do)."""
    if name in OTHER_CONFIGS:
        mode, overrides = OTHER_CONFIGS[name]
        cfg = preset(mode, **overrides)
        check_hardware(cfg)
        return cfg
    small = name.endswith("-small")
    base = name[:-6] if small else name
    if base == "stop":
        cfg = dataclasses.replace(preset("paper"), mode="custom", stop_cost_per_pixel=2000)
    else:
        cfg = preset(base)
    if small:
        cfg = dataclasses.replace(cfg, mode="custom", width=160, height=120, disp_max=15)
    return cfg


#: The cocotb checks an Icarus case of the default suite runs (every one but check_one_hot_every_cycle).
ICARUS_CHECKS = ["check_real_lines", "check_fifo_runs_empty", "check_reset_mid_line"]

CASES = [
    # (simulator, configuration, lines, cocotb tests): real lines of each mode and every check on
    # Verilator; Icarus (about 1,000 cycles a second on the small engine) runs the checks of
    # ICARUS_CHECKS on the small configuration and an early stop here, and 20 full-size lines per
    # mode in the slow suite
    # (test_line_engine_icarus_20). The default suite keeps each case to a few lines (make test's
    # 8-minute budget); the slow suite runs 20 lines per mode on Verilator as well (SLOW_CASES).
    # the paper GA's every line is 100 generations: the mode-independent checks that cost whole extra
    # lines (a starved FIFO, Python watching every cycle) run on segment and stop-small here, and on
    # paper in the slow suite
    ("verilator", "paper", [10, 250], ["check_real_lines", "check_reset_mid_line"]),
    ("verilator", "segment", list(range(200, 210)), None),
    ("verilator", "stop-small", [25, 75], None),
    # Icarus: the paper GA through an early stop (its full 100 generations in the slow suite), and
    # every check but the per-cycle one-hot watch (Python woken on every cycle: it runs on Verilator
    # here, on Icarus in the slow suite, and the one-hot property is proved in tests/test_formal.py)
    ("icarus", "segment-small", [60], ICARUS_CHECKS),
    ("icarus", "stop-small", [25], "check_real_lines"),
    # other configurations (issue 14): real lines, every citizen's cost and the disparity bit-exact
    ("verilator", "paper-s16-l8-range", [240], "check_real_lines"),
    ("icarus", "segment-wide-160", [50], "check_real_lines"),
]
SLOW_CASES = [
    ("verilator", "paper", list(range(10, 480, 24)), None),
    ("verilator", "segment", list(range(200, 220)), None),
    ("icarus", "paper-small", [40, 80], "check_real_lines"),
    ("icarus", "segment-small", [60, 61], None),
    ("icarus", "segment-wide-160", [50, 51], "check_real_lines"),
    ("verilator", "paper-s16-l8-range", [60, 240, 420], "check_real_lines"),
]
CASES += [pytest.param(*c, marks=pytest.mark.slow, id=f"{c[1]}-{c[0]}-long") for c in SLOW_CASES]


@pytest.mark.parametrize("sim,cfg_name,lines,tests", CASES,
                         ids=[c.id if hasattr(c, "id") else f"{c[1]}-{c[0]}" for c in CASES])
def test_line_engine(sim, cfg_name, lines, tests, request, tmp_path):
    cfg = engine_cfg(cfg_name)
    stats = tmp_path / "stats.json"
    run_block(sim, request, harness(cfg), "engine_harness", "test_line_engine", cfg, testcase=tests,
              ENGINE_LINES=lines, ENGINE_STATS=str(stats))
    if stats.exists():
        print(stats.read_text())


@pytest.mark.slow
@pytest.mark.parametrize("cfg_name", ["paper", "segment"])
def test_line_engine_icarus_20(cfg_name, request, tmp_path):
    cfg = preset(cfg_name)
    lines = list(range(10, 480, 24)) if cfg_name == "paper" else list(range(200, 220))
    run_block("icarus", request, harness(cfg), "engine_harness", "test_line_engine", cfg,
              testcase="check_real_lines", ENGINE_LINES=lines, ENGINE_STATS=str(tmp_path / "s.json"))
