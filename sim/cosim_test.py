"""The cocotb side of the full-frame co-simulation (sim/verilog/cosim_tb.v does the rest).

The harness makes its own clock and reset, so Python does no work per clock edge: it sleeps until
a line finishes, writes the progress file that ``seeing-eye sim`` shows as a progress bar, and
returns when the frame is done. Each wait is bounded: a line that does not finish within
``COSIM_LINE_LIMIT`` cycles fails the run.
"""

from __future__ import annotations

import os

import cocotb
from cocotb.triggers import First, ReadOnly, SimTimeoutError, Timer, ValueChange, with_timeout

PERIOD_NS = 10


@cocotb.test(timeout_time=None)
async def run_frame(dut):
    """Wait for every selected line of the frame."""
    progress = os.environ.get("COSIM_PROGRESS")
    total = int(os.environ.get("COSIM_LINES", "0"))
    limit = int(os.environ.get("COSIM_LINE_LIMIT", "2000000"))
    await Timer(1, unit="ns")
    while True:
        await ReadOnly()  # every update of this time step is in
        done = int(dut.lines_done.value)
        if progress:
            with open(progress, "w") as f:
                f.write(f"{done} {total}\n")
        if int(dut.frame_done.value):
            break
        try:
            await with_timeout(First(ValueChange(dut.lines_done), ValueChange(dut.frame_done)),
                               limit * PERIOD_NS, "ns")
        except SimTimeoutError:
            raise AssertionError(f"no line finished within {limit} cycles after line {done}") from None
    await Timer(PERIOD_NS, unit="ns")
