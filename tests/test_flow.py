"""The Virtex-4 toolflow: ``seeing-eye verilog``, ``ise`` and ``synth`` (sim/flow.py), the board wrapper
(rtl/board.py) and the logic-depth analysis (sim/synth.py).

Cost: one ``seeing-eye verilog`` run in this process and one in another (about 15 s each), one ISE
plan (5 s), one Yosys synthesis of the smoother (about 10 s), short Amaranth simulations of the
serialiser. The board's own synthesis in both modes is ``slow`` (minutes)."""

from __future__ import annotations

import hashlib
import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from amaranth.back import verilog as amaranth_verilog
from amaranth.hdl import Elaboratable, Module, Signal, signed
from amaranth.sim import Simulator

from cli import main
from golden.config import preset
from golden.frame import match_frame
from rtl.board import (
    PACKAGE_IO,
    WORD_BITS,
    Board,
    FX60Platform,
    LineSerialiser,
    SelectRegister,
    packet_words,
    placeholder_pins,
    sel_reset,
)
from rtl.line_engine import times_const
from rtl.smoother import Smoother
from sim import flow, synth
from sim.hdl import ROOT, verilog
from sim.host_model import HostRandom
from sim.synth import path_depths, synthesize

DOCS = ROOT / "docs" / "flow.md"


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# ---- seeing-eye verilog ---------------------------------------------------------------------------

@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    out = tmp_path_factory.mktemp("verilog") / "v"
    assert main(["verilog", "--out", str(out)]) == 0
    return out


def test_verilog_writes_every_block_and_a_manifest(sources):
    names = {flow.module_name(b.name) + ".v" for b in flow.BLOCKS}
    assert {p.name for p in sources.iterdir()} == names | {"manifest.json"}
    manifest = json.loads((sources / "manifest.json").read_text())
    assert manifest["mode"] == "paper" and manifest["top"] == "seeing_eye_top"
    assert {f["file"] for f in manifest["files"]} == names
    for f in manifest["files"]:
        data = (sources / f["file"]).read_bytes()
        assert hashlib.sha256(data).hexdigest() == f["sha256"] and len(data) == f["bytes"]
        assert re.search(rf"^module {f['top']}\(", data.decode(), re.M), f["file"]


#: The blocks that hold every other: the board (Top, engine, every block of the paper) and the
#: vibrator driver, which is outside it. The slow suite regenerates every file.
ALL_LOGIC = ["board", "haptic"]


@pytest.mark.parametrize("blocks", [ALL_LOGIC, pytest.param(None, marks=pytest.mark.slow, id="every-file")],
                         ids=["board-haptic", "every-file"])
