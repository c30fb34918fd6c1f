"""The cocotb side of the full-frame co-simulation (sim/verilog/cosim_tb.v does the rest).

The harness makes its own clock and reset, so Python does no work per clock edge: it sleeps until
a line finishes, writes the progress file that ``seeing-eye sim`` shows as a progress bar, and
returns when the frame is done.
"""

from __future__ import annotations

import os

import cocotb
from cocotb.triggers import Timer, ValueChange


@cocotb.test(timeout_time=None)
async def run_frame(dut):
    """Wait for every selected line of the frame."""
    progress = os.environ.get("COSIM_PROGRESS")
    total = int(os.environ.get("COSIM_LINES", "0"))
    await Timer(1, unit="ns")
    while not int(dut.frame_done.value):
        await ValueChange(dut.lines_done)
        if progress:
            with open(progress, "w") as f:
                f.write(f"{int(dut.lines_done.value)} {total}\n")
    await Timer(10, unit="ns")
