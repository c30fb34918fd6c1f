"""RandomSource (rtl/rng.py) against golden.rng.Registers, on Verilator and Icarus.

The testbench plays the host (writing a line's bytes into the FIFO) and the GA (drawing from the
four registers in the order of a *plan*, a list of register kinds). The expected draws are
``golden.rng.Registers`` replaying the same plan on the same bytes; when the host writes only n
bytes, the draws that need a byte beyond the n-th must not happen (the consumer stalls), so the
expectation is the golden trace up to the first such draw. Each cycle a monitor also checks the
FIFO status: ``level`` = bytes written - draws - registers holding a byte, ``almost_empty``, ``full``
and ``ready``.
"""

from __future__ import annotations

import numpy as np
import pytest

from common import SIMULATORS, BlockTB, checked_scoreboard, run_block
from golden.config import Config
from golden.rng import RND10, RND32, RND100, RND256, Registers, Streams, byte_stream, transform
from rtl.rng import REGISTER_NAMES, RandomSource

try:
    import cocotb
    from cocotb.triggers import FallingEdge, ReadOnly
    from cocotb_bus.monitors import Monitor
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None

KINDS = (RND256, RND100, RND32, RND10)


# ---- golden expectation ---------------------------------------------------------------------
class _Bytes(Streams):
    """A single line whose byte stream is given (directed bytes), for golden.rng.Registers."""

    def __init__(self, data):
        self.frame_seed = 0
        self.lines = np.zeros(1, dtype=np.int64)
        self.buf = np.asarray(data, dtype=np.uint8)[None].copy()

    def ensure(self, nbytes: int) -> None:
        if nbytes > self.buf.shape[1]:
            raise ValueError(f"golden model asked for {nbytes} bytes of {self.buf.shape[1]}")


def golden_draws(data, plan, cfg: Config) -> list[tuple[int, int]]:
    """(kind, value) of the draws of ``plan`` that the bytes ``data`` can serve, in order."""
    n = len(data)
    # the registers reload after every draw: pad so the model can look past the written bytes
    padded = np.concatenate([np.asarray(data, dtype=np.uint8), np.zeros(len(plan) + 4, np.uint8)])
    regs = Registers(_Bytes(padded), cfg.n_genes, cfg.population, trace=True)
    values = [int(regs.draw(kind)[0, 0]) for kind in plan]
    out = []
    for (kind, _, pos), value in zip(regs.trace[0], values):
        if pos >= n:
            break
        out.append((kind, value))
    return out


def random_plan(rng, n: int) -> list[int]:
    """Draw orders the GA produces: single random kinds, bursts of one kind, round robins."""
    plan = []
    while len(plan) < n:
        r = rng.random()
        if r < 0.5:
            plan.append(int(rng.integers(0, 4)))
        elif r < 0.8:
            plan += [int(rng.integers(0, 4))] * int(rng.integers(2, 40))
        else:
            plan += list(KINDS) * int(rng.integers(1, 4))
    return plan[:n]


# ---- cocotb side ----------------------------------------------------------------------------
class _DrawMonitor(Monitor if cocotb else object):
    """Each cycle (sampled after the falling edge, when the testbench's inputs are settled): the
    draws (kind, value) taken at the coming edge, and the FIFO status invariants."""

    def __init__(self, dut, cfg: Config):
        self.dut, self.cfg = dut, cfg
        self.name = "random registers"
        self.regs = [(getattr(dut, f"{n}__valid"), getattr(dut, f"{n}__value"), getattr(dut, f"{n}__take"))
                     for n in REGISTER_NAMES]
        self.cycle = 0
        self.writes = 0  # bytes accepted since the last flush or reset
        self.draws = 0
        self.draw_cycles = []
        self.armed = False  # the state before the test's first reset is the previous test's
        super().__init__()

    async def _monitor_recv(self):
        dut, cfg = self.dut, self.cfg
        while True:
            await FallingEdge(dut.clk)
            await ReadOnly()
            self.cycle += 1
            if int(dut.rst.value):  # the state shown is the one being reset (maybe a previous test's)
                self.armed = True
                self.writes = self.draws = 0
                continue
            if not self.armed:
                continue
            valid = [int(v.value) for v, _, _ in self.regs]
            take = [int(t.value) for _, _, t in self.regs]
            level, full = int(dut.level.value), int(dut.full.value)
            flush = int(dut.flush.value)
            held = sum(valid)
            expected = self.writes - self.draws - held
            assert level == expected, (f"cycle {self.cycle}: level {level}, expected {expected} = "
                                       f"{self.writes} written - {self.draws} drawn - {held} held")
            assert int(dut.almost_empty.value) == (level < cfg.fifo_almost_empty), \
                f"cycle {self.cycle}: almost_empty {int(dut.almost_empty.value)} at level {level}"
            assert full == (level == cfg.fifo_depth), f"cycle {self.cycle}: full {full} at level {level}"
            assert int(dut.i__ready.value) == (not full and not flush), \
                f"cycle {self.cycle}: ready {int(dut.i__ready.value)} with full {full}, flush {flush}"
            assert sum(take) <= 1, f"cycle {self.cycle}: testbench took {sum(take)} registers at once"
            if flush:
                self.writes = self.draws = 0
                continue
            if int(dut.i__valid.value) and int(dut.i__ready.value):
                self.writes += 1
            for k, (_, x, _) in enumerate(self.regs):
                if take[k]:
                    assert valid[k], f"cycle {self.cycle}: testbench took invalid register {k}"
                    self.draws += 1
                    self.draw_cycles.append(self.cycle)
                    self._recv((k, int(x.value)))