def test_verilog_is_byte_identical_from_another_process(sources, tmp_path, blocks):
    """A second run in a fresh interpreter with another hash seed (set and dict orders of names),
    elaborating anew (not reading build/verilog/, which the first run may have filled)."""
    env = dict(os.environ, PYTHONHASHSEED="12345", SEEING_EYE_VERILOG_CACHE="0")
    if blocks is None:
        cmd = ["-m", "cli", "verilog", "--out", str(tmp_path / "v")]
    else:  # the same writer as the command, for the files that hold all the logic
        (tmp_path / "v").mkdir()
        code = ("import sys; from pathlib import Path; from golden.config import preset; "
                "from sim.flow import write_sources; "
                f"write_sources(preset('paper'), Path(sys.argv[1]), names={blocks!r})")
        cmd = ["-c", code, str(tmp_path / "v")]
    res = subprocess.run([sys.executable, *cmd], cwd=ROOT, env=env, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    a = sorted(p.name for p in (tmp_path / "v").iterdir() if p.suffix == ".v")
    if blocks is None:
        assert a == sorted(p.name for p in sources.glob("*.v"))
    else:
        assert a == sorted(flow.module_name(b) + ".v" for b in blocks)
    differ = [n for n in a if (sources / n).read_bytes() != (tmp_path / "v" / n).read_bytes()]
    assert not differ, f"not deterministic: {differ}"


def test_verilog_has_no_absolute_paths(sources):
    for p in sources.iterdir():
        text = p.read_text()
        assert str(ROOT) not in text and str(sources) not in text, p.name
        assert flow.absolute_paths(text) == [], p.name


def test_verilog_has_no_systemverilog(sources):
    for p in sources.glob("*.v"):
        assert flow.systemverilog_constructs(p.read_text()) == [], p.name


def test_icarus_compiles_the_top_level_and_board_as_verilog_2001(sources, tmp_path):
    for top in ("seeing_eye_top", "seeing_eye_board"):
        res = subprocess.run(["iverilog", "-g2001", "-o", str(tmp_path / f"{top}.vvp"), "-s", top,
                              str(sources / f"{top}.v")], capture_output=True, text=True)
        assert res.returncode == 0 and not res.stderr.strip(), res.stderr


def test_icarus_in_verilog_2001_mode_refuses_systemverilog(tmp_path):
    """The check above means something: -g2001 rejects what a SystemVerilog back end would write."""
    bad = tmp_path / "sv.v"
    bad.write_text("module sv(input clk, output logic q);\n  always_comb q = '0;\nendmodule\n")
    res = subprocess.run(["iverilog", "-g2001", "-o", str(tmp_path / "sv.vvp"), str(bad)],
                         capture_output=True, text=True)
    assert res.returncode != 0


def test_systemverilog_check_finds_constructs_but_not_in_comments_names_or_strings():
    good = ('/* Generated by Yosys: logic always_comb */\nmodule m(a, y);\n  input [3:0] a;\n'
            '  output [3:0] y;\n  wire \\logic.int ;\n  (* src = "x ++ logic" *)\n'
            '  assign y = a + 4\'h1; // bit int\n  reg [7:0] r = 8\'h00;\n'
            '  always @* r = a / 2;\nendmodule\n')
    assert flow.systemverilog_constructs(good) == []
    for snippet in ("always_comb y = a;", "logic [3:0] t;", "assign y = '0;", "i++;", "y += 1;",
                    "typedef struct packed { bit a; } t;", "x = $clog2(8);", "int k;"):
        assert flow.systemverilog_constructs(f"module m;\n{snippet}\nendmodule\n"), snippet


def test_absolute_path_check_finds_paths():
    assert flow.absolute_paths("/* src = \"/home/me/x.py:3\" */")
    assert flow.absolute_paths(f"// {ROOT}/rtl/top.py")
    assert flow.absolute_paths("assign y = a / b; /* 8'h0 */") == []


def test_tidy_drops_only_the_compiler_path_of_the_yosys_banner():
    line = ("/* Generated by Yosys 0.71 (git sha1 b4c586fd3, Release, Clang /home/runner/work/x/bin/clang++ "
            "23.1.0) */\nmodule m; endmodule\n")
    assert flow.tidy(line) == "/* Generated by Yosys 0.71 (git sha1 b4c586fd3) */\nmodule m; endmodule\n"


# ---- seeing-eye ise -------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def ise(tmp_path_factory):
    out = tmp_path_factory.mktemp("ise") / "plan"
    assert main(["ise", "--out", str(out)]) == 0
    return out


def test_ise_plan_has_its_files_for_the_xc4vfx60(ise):
    names = {p.name for p in ise.iterdir()}
    assert {"seeing_eye.v", "seeing_eye.xst", "seeing_eye.prj", "seeing_eye.ucf", "build_seeing_eye.sh",
            "pins.csv"} <= names
    xst = (ise / "seeing_eye.xst").read_text()
    assert "-p xc4vfx60ff672-10" in xst and "-top seeing_eye" in xst and "-ifn seeing_eye.prj" in xst
    assert "verilog work seeing_eye.v" in (ise / "seeing_eye.prj").read_text()
    script = (ise / "build_seeing_eye.sh").read_text()
    steps = [script.index(f'"${tool}"') for tool in ("XST", "NGDBUILD", "MAP", "PAR", "BITGEN")]
    assert steps == sorted(steps)
    v = (ise / "seeing_eye.v").read_text()
    assert re.search(r"^module seeing_eye\(", v, re.M) and "STARTUP_VIRTEX4" in v
    assert flow.systemverilog_constructs(v) == [] and flow.absolute_paths(v) == []


def test_ise_ucf_constrains_the_clock_pin_to_100_mhz(ise):
    ucf = (ise / "seeing_eye.ucf").read_text()
    clk = re.search(r'NET "(\w+)" LOC=TBD_CLK100;', ucf).group(1)
    assert re.search(rf'NET "{clk}" TNM_NET="(PRD{clk})";', ucf)
    assert re.search(rf'TIMESPEC "TS{clk}"=PERIOD "PRD{clk}" 10(\.0)? ns HIGH 50%;', ucf)


def test_ise_pins_are_named_placeholders_that_fit_the_package(ise):
    ucf = (ise / "seeing_eye.ucf").read_text()
    locs = re.findall(r"LOC=([^;\s]+);", ucf)
    cfg = preset("paper")
    # 79, and the random-FIFO port (28 pins) of each line engine after the first (issue 17)
    assert len(locs) == len(placeholder_pins(cfg)) == 78 + 28 * (cfg.engines - 1)
    assert len(locs) <= PACKAGE_IO[FX60Platform.package]
    assert len(set(locs)) == len(locs)
    for loc in locs:
        assert loc.startswith("TBD_"), loc
        assert not re.fullmatch(r"[A-Z]{1,2}\d{1,2}", loc), loc   # what a real FF672 ball looks like
    assert "IOSTANDARD" not in ucf.split("# Every LOC")[0]
    rows = (ise / "pins.csv").read_text().splitlines()[1:]
    assert sorted(r.split(",")[0] for r in rows) == sorted(locs)


def test_docs_list_every_placeholder_pin_group():
    text = DOCS.read_text()
    for group in sorted({re.sub(r"\d+$", "", pin) for pin, _, _ in placeholder_pins(preset("paper"))}):
        assert f"`{group}" in text, group


def test_ise_unknown_mode_is_a_one_line_error_and_writes_nothing(tmp_path, capsys):
    code, out, err = run(["ise", "--mode", "fastest", "--out", str(tmp_path / "p")], capsys)
    assert code == 2 and err.count("\n") == 1 and "unknown mode 'fastest'" in err and out == ""
    assert not (tmp_path / "p").exists()


# ---- seeing-eye synth -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def smoother_yosys(tmp_path_factory):
    """One real Yosys run: the smoother's raw synthesis result."""
    work = tmp_path_factory.mktemp("smoother")
    (work / "s.v").write_text(flow.tidy(verilog(Smoother(preset("paper")), "seeing_eye_smoother")))
    return synthesize(work / "s.v", "seeing_eye_smoother", work)


def _fake(result):
    return lambda path, top, work: json.loads(json.dumps(result))


def test_synth_report_fields_and_percentages(smoother_yosys, tmp_path):
    rep = flow.synth_report(preset("paper"), tmp_path, top="smoother", blocks=[],
                            synthesize=_fake(smoother_yosys))
    for key in ("device", "LUT4", "FF", "RAMB16", "DSP48", "MUXF", "capacity", "percent", "logic_levels",
                "lut_levels", "carry_chain", "fits", "blocks"):
        assert key in rep, key
    assert rep["device"] == "xc4vfx60" and rep["fits"] is True
    assert rep["capacity"] == {"LUT4": 50560, "LUT4_ram": 25280, "FF": 50560, "RAMB16": 232, "DSP48": 128,
                               "MUXF": 50560, "MUXF5": 25280, "MUXFX": 25280, "IO": 352}
    assert rep["RAMB16"] == 1 and 50 < rep["LUT4"] < 1000 and 50 < rep["FF"] < 1000  # the ROM, a pipeline
    for k in ("LUT4", "FF", "RAMB16", "DSP48", "MUXF"):
        assert rep["percent"][k] == round(100 * rep[k] / rep["capacity"][k], 2)
    assert 0 < rep["lut_levels"] <= rep["logic_levels"]
    assert rep["lut_path"]["LUT"] == rep["lut_levels"]
    assert json.loads((tmp_path / "report.json").read_text()) == json.loads(json.dumps(rep))
    md = (tmp_path / "report.md").read_text()
    assert f"| LUT4 | {rep['LUT4']} | 50560 |" in md and "| `smoother` |" in md


def test_synth_fails_with_status_1_when_a_resource_exceeds_the_device(smoother_yosys, tmp_path, capsys,
                                                                      monkeypatch):
    tiny = {"LUT4": 10, "LUT4_ram": 10**6, "FF": 10**6, "RAMB16": 0, "DSP48": 128, "MUXF": 10**6,
            "MUXF5": 10**6, "MUXFX": 10**6, "IO": 352}
    monkeypatch.setattr("sim.synth.synthesize", _fake(smoother_yosys))
    monkeypatch.setattr(flow, "capacity", lambda package="ff672": tiny)
    out = tmp_path / "s"
    code, stdout, err = run(["synth", "--top", "smoother", "--blocks", "none", "--out", str(out)], capsys)
    assert code == 1
    assert err.strip().splitlines()[-1] == (f"seeing-eye synth: error: exceeds the XC4VFX60: smoother: "
                                            f"LUT4 {smoother_yosys['LUT4']} > 10, RAMB16 1 > 0")
    rep = json.loads((out / "report.json").read_text())   # the report is kept, to see what overflowed
    assert rep["fits"] is False and "NO: LUT4" in (out / "report.md").read_text()


def test_synth_succeeds_with_status_0_within_the_device(smoother_yosys, tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("sim.synth.synthesize", _fake(smoother_yosys))
    code, stdout, err = run(["synth", "--top", "smoother", "--blocks", "gene_bank,smoother",
                             "--out", str(tmp_path / "s")], capsys)
    assert code == 0, err
    rep = json.loads((tmp_path / "s" / "report.json").read_text())
    assert list(rep["blocks"]) == ["smoother", "gene_bank"] and rep["design"] == "seeing_eye_smoother"
    assert "LUT4" in stdout and "wrote" in stdout


def test_over_capacity_counts_pins_only_for_the_board():
    cap = flow.capacity()
    counts = {"LUT4": 50561, "FF": 50560, "RAMB16": 233, "DSP48": 0, "MUXF": 0, "MUXF5": 0, "MUXFX": 0,
              "IO": 447}
    assert flow.over_capacity(counts, cap, pins=False) == ["LUT4 50561 > 50560", "RAMB16 233 > 232"]
    assert flow.over_capacity(counts, cap, pins=True)[-1] == "IO 447 > 352"
    assert flow.over_capacity({**counts, "LUT4": 50560, "RAMB16": 232}, cap, pins=False) == []


def test_distributed_ram_counts_as_luts_and_against_the_slicems():
    stat = ("     100   LUT4\n      20   LUT3\n     320   RAM16X1D\n       4   RAM32X1S\n"
            "       2   RAMB16\n")
    res = synth.summarize(stat)
    assert (res["LUT4_logic"], res["LUT4_ram"], res["LUT4"]) == (120, 2 * 320 + 2 * 4, 120 + 648)
    assert res["distributed_RAM"] == 324 and res["RAMB16"] == 2
    with pytest.raises(RuntimeError, match="RAM16X9Q"):
        synth.summarize("       1   RAM16X9Q\n")
    cap = flow.capacity()
    counts = {"LUT4": 30000, "LUT4_ram": 25281, "FF": 0, "RAMB16": 0, "DSP48": 0, "MUXF": 0, "MUXF5": 0,
              "MUXFX": 0, "IO": 0}
    assert flow.over_capacity(counts, cap, pins=False) == ["LUT4_ram 25281 > 25280"]


def test_check_fits_names_every_design_over(tmp_path):
    rep = {"device": "xc4vfx60", "blocks": {"a": {"over_capacity": []}, "b": {"over_capacity": ["FF 9 > 8"]}}}
    with pytest.raises(flow.FlowError, match=r"^exceeds the XC4VFX60: b: FF 9 > 8$"):
        flow.check_fits(rep)
    flow.check_fits({"device": "xc4vfx60", "blocks": {"a": {"over_capacity": []}}})


@pytest.mark.parametrize("argv,message", [
    (["synth", "--blocks", "smoother,gpu"], "--blocks 'smoother,gpu': unknown block 'gpu'"),
    (["synth", "--top", "cpu"], "--top 'cpu': choose one of board, top"),
    (["synth", "--mode", "x"], "unknown mode 'x'"),
    (["verilog", "--mode", "x"], "unknown mode 'x'"),
])
def test_bad_input_is_a_one_line_error_with_status_2(argv, message, tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, err = run(argv + ["--out", str(out)], capsys)
    assert code == 2 and message in err and err.count("\n") == 1 and "Traceback" not in err
    assert not out.exists()


def test_output_folder_that_is_a_file_is_a_user_error(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    code, _, err = run(["verilog", "--out", str(f / "v")], capsys)
    assert code == 2 and "is not a folder" in err


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["paper", "segment"])
def test_board_synthesis_fits_the_xc4vfx60(mode, tmp_path, capsys):
    """The real thing (about two minutes a mode): the board as it goes on the chip."""
    code, _, err = run(["synth", "--mode", mode, "--blocks", "none", "--out", str(tmp_path / "s")], capsys)
    assert code == 0, err
    rep = json.loads((tmp_path / "s" / "report.json").read_text())
    pins = 78 + 28 * (preset(mode).engines - 1)  # each line engine after the first: 28 (issue 17)
    assert rep["fits"] and rep["design"] == "seeing_eye_board" and rep["IO"] == pins
    assert rep["RAMB16"] > 0 and rep["DSP48"] > 0 and rep["logic_levels"] > rep["lut_levels"] > 0


# ---- path depths ----------------------------------------------------------------------------------

def _cell(type_, ins, outs):
    dirs = {**{p: "input" for p in ins}, **{p: "output" for p in outs}}
    return {"type": type_, "port_directions": dirs, "connections": {**ins, **outs}}


def test_path_depths_separate_luts_carry_chains_and_dsp():
    # a -> LUT -> MUXF5 -> MUXCY -> MUXCY -> MUXCY -> XORCY -> LUT -> DSP48 -> LUT; and a 2-LUT side path
    cells = {
        "l0": _cell("LUT4", {"I0": [2]}, {"O": [3]}),
        "f0": _cell("MUXF5", {"I0": [3], "I1": [3], "S": [2]}, {"O": [4]}),
        "c0": _cell("MUXCY", {"CI": ["0"], "DI": [2], "S": [4]}, {"O": [5]}),
        "c1": _cell("MUXCY", {"CI": [5], "DI": [2], "S": [2]}, {"O": [6]}),
        "c2": _cell("MUXCY", {"CI": [6], "DI": [2], "S": [2]}, {"O": [7]}),
        "x2": _cell("XORCY", {"CI": [7], "LI": [2]}, {"O": [8]}),
        "l1": _cell("LUT2", {"I0": [8], "I1": [2]}, {"O": [9]}),
        "d0": _cell("DSP48", {"A": [9, 2]}, {"P": [10]}),
        "l2": _cell("LUT1", {"I0": [10]}, {"O": [11]}),
        "s0": _cell("LUT3", {"I0": [2]}, {"O": [12]}),
        "s1": _cell("LUT3", {"I0": [12]}, {"O": [13]}),
        "inv": _cell("INV", {"I": [13]}, {"O": [14]}),
    }
    d = path_depths({"modules": {"t": {"cells": cells}}}, "t")
    assert d["lut_levels"] == 3 and d["carry_chain"] == 3 and d["dsp48_levels"] == 1
    assert d["lut_path"] == {"LUT": 3, "MUXF": 1, "carry": 4, "DSP48": 1, "cells": 9}
    assert d["cell_path"] == d["lut_path"] == d["dsp48_path"]


def test_path_depths_tell_the_longest_path_from_the_deepest_in_luts():
    # four LUTs in a row; beside them a LUT, a 6-bit carry chain and an XORCY (8 cells, 1 LUT)
    cells = {f"l{k}": _cell("LUT4", {"I0": [10 + k]}, {"O": [11 + k]}) for k in range(4)}
    cells["m"] = _cell("LUT2", {"I0": [2]}, {"O": [30]})
    for k in range(6):
        cells[f"c{k}"] = _cell("MUXCY", {"CI": [30 + k] if k else ["0"], "S": [30]}, {"O": [31 + k]})
    cells["x"] = _cell("XORCY", {"CI": [36], "LI": [2]}, {"O": [40]})
    d = path_depths({"modules": {"t": {"cells": cells}}}, "t")
    assert d["lut_levels"] == 4 and d["lut_path"] == {"LUT": 4, "MUXF": 0, "carry": 0, "DSP48": 0, "cells": 4}
    assert d["cell_path"] == {"LUT": 1, "MUXF": 0, "carry": 7, "DSP48": 0, "cells": 8}
    assert d["carry_chain"] == 6 and d["dsp48_levels"] == 0 and d["dsp48_path"] is None


def test_path_depths_refuse_a_combinational_loop():
    cells = {"a": _cell("LUT1", {"I0": [3]}, {"O": [2]}), "b": _cell("LUT1", {"I0": [2]}, {"O": [3]})}
    with pytest.raises(RuntimeError, match="combinational loop"):
        path_depths({"modules": {"t": {"cells": cells}}}, "t")


# ---- the board wrapper ----------------------------------------------------------------------------

SMALL = preset("paper", width=80, height=6)   # 4 beats of 20 pixels a line


def _serialise(cfg, lines, feed, ready, cycles, at=None):
    """Run a LineSerialiser: ``feed`` maps a cycle to (beat payload dict, done stats or None), the
    cycle a beat is offered first; the producer keeps offering it until ``i.ready`` takes it (the
    Top's output FIFO), and a line's ``done`` goes with its last beat's taking. ``ready(cycle)`` is
    the consumer. Returns the words taken and ``i.ready`` per cycle; the cycles at which the words
    were taken go to ``at`` if given."""
    dut = LineSerialiser(cfg, lines=lines)
    taken, accepting = [], []
    at = [] if at is None else at
    queue = sorted(feed.items())

    async def bench(ctx):
        for t in range(cycles):
            head = queue[0] if queue and queue[0][0] <= t else None
            beat, stats = head[1] if head else (None, None)
            ctx.set(dut.i.valid, beat is not None)
            if beat is not None:
                ctx.set(dut.i.payload, beat)
            took = beat is not None and ctx.get(dut.i.ready)
            ctx.set(dut.done, took and stats is not None)
            if stats is not None:
                ctx.set(dut.cycles, stats[0])
                ctx.set(dut.generations, stats[1])
                ctx.set(dut.best_cost, stats[2])
            r = ready(t)
            ctx.set(dut.o.ready, r)
            if r and ctx.get(dut.o.valid):
                p = ctx.get(dut.o.payload)
                taken.append((p.data, p.first, p.last))
                at.append(t)
            accepting.append(ctx.get(dut.i.ready))
            if took:
                queue.pop(0)
            await ctx.tick()

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(bench)
    sim.run()
    return taken, accepting


def _lines(cfg, rng, n, start=0, gap=lambda k: 0):
    """Feed schedule and expected packets of n lines of random disparities and statistics."""
    beats = cfg.width // cfg.lanes
    lo, hi = cfg.disp_min * cfg.spacing, cfg.disp_max * cfg.spacing
    feed, expect, t = {}, [], start
    for k in range(n):
        line = int(rng.integers(0, cfg.height))
        disp = rng.integers(lo - 40, hi + 1, cfg.width)   # negative values too: sign extension
        stats = (int(rng.integers(0, 2**32)), int(rng.integers(0, cfg.generations + 1)),
                 int(rng.integers(0, 2**cfg.cost_bits)))
        for j in range(beats):
            beat = {"pixels": [int(v) for v in disp[j * cfg.lanes:(j + 1) * cfg.lanes]], "line": line,
                    "beat": j, "last": j == beats - 1}
            feed[t] = (beat, stats if j == beats - 1 else None)
            t += 1
        t += gap(k)
        words = ([line] + [int(v) & 0xFFFF for v in disp]
                 + [stats[0] & 0xFFFF, stats[0] >> 16, stats[1], stats[2] & 0xFFFF, stats[2] >> 16])
        expect += [(w, int(i == 0), int(i == len(words) - 1)) for i, w in enumerate(words)]
    return feed, expect, t


def test_serialiser_sends_each_line_as_one_packet_under_backpressure(rng):
    cfg = SMALL
    # lines at least ``width`` cycles apart, as the cameras deliver them; the consumer takes 60 %
    beats = cfg.width // cfg.lanes
    feed, expect, t_end = _lines(cfg, rng, 5, gap=lambda k: cfg.width - beats + int(rng.integers(0, 60)))
    stall = rng.random(4000) < 0.4
    taken, _ = _serialise(cfg, 4, feed, lambda t: not stall[t], 4000)
    assert len(expect) == 5 * packet_words(cfg)
    first_bad = next((i for i, (a, b) in enumerate(zip(taken, expect)) if a != b), None)
    assert first_bad is None, f"word {first_bad}: got {taken[first_bad]}, expected {expect[first_bad]}"
    assert len(taken) == len(expect)


def test_serialiser_latency_and_back_to_back_packets(rng):
    cfg = SMALL
    beats, n = cfg.width // cfg.lanes, packet_words(cfg)
    feed, expect, _ = _lines(cfg, rng, 2)   # the two lines' beats on cycles 0 .. 2 * beats - 1
    at = []
    taken, _ = _serialise(cfg, 4, feed, lambda t: True, 2 * n + 20, at)
    assert taken == expect
    assert at[0] == (beats - 1) + 2                        # 2 cycles after the first line's done
    assert at == list(range(at[0], at[0] + 2 * n))         # every word, both packets, back to back


def test_serialiser_holds_exactly_its_lines_then_holds_the_producer(rng):
    cfg = SMALL
    beats = cfg.width // cfg.lanes
    feed, expect, _ = _lines(cfg, rng, 2)
    # nothing is taken until cycle 40: two lines fit in a 2-line buffer, all arrive intact
    taken, accepting = _serialise(cfg, 2, feed, lambda t: t >= 40, 40 + len(expect) + 20)
    assert taken == expect and all(accepting[:2 * beats])
    # a third line finds the buffer full: the serialiser stops taking beats (i.ready low) until the
    # consumer frees a line, and then the third line arrives intact too, nothing lost
    feed3, expect3, _ = _lines(cfg, rng, 3)
    taken, accepting = _serialise(cfg, 2, feed3, lambda t: False, 60)
    assert taken == [] and all(accepting[:2 * beats]) and not any(accepting[2 * beats + 1:])
    taken, accepting = _serialise(cfg, 2, feed3, lambda t: t >= 60, 60 + len(expect3) + 40)
    assert taken == expect3 and not accepting[50]


def test_serialiser_refuses_bad_parameters():
    with pytest.raises(ValueError, match="lines must be an integer of at least 2, not 1"):
        LineSerialiser(SMALL, lines=1)
    with pytest.raises(TypeError, match="cfg must be a golden.config.Config"):
        LineSerialiser("paper")
    assert WORD_BITS >= SMALL.disparity_bits


def test_select_register_resets_to_every_line_and_shifts_msb_first():
    cfg = SMALL
    dut = SelectRegister(cfg)
    start, stop, step = 3, 5, 2
    word = (start << 32) | (stop << 16) | step
    seen = {}

    async def bench(ctx):
        seen["reset"] = (ctx.get(dut.start), ctx.get(dut.stop), ctx.get(dut.step))
        for k in range(48):
            ctx.set(dut.shift, 1)
            ctx.set(dut.data, (word >> (47 - k)) & 1)
            await ctx.tick()
            if k == 46:
                seen["partial"] = ctx.get(dut.step)
        ctx.set(dut.shift, 0)
        ctx.set(dut.data, 1)
        await ctx.tick().repeat(3)  # holds while shift is low
        seen["loaded"] = (ctx.get(dut.start), ctx.get(dut.stop), ctx.get(dut.step))

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(bench)
    sim.run()
    assert seen["reset"] == (0, cfg.height, 1) and sel_reset(cfg) == (cfg.height << 16) | 1
    assert seen["partial"] == (word >> 1) & 0xFFFF   # one bit short: everything one place lower
    assert seen["loaded"] == (start, stop, step)


def test_board_pin_count_is_what_the_docs_say():
    n = len(placeholder_pins(preset("paper")))
    assert f"{n} pins" in DOCS.read_text()
    assert n <= PACKAGE_IO["ff672"]



class _BoardBench(Elaboratable):
    """The board with the host's random generator (sim/host_model.py) on its ``rnd`` port, one per
    line engine (issue 17: the paper preset's engines each have their own)."""

    def __init__(self, cfg, seed):
        self.board = Board(cfg, lines=2)
        self.hosts = [HostRandom() for _ in range(cfg.engines)]
        self.seed = seed

    def elaborate(self, platform):
        m = Module()
        b = self.board
        m.submodules.board = b
        one = len(self.hosts) == 1
        for e, h in enumerate(self.hosts):
            m.submodules[f"host{e}"] = h
            rnd, index, start = (b.rnd, b.line_index, b.line_start) if one else \
                (b.rnd[e], b.line_index[e], b.line_start[e])
            m.d.comb += [h.seed.eq(self.seed), h.line.eq(index), h.go.eq(start), h.gap.eq(0),
                         h.enable.eq(1), rnd.valid.eq(h.o.valid), rnd.payload.eq(h.o.payload),
                         h.o.ready.eq(rnd.ready)]
        return m


def _board_frame(cfg, left, right, seed, sel, rng, max_cycles):
    """One frame through the board: the selection shifted in first, both cameras at the pace of
    ``line_ready``, the packets taken with random back-pressure. Returns the words and the cycles."""
    dut = _BoardBench(cfg, seed)
    b = dut.board
    words, state = [], {}
    word = (sel.start << 32) | (sel.stop << 16) | sel.step
    stall = rng.random(max_cycles) < 0.3

    async def bench(ctx):
        for k in range(48):
            ctx.set(b.sel_shift, 1)
            ctx.set(b.sel_data, (word >> (47 - k)) & 1)
            await ctx.tick()
        ctx.set(b.sel_shift, 0)
        y = x = 0
        sending = False
        for t in range(max_cycles):
            if not sending and y < cfg.height and ctx.get(b.line_ready):
                sending, x = True, 0
            for cam, img in ((b.cam_left, left), (b.cam_right, right)):
                ctx.set(cam.valid, sending)
                if sending:
                    ctx.set(cam.payload, {"pixel": int(img[y, x]), "first": x == 0,
                                          "last": x == cfg.width - 1, "frame": x == 0 and y == 0})
            ctx.set(b.out.ready, not stall[t])
            if not stall[t] and ctx.get(b.out.valid):
                p = ctx.get(b.out.payload)
                words.append((p.data, p.first, p.last))
                if p.last and sum(w[2] for w in words) == len(sel):
                    break
            await ctx.tick()
            if sending:
                x += 1
                if x == cfg.width:
                    sending, y = False, y + 1
        state["cycles"] = t

    sim = Simulator(dut)
    sim.add_clock(1e-8)
    sim.add_testbench(bench)
    sim.run()
    return words, state


def _check_board_packets(cfg, words, state, golden, sel, max_cycles):
    n = packet_words(cfg)
    assert len(words) == n * len(sel), f"{len(words)} words in {state['cycles']} of {max_cycles} cycles"
    gens, costs = golden.per_line("generations"), golden.per_line("cost")
    packets = [words[j * n:(j + 1) * n] for j in range(len(sel))]
    # several line engines (issue 17) finish their lines in any order: each packet names its line
    by_line = {pk[0][0]: pk for pk in packets}
    assert sorted(by_line) == list(sel) if cfg.engines > 1 else [pk[0][0] for pk in packets] == list(sel)
    for k, y in enumerate(sel):
        pk = by_line[y]
        assert [w[1] for w in pk] == [1] + [0] * (n - 1) and [w[2] for w in pk] == [0] * (n - 1) + [1]
        d = np.array([w[0] for w in pk[1:1 + cfg.width]], dtype=np.int64)
        d = np.where(d >= 1 << (WORD_BITS - 1), d - (1 << WORD_BITS), d)   # sign-extended words
        expect = np.rint(golden.disparity[y] * cfg.spacing).astype(np.int64)
        bad = np.flatnonzero(d != expect)
        assert not len(bad), f"line {y} pixel {bad[0]}: board {d[bad[0]]}, golden {expect[bad[0]]}"
        cycles, g, cost = (pk[-5][0] | pk[-4][0] << 16, pk[-3][0], pk[-2][0] | pk[-1][0] << 16)
        assert (g, cost) == (int(gens[k]), int(costs[k])), f"line {y}"
        assert 0 < cycles < state["cycles"]


def _pair(cfg, rng, shift=5):
    tex = rng.integers(0, 256, (cfg.height, cfg.width + shift)).astype(np.uint8)
    return tex[:, shift:], tex[:, :cfg.width]


def test_board_sends_the_golden_disparity_of_the_selected_lines_as_packets(rng):
    """End to end through the board (segment GA, 80-pixel lines): shifted-in selection, cameras,
    host generator, engine, serialiser under back-pressure, against golden.frame.match_frame."""
    cfg = preset("segment", width=80, height=4)
    left, right = _pair(cfg, rng)
    seed, sel = 5, range(1, 4, 2)   # lines 1 and 3
    words, state = _board_frame(cfg, left, right, seed, sel, rng, 20000)
    _check_board_packets(cfg, words, state, match_frame(left, right, cfg, seed, list(sel)), sel, 20000)


@pytest.mark.slow
def test_board_runs_the_paper_ga_too(rng):
    """The paper's GA (100 generations a line: about 12,000 cycles, 20 s of simulation)."""
    cfg = preset("paper", width=80, height=2)
    left, right = _pair(cfg, rng)
    sel = range(0, 2, 1)
    words, state = _board_frame(cfg, left, right, 9, sel, rng, 60000)
    _check_board_packets(cfg, words, state, match_frame(left, right, cfg, 9, list(sel)), sel, 60000)


def test_output_stage_constant_products_are_exact_and_need_no_multiplier():
    """rtl.line_engine.times_const (issue 17: the output stage's products without DSP48s): x * k
    for every 9-bit signed x and k = 0..40, and no multiply in its Verilog."""
    x = Signal(signed(9))
    outs = [Signal(signed(16), name=f"p{k}") for k in range(41)]
    m = Module()
    m.d.comb += [o.eq(times_const(x, k)) for k, o in enumerate(outs)]

    async def bench(ctx):
        for v in range(-256, 256):
            ctx.set(x, v)
            assert [ctx.get(o) for o in outs] == [v * k for k in range(41)], v

    sim = Simulator(m)
    sim.add_testbench(bench)
    sim.run()

    assert " * " not in amaranth_verilog.convert(m, name="products", ports=[x, *outs], emit_src=False)
