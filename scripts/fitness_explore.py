"""Resources and logic depth of the fitness module and of the alternatives it was chosen over.

Runs Yosys ``synth_xilinx -family xc4v`` (through :func:`sim.synth.synthesize`) on

* the :class:`rtl.fitness.Fitness` module for the lane counts asked for;
* ``--window``: the sliding-window alternative's read network alone (a register window over the
  disparity range, shifted by ``lanes`` pixels a cycle, and one 64-to-1 pixel multiplexer per lane);
* ``--lut-squares``: the same Fitness with ``-nodsp`` (squares in LUTs instead of DSP48);
* ``--table-logic``: the lane table (q_r(D) per lane and the block penalty) as LUT logic instead of
  the block-RAM ROM.

Usage: ``python scripts/fitness_explore.py [--lanes 20 5 1] [--window] [--lut-squares] [--table-logic]``;
prints one JSON object per design. The numbers in ``docs/fitness.md`` come from this script.

Amaranth names the elements of an array-shaped port ``left__data[0]`` etc.; Yosys's ABC9 step dies
without a message on a wire whose name is a port's name plus a bit index, so the Verilog handed to
Yosys has those brackets renamed (``left__data<0>``). Only names change, not logic.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

from amaranth.hdl import Array, Module, Signal, unsigned
from amaranth.lib import data, wiring
from amaranth.lib.wiring import In, Out

from golden.config import Config
from sim.hdl import verilog
from sim.synth import synthesize

ROOT = Path(__file__).resolve().parent.parent


def synth(component, name: str, workdir: Path, nodsp: bool = False) -> dict:
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    path = workdir / f"{name}.v"
    path.write_text(verilog(component, name))
    return synthesize(path, name, workdir, "-nodsp" if nodsp else "")


def path_kinds(workdir: Path, name: str) -> dict:
    """The cells along the longest path ``ltp`` reported: carry-chain cells (MUXCY/XORCY, named
    after the carry chain they came from) and the rest (LUTs, MUXF, DSP48)."""
    ltp = Path(workdir) / f"{name}.ltp.txt"
    kinds = {"carry": 0, "other": 0}
    for mo in re.finditer(r"\(via (\S+)\)", ltp.read_text() if ltp.exists() else ""):
        kinds["carry" if mo.group(1).endswith((".muxcy", ".xorcy")) else "other"] += 1
    return kinds


class WindowRead(wiring.Component):
    """The sliding-window alternative's read network (no cost logic): a window of
    lanes + levels - 1 pixels of I_l, loaded ``lanes`` pixels a cycle from a word read, and per lane
    a multiplexer choosing one of ``levels`` pixels by the lane's disparity offset."""

    def __init__(self, cfg: Config, lanes: int):
        self._cfg, self._lanes = cfg, lanes
        self._span = lanes + cfg.disp_levels - 1
        super().__init__({
            "word": In(data.ArrayLayout(unsigned(cfg.pixel_bits), lanes)),
            "offset": In(data.ArrayLayout(unsigned((cfg.disp_levels - 1).bit_length()), lanes)),
            "pixel": Out(data.ArrayLayout(unsigned(cfg.pixel_bits), lanes)),
        })

    def elaborate(self, platform):
        m = Module()
        cfg, lanes = self._cfg, self._lanes
        win = [Signal(cfg.pixel_bits, name=f"win{j}") for j in range(self._span + lanes)]
        m.d.sync += [win[j].eq(win[j + lanes]) for j in range(self._span)]
        m.d.sync += [win[self._span + k].eq(self.word[k]) for k in range(lanes)]
        for k in range(lanes):  # a multiplexer tree ($shiftx), the cheapest form Yosys maps
            m.d.sync += self.pixel[k].eq(Array(win[k:k + cfg.disp_levels])[self.offset[k]])
        return m


class TableLogic(wiring.Component):
    """The lane table of :mod:`rtl.fitness` as combinational logic (what LUTs would cost instead
    of the block-RAM ROM): t[k] and the block penalty from (phase, D)."""

    def __init__(self, cfg: Config, lanes: int):
        from rtl.fitness import lane_tables

        self._dbits, self._t, self._pen = lane_tables(cfg, lanes)
        self._cfg, self._lanes = cfg, lanes
        tw = max(int(abs(self._t).max()).bit_length() + 1, 2)
        self._tw = tw
        self._pw = max(1, int(self._pen.max()).bit_length())
        phases = cfg.spacing // lanes
        super().__init__({
            "index": In(self._dbits + max(0, (phases - 1).bit_length())),
            "t": Out(data.ArrayLayout(unsigned(tw), lanes)),
            "pen": Out(self._pw),
        })

    def elaborate(self, platform):
        m = Module()
        phases = self._cfg.spacing // self._lanes
        with m.Switch(self.index):
            for p in range(phases):
                for key in range(1 << self._dbits):
                    with m.Case(key | (p << self._dbits)):
                        m.d.comb += [self.t[k].eq(int(self._t[p, key, k]) & ((1 << self._tw) - 1))
                                     for k in range(self._lanes)]
                        m.d.comb += self.pen.eq(int(self._pen[p, key]))
        return m


def main(argv=None) -> int:
    from rtl.fitness import Fitness

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--lanes", type=int, nargs="*", default=[20])
    ap.add_argument("--window", action="store_true")
    ap.add_argument("--lut-squares", action="store_true")
    ap.add_argument("--table-logic", action="store_true")
    ap.add_argument("--out", type=Path, default=ROOT / "build" / "fitness_explore")
    args = ap.parse_args(argv)
    cfg = Config()
    for lanes in args.lanes:
        f = Fitness(cfg, lanes=lanes)
        wd = args.out / f"fitness_l{lanes}"
        res = synth(f, "fitness", wd)
        res["path"] = path_kinds(wd, "fitness")
        res.pop("cells")
        print(json.dumps({"design": f"fitness lanes={lanes} depth={f.depth} min_depth={f.min_depth}", **res}),
              flush=True)
        if args.lut_squares:
            res = synth(f, "fitness", args.out / f"fitness_l{lanes}_nodsp", nodsp=True)
            res.pop("cells")
            name = f"fitness lanes={lanes}, squares in LUTs (-nodsp)"
            print(json.dumps({"design": name, **res}), flush=True)
    if args.window:
        for lanes in args.lanes:
            wd = args.out / f"window_l{lanes}"
            res = synth(WindowRead(cfg, lanes), "window", wd)
            res["path"] = path_kinds(wd, "window")
            res.pop("cells")
            print(json.dumps({"design": f"sliding-window read network lanes={lanes}", **res}), flush=True)
    if args.table_logic:
        for lanes in args.lanes:
            wd = args.out / f"table_l{lanes}"
            res = synth(TableLogic(cfg, lanes), "table", wd)
            res.pop("cells")
            print(json.dumps({"design": f"lane table as LUT logic lanes={lanes}", **res}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