class RngTB(BlockTB):
    """Clock, reset, the host and GA drivers, the draw monitor and its scoreboard."""

    def __init__(self, dut):
        super().__init__(dut)
        self.valid = [getattr(dut, f"{n}__valid") for n in REGISTER_NAMES]
        self.take = [getattr(dut, f"{n}__take") for n in REGISTER_NAMES]
        self.idle_inputs()
        self.mon = _DrawMonitor(dut, self.cfg)
        self.expected = []
        self.board = checked_scoreboard(dut, "draw")
        self.board.add_interface(self.mon, self.expected)

    def idle_inputs(self):
        self.dut.i__valid.value = 0
        self.dut.i__payload.value = 0
        self.dut.flush.value = 0
        for t in self.take:
            t.value = 0

    async def reset(self):
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        await self.clock.reset()

    async def flush(self, write=None, take=None):
        """One flush cycle; optionally with a byte offered and a register taken (both ignored)."""
        await FallingEdge(self.dut.clk)
        self.idle_inputs()
        self.dut.flush.value = 1
        if write is not None:
            self.dut.i__valid.value, self.dut.i__payload.value = 1, int(write)
        if take is not None and int(self.valid[take].value):
            self.take[take].value = 1
        await FallingEdge(self.dut.clk)
        self.idle_inputs()

    def expect(self, draws):
        """Replace what is still expected (draws cut off by a flush or reset) by ``draws``."""
        self.expected[:] = list(draws)

    async def run(self, data=(), plan=(), host_idle=0.0, take_idle=0.0, max_draws=None, stall_limit=40):
        """Write ``data`` and draw along ``plan`` at once, one cycle at a time, with random idle
        cycles on either side. Stops when everything is written and drawn, after ``max_draws``
        draws, or when the plan has stalled for ``stall_limit`` cycles after the last byte.
        Returns the number of draws made."""
        dut = self.dut
        data, plan = [int(b) for b in data], list(plan)
        limit = len(plan) if max_draws is None else min(max_draws, len(plan))
        wi = di = 0
        stalled = 0
        bound = 10 * (len(data) + len(plan)) + 1000  # idle probabilities stay below 0.7
        for _ in range(bound):
            await FallingEdge(dut.clk)
            self.idle_inputs()
            offered = wi < len(data) and self.rng.random() >= host_idle
            if offered:
                dut.i__valid.value, dut.i__payload.value = 1, data[wi]
            took = False
            if di < limit and self.rng.random() >= take_idle:
                k = plan[di]
                if int(self.valid[k].value):
                    self.take[k].value = 1
                    took = True
                    di += 1
            await ReadOnly()
            if offered and int(dut.i__ready.value):
                wi += 1
            stalled = 0 if (took or wi < len(data)) else stalled + 1
            if wi == len(data) and (di == limit or stalled >= stall_limit):
                await FallingEdge(dut.clk)
                self.idle_inputs()
                return di
        raise AssertionError(f"run did not finish in {bound} cycles ({wi} of {len(data)} bytes written, "
                             f"{di} of {limit} draws)")

    def finish(self):
        assert not self.expected, f"{len(self.expected)} expected draws never happened"
        self.board.result  # noqa: B018 - raises on recorded errors


def _stream(rng, n: int) -> np.ndarray:
    """The host software's bytes for a random line of a random frame seed (golden.rng)."""
    return byte_stream(int(rng.integers(0, 2**32)), int(rng.integers(0, 480)), n)


