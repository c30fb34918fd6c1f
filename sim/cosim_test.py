"""The cocotb side of the full-frame co-simulation (sim/verilog/cosim_tb.v does the rest).

The clock is the simulator's own (cocotb's GPI clock, no Python per edge); Python resets the design,
starts the frame and then sleeps, waking once per finished line to write the progress file that
``seeing-eye sim`` shows as a progress bar.
"""

from __future__ import annotations

import os

import cocotb
from cocotb.clock import Clock
from cocotb.triggers import ClockCycles, RisingEdge, ValueChange


@cocotb.test(timeout_time=None)
async def run_frame(dut):
    """Reset, run one frame, wait for the last line."""
    progress = os.environ.get("COSIM_PROGRESS")
    total = int(os.environ.get("COSIM_LINES", "0"))
    Clock(dut.clk, 10, unit="ns", impl="gpi").start()
    dut.run.value = 0
    dut.rst.value = 1
    await ClockCycles(dut.clk, 4)
    dut.rst.value = 0
    dut.run.value = 1
    while not int(dut.frame_done.value):
        await ValueChange(dut.lines_done)
        if progress:
            with open(progress, "w") as f:
                f.write(f"{int(dut.lines_done.value)} {total}\n")
    await RisingEdge(dut.clk)