async def _lines(dut, corrupt=False):
    b = RngTB(dut)
    await b.reset()
    for line in range(3):
        n = int(b.rng.integers(100, 700))
        data = _stream(b.rng, n)
        plan = random_plan(b.rng, n + 40)  # more draws than bytes: the end of a line stalls
        draws = golden_draws(data, plan, b.cfg)
        if corrupt and line == 1:
            kind, value = draws[len(draws) // 2]
            draws[len(draws) // 2] = (kind, value ^ 1)
        b.expect(draws)
        idle = [(0.0, 0.0), (0.5, 0.0), (0.0, 0.6)][line]  # back to back, slow host, slow GA
        made = await b.run(data, plan, host_idle=idle[0], take_idle=idle[1])
        assert made == len(draws), f"line {line}: {made} draws, golden model allows {len(draws)}"
        await b.flush()
    b.finish()


if cocotb:

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_lines(dut):
        """Three lines of host bytes with flushes between; random draw plans; idle host or GA."""
        await _lines(dut)

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_directed_bytes(dut):
        """Bytes 0, 255 and both sides of every step of the Rnd100/Rnd32/Rnd10 tables, through each
        register: after a flush every byte from the fifth on goes to the one register drawn."""
        b = RngTB(dut)
        await b.reset()
        cfg = b.cfg
        steps = sorted({min(255, max(0, -(-(j << 8) // k) + d)) for k in (100, cfg.n_genes, cfg.population)
                        for j in range(1, k) for d in (-1, 0)})
        edges = np.array([0, 255, 0, 255, 255, 0, 128, 127] + steps, dtype=np.uint8)
        for kind in KINDS:
            data = np.concatenate([_stream(b.rng, 4), edges])
            plan = [kind] * (len(edges) + 1)
            draws = golden_draws(data, plan, cfg)
            assert len(draws) == len(plan)
            b.expect(draws)
            assert await b.run(data, plan) == len(draws)
            await b.flush()
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_latency_throughput(dut):
        """Write-to-valid latency 3; then, with bytes in the FIFO, one take every cycle (100 of the
        same register, then 100 round robin) without a single stall."""
        b = RngTB(dut)
        await b.reset()
        await FallingEdge(dut.clk)
        dut.i__valid.value, dut.i__payload.value = 1, 200
        latency = None
        for d in range(1, 7):
            await FallingEdge(dut.clk)
            b.idle_inputs()
            await ReadOnly()
            if int(b.valid[RND256].value):
                latency = d
                break
        assert latency == 3, f"a byte written into the empty FIFO reached Rnd256 after {latency} cycles"
        await b.flush()
        data = _stream(b.rng, 300)
        await b.run(data, [])  # the four registers and 296 bytes in the FIFO
        plan = [RND256] * 100 + list(KINDS) * 25
        b.expect(golden_draws(data, plan, b.cfg))
        before = len(b.mon.draw_cycles)
        assert await b.run([], plan) == len(plan)
        cycles = b.mon.draw_cycles[before:]
        assert cycles == list(range(cycles[0], cycles[0] + len(plan))), "a stall between back-to-back takes"
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_empty_stalls(dut):
        """Six bytes serve exactly the six draws the golden model allows; then every register
        stays invalid for 100 cycles (no stale or invented number); later bytes resume the plan."""
        b = RngTB(dut)
        await b.reset()
        data = np.array([0, 255, 37, 200, 99, 1], dtype=np.uint8)
        more = _stream(b.rng, 60)
        # draws 1-6 return bytes 1, 0, 5, 3, 2, 4; the seventh needs byte 6
        plan = [RND100, RND256, RND256, RND10, RND32, RND100, RND256] + random_plan(b.rng, 60)
        everything = golden_draws(np.concatenate([data, more]), plan, b.cfg)
        assert golden_draws(data, plan, b.cfg) == everything[:6] == [
            (k, int(transform(k, data[i], b.cfg.n_genes, b.cfg.population)))
            for k, i in zip(plan, (1, 0, 5, 3, 2, 4))]
        b.expect(everything)
        made = await b.run(data, plan, stall_limit=100)
        assert made == 6, f"{made} draws from 6 bytes"
        await ReadOnly()
        assert not any(int(v.value) for v in b.valid), "a register is valid with the FIFO empty"
        assert int(dut.level.value) == 0 and int(dut.almost_empty.value) == 1
        made += await b.run(more, plan[made:])
        assert made == len(everything), f"{made} draws, golden model allows {len(everything)}"
        b.finish()

    @cocotb.test(timeout_time=20, timeout_unit="ms")
    async def check_full(dut):
        """Fill until ready drops (fifo_depth bytes plus the four registers): full, no byte taken
        while full; then drain with a random plan, every draw golden."""
        b = RngTB(dut)
        await b.reset()
        cfg = b.cfg
        data = _stream(b.rng, cfg.fifo_depth + 4 + 1)
        await b.run(data[:-1], [])
        await ReadOnly()
        assert int(dut.full.value) == 1 and int(dut.level.value) == cfg.fifo_depth
        for _ in range(10):  # offer one byte too many: never accepted (the monitor counts writes)
            await FallingEdge(dut.clk)
            dut.i__valid.value, dut.i__payload.value = 1, int(data[-1])
            await ReadOnly()
            assert int(dut.i__ready.value) == 0, "FIFO accepts a byte while full"
        plan = random_plan(b.rng, len(data) + 8)
        draws = golden_draws(data[:-1], plan, cfg)
        b.expect(draws)
        made = await b.run([], plan, take_idle=0.1)
        assert made == len(draws), f"{made} draws, golden model allows {len(draws)}"
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_flush_mid_line(dut):
        """Flush in the middle of a line (with a byte offered and a take in the flush cycle, both
        ignored): the next line starts from its own first four bytes, as the golden model does."""
        b = RngTB(dut)
        await b.reset()
        for cut in (0, 3, 50):  # flush before, during and after the registers' first loads
            a, c = _stream(b.rng, 200), _stream(b.rng, 150)
            plan_a, plan_c = random_plan(b.rng, 200), random_plan(b.rng, 190)
            b.expect(golden_draws(a, plan_a, b.cfg))
            assert await b.run(a[:cut + 60], plan_a, host_idle=0.3, max_draws=cut) == cut
            await b.flush(write=a[cut + 60], take=plan_a[cut])
            draws = golden_draws(c, plan_c, b.cfg)
            b.expect(draws)
            assert await b.run(c, plan_c, host_idle=0.2, take_idle=0.2) == len(draws)
            await b.flush()
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_reset_mid_line(dut):
        """Reset in the middle of a line, registers full and bytes in the FIFO: afterwards the next
        line starts from its own first four bytes, as after a flush."""
        b = RngTB(dut)
        await b.reset()
        a, c = _stream(b.rng, 300), _stream(b.rng, 300)
        plan_a, plan_c = random_plan(b.rng, 300), random_plan(b.rng, 320)
        b.expect(golden_draws(a, plan_a, b.cfg))
        assert await b.run(a, plan_a, max_draws=77) == 77
        await b.reset()
        draws = golden_draws(c, plan_c, b.cfg)
        b.expect(draws)
        assert await b.run(c, plan_c, host_idle=0.2) == len(draws)
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms")
    async def check_reset_during_refill(dut):
        """The FIFO runs dry with the registers waiting; the host refills it a byte per cycle and a
        reset lands 1 .. 5 cycles into the refill (bytes in the FIFO's RAM, its output register and on
        their way into a register; a byte still offered in the reset cycle): the next line draws
        exactly its own bytes, nothing of the refill survives."""
        b = RngTB(dut)
        for cut in (1, 2, 3, 4, 5):
            await b.reset()
            a, c = _stream(b.rng, 300), _stream(b.rng, 250)
            plan_a, plan_c = random_plan(b.rng, 300), random_plan(b.rng, 280)
            b.expect(golden_draws(a, plan_a, b.cfg))
            made = await b.run(a[:40], plan_a)  # more draws planned than bytes: the FIFO runs dry
            assert made < len(plan_a) and int(dut.level.value) == 0
            for k in range(cut):  # the refill, no takes
                await FallingEdge(dut.clk)
                dut.i__valid.value, dut.i__payload.value = 1, int(a[40 + k])
            await FallingEdge(dut.clk)
            dut.rst.value = 1  # reset with the next refill byte still offered
            await FallingEdge(dut.clk)
            b.idle_inputs()
            dut.rst.value = 0
            await ReadOnly()
            assert int(dut.level.value) == 0 and not any(int(v.value) for v in b.valid), \
                f"refill cut at {cut}: state survived the reset"
            draws = golden_draws(c, plan_c, b.cfg)
            b.expect(draws)
            await FallingEdge(dut.clk)
            assert await b.run(c, plan_c, host_idle=0.2) == len(draws)
        b.finish()

    @cocotb.test(timeout_time=10, timeout_unit="ms", expect_fail=True)
    async def check_scoreboard_fails(dut):
        """A deliberately wrong expectation (one bit of one draw) must fail the scoreboard."""
        await _lines(dut, corrupt=True)


# ---- pytest side ----------------------------------------------------------------------------
@pytest.mark.parametrize("sim", SIMULATORS)
def test_rng(sim, request):
    cfg = Config()
    run_block(sim, request, RandomSource(cfg), "random_source", "test_rng", cfg)


def test_rng_refuses_bad_parameters():
    with pytest.raises(TypeError, match=r"^cfg must be a golden.config.Config, not 'paper'$"):
        RandomSource("paper")
