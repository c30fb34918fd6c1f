"""The simulation plumbing (sim/hdl.py): SimSettings, the model cache and its key, run folders of their
own, and a process environment left as it was. A tiny counter on Icarus (builds in a second). And the
testbenches' ``pack`` and ``unpack`` (tb/common.py): exactly Amaranth's bits and fields
(``Layout.const``, a layout constant's fields) for the layouts the testbenches drive and read, with
values in and out of each field's range.

The counter's Verilog carries a fresh token per pytest run, so the first build of each test is a real
one and the cache is exercised, not just found full.
"""

from __future__ import annotations

import fnmatch
import os
import shutil
import subprocess
import sys
import threading
import uuid

import pytest
from hypothesis import given
from hypothesis import settings as hypothesis_settings
from hypothesis import strategies as st

from sim.hdl import MODEL_DONE, MODELS, ROOT, RUNS, SimSettings, build, model_key, run_cocotb, tool_env

try:
    import cocotb
    from cocotb.clock import Clock
    from cocotb.triggers import ReadOnly, RisingEdge
except ImportError:  # pragma: no cover - the host side needs no simulator
    cocotb = None

COUNTER = """module counter #(parameter STEP = 1) (input clk, input rst, output reg [7:0] q);
  // token {token}
  always @(posedge clk) q <= rst ? 8'd0 : q + STEP;
endmodule
"""

if cocotb:

    @cocotb.test()
    async def check_counter(dut):
        """The counter steps by STEP (given as SETTINGS_STEP) every cycle after reset."""
        step = int(os.environ["SETTINGS_STEP"])
        Clock(dut.clk, 10, unit="ns").start()
        dut.rst.value = 1
        await RisingEdge(dut.clk)
        await RisingEdge(dut.clk)
        dut.rst.value = 0
        for k in range(1, 6):
            await RisingEdge(dut.clk)
            await ReadOnly()
            assert int(dut.q.value) == (k * step) & 0xFF, f"cycle {k}: q {int(dut.q.value)}"


def _source(tmp_path, token):
    path = tmp_path / "counter.v"
    path.write_text(COUNTER.format(token=token))
    return path


def test_settings_normalised_and_checked():
    s = SimSettings("icarus", "counter", waves=False, parameters={"B": 2, "A": 1}, plusargs=["+x"])
    assert s.parameters == (("A", 1), ("B", 2)) and s.plusargs == ("+x",)
    same = SimSettings("icarus", "counter", waves=False, parameters=[("B", 2), ("A", 1)], plusargs=("+x",))
    assert s == same
    with pytest.raises(ValueError, match=r"^unknown simulator 'modelsim'; choose verilator or icarus$"):
        SimSettings("modelsim", "counter")


def test_key_follows_every_input():
    files = [("counter.v", COUNTER.format(token=0))]
    base = SimSettings("icarus", "counter", waves=False)
    key = model_key(base, files)
    assert key == model_key(SimSettings("icarus", "counter", waves=False), list(files))
    assert key == model_key(SimSettings("icarus", "counter", waves=False, plusargs=["+a"]), files), \
        "plusargs reach the run only"
    others = [model_key(SimSettings("verilator", "counter", waves=False), files),
              model_key(SimSettings("icarus", "other", waves=False), files),
              model_key(SimSettings("icarus", "counter", waves=False, parameters={"STEP": 2}), files),
              model_key(SimSettings("icarus", "counter", waves=True), files),
              model_key(base, [("counter.v", COUNTER.format(token=1))]),
              model_key(SimSettings("verilator", "counter", waves=False, build_args=["--timing"]), files)]
    assert len({key, *others}) == len(others) + 1


def test_build_once_run_apart(tmp_path):
    """Built once, reused by the second run; each run in its own folder, removed after passing; the
    process's environment and sys.path untouched."""
    src = _source(tmp_path, uuid.uuid4().hex)
    settings = SimSettings("icarus", "counter", waves=False, parameters={"STEP": 3})
    env_before, path_before = dict(os.environ), list(sys.path)
    first = run_cocotb(settings, "test_sim_settings", sources=[src], env={"SETTINGS_STEP": 3})
    second = run_cocotb(settings, "test_sim_settings", sources=[src], env={"SETTINGS_STEP": 3})
    assert dict(os.environ) == env_before and sys.path == path_before
    assert not first.model.reused and second.model.reused and second.model.build_s == 0
    assert first.model.folder == second.model.folder and first.model.folder.parent == MODELS
    assert (first.model.folder / MODEL_DONE).exists()
    assert first.folder != second.folder and first.folder.parent == RUNS
    assert not first.folder.exists() and not second.folder.exists()
    assert first.tests == second.tests == 1
    with pytest.raises(AssertionError, match=r"1 of 1 cocotb tests failed"):
        run_cocotb(settings, "test_sim_settings", sources=[src], env={"SETTINGS_STEP": 2})


def test_verilator_models_share_one_precompiled_header(tmp_path):
    """A Verilator model split into several C++ files (as every large one is) compiles them with the
    model-independent precompiled header (sim/verilated_pch.h), not one of its own, runs as before,
    and keeps no precompiled header (~90 MB each) once built."""
    src = _source(tmp_path, uuid.uuid4().hex)
    settings = SimSettings("verilator", "counter", waves=False, cxx_opt="-O0",
                           build_args=("--output-split", "100"))
    run = run_cocotb(settings, "test_sim_settings", sources=[src], env={"SETTINGS_STEP": 1})
    assert run.tests == 1 and not run.model.reused
    log = (run.model.folder / "build.log").read_text()
    assert "-include verilated_pch.h.fast -c" in log and "-include verilated_pch.h.slow -c" in log
    assert "Vtop__pch.h.fast" not in log and "Vtop__pch.h.slow" not in log
    assert (run.model.folder / "verilated_pch.h").exists()
    assert not list(run.model.folder.glob("*.gch"))
    # The C++ names the sources relative to the build folder, never by the temporary folder's
    # absolute path (which would make every build's text new to ccache); ccache's base folder is
    # the checkout, so a model built in another clone of the same layout reuses these compiles.
    generated = sorted(run.model.folder.glob("Vtop*.cpp")) + sorted(run.model.folder.glob("Vtop*.h"))
    assert len(generated) > 4
    for path in generated:
        text = path.read_text()
        assert str(MODELS) not in text and str(ROOT) not in text, f"{path.name} names an absolute path"
    assert any('"counter.v"' in path.read_text() for path in generated)
    if shutil.which("ccache"):
        assert tool_env()["CCACHE_BASEDIR"] == str(ROOT)


def test_concurrent_builds_share_nothing(tmp_path):
    """Two simultaneous builds of one new model: both succeed, one cache folder, no temporary left."""
    token = uuid.uuid4().hex
    src = _source(tmp_path, token)
    settings = SimSettings("icarus", "counter", waves=False)
    models, errors = [], []

    def one():
        try:
            models.append(build(settings, sources=[src]))
        except Exception as exc:  # noqa: BLE001 - reported below
            errors.append(exc)

    threads = [threading.Thread(target=one) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors, errors
    assert models[0].folder == models[1].folder and (models[0].folder / MODEL_DONE).exists()
    assert not [p for p in MODELS.iterdir() if p.name.startswith(f".{models[0].folder.name}-")]
    run = models[0].run("test_sim_settings", env={"SETTINGS_STEP": 1})
    assert run.tests == 1


def test_icarus_source_triggers_every_always_block_at_time_zero():
    """Icarus's copy keeps ``always @*`` (its ``always_comb`` looped without end on the top level)
    and gives each of Yosys's time-0 trigger registers an event at ``#0``; other registers and the
    rest of the text are unchanged."""
    from sim.hdl import icarus_source

    text = ("module m(input a, output reg y);\n"
            "  reg \\$auto$verilog_backend.cc:2542:dump_module$1  = 0;\n"
            "  reg [3:0] count = 4'h0;\n"
            "  always @* begin\n"
            "    if (\\$auto$verilog_backend.cc:2542:dump_module$1 ) begin end\n"
            "    y = a;\n"
            "  end\n"
            "endmodule\n")
    out = icarus_source(text)
    assert "always_comb" not in out and out.count("always @* begin") == 1
    assert "  initial #0 \\$auto$verilog_backend.cc:2542:dump_module$1 = 1'b1;\n" in out
    assert "reg [3:0] count = 4'h0;" in out and out.count("initial") == 1
    assert out.replace("  initial #0 \\$auto$verilog_backend.cc:2542:dump_module$1 = 1'b1;\n", "") == text


def test_icarus_source_drives_a_net_assigned_in_parts_by_one_concatenation():
    """A net Yosys assigns in parts that cover every bit becomes one concatenation of wires as wide as
    the parts (Icarus then needs no strength resolution, which cost 15 ms a line-engine cycle); a net
    assigned only in part, or in overlapping parts, and every other line are left as they are."""
    from sim.hdl import join_part_assigns

    text = ("module m(a, b, y, z, w);\n"
            "  input [7:0] a;\n  wire [7:0] a;\n  input b;\n  wire b;\n"
            "  output [11:0] y;\n  wire [11:0] y;\n"
            "  wire [3:0] z;\n  wire [3:0] w;\n  wire \\$5 ;\n"
            "  assign y[11:4] = a;\n  assign y[3] = b;\n  assign y[2:0] = 3'h5;\n"
            "  assign z[3:2] = a[1:0];\n  assign z[1] = b;\n"
            "  assign w[3:1] = a[2:0];\n  assign w[1:0] = a[7:6];\n"
            "  assign \\$5  = b;\n"
            "endmodule\n")
    out = join_part_assigns(text)
    assert ("  wire [7:0] \\$icarus_join$0 = a;\n  wire [0:0] \\$icarus_join$1 = b;\n"
            "  wire [2:0] \\$icarus_join$2 = 3'h5;\n"
            "  assign y = { \\$icarus_join$0 , \\$icarus_join$1 , \\$icarus_join$2  };\n") in out
    assert "assign y[" not in out
    kept = [line for line in text.splitlines() if not line.startswith("  assign y[")]
    assert [line for line in out.splitlines() if "icarus_join" not in line] == kept
    # two modules: each is joined on its own, with its own declarations
    two = join_part_assigns(text + text.replace("module m(", "module n("))
    assert two.count("assign y = {") == 2 and two.count("\\$icarus_join$0 = a;") == 2


def test_icarus_runs_a_net_assigned_in_parts_as_before(tmp_path):
    """The joined copy computes what the original does, truncation and extension of the parts
    included (Icarus, both texts, every input value)."""
    from sim.hdl import join_part_assigns, tool_env

    text = ("module m(a, b, y);\n  input [7:0] a;\n  wire [7:0] a;\n  input signed [1:0] b;\n"
            "  wire signed [1:0] b;\n  output [11:0] y;\n  wire [11:0] y;\n"
            "  assign y[11:8] = a;\n  assign y[7:3] = b;\n  assign y[2:0] = a[7:5];\n"
            "endmodule\n")
    bench = ("module tb;\n  reg [7:0] a; reg signed [1:0] b; wire [11:0] y;\n  m dut(a, b, y);\n"
             "  integer i, j;\n  initial begin\n"
             "    for (i = 0; i < 256; i = i + 1) for (j = 0; j < 4; j = j + 1) begin\n"
             "      a = i; b = j; #1 $display(\"%h\", y);\n    end\n  end\nendmodule\n")
    results = []
    for name, src in (("orig", text), ("joined", join_part_assigns(text))):
        assert name == "orig" or "assign y = {" in src
        (tmp_path / f"{name}.v").write_text(src + bench)
        vvp = tmp_path / f"{name}.vvp"
        subprocess.run(["iverilog", "-g2005", "-o", str(vvp), str(tmp_path / f"{name}.v")], check=True,
                       env=tool_env())
        results.append(subprocess.run(["vvp", "-n", str(vvp)], check=True, capture_output=True, text=True,
                                      env=tool_env()).stdout.split())
    assert len(results[0]) == 1024 and results[0] == results[1]


def test_cocotb_rewrites_the_asserts_of_the_test_modules_only():
    """cocotb's default rewrites every imported module (seconds of CPU per simulation without cached
    byte code); the simulators get a pattern that keeps the testbench modules' assert messages."""
    patterns = tool_env()["COCOTB_REWRITE_ASSERTION_FILES"].split()
    rewritten = {n for n in ("test_line_engine.py", "cosim_test.py", "colorconv.py", "ga.py", "hdl.py")
                 if any(fnmatch.fnmatch(n, p) for p in patterns)}
    assert rewritten == {"test_line_engine.py", "cosim_test.py"}


def test_cached_verilog_elaborates_once_per_key(monkeypatch, tmp_path):
    """build/verilog/ (sim.hdl.cached_verilog): a second call with the same key reads the first's text
    without elaborating; another key, or SEEING_EYE_VERILOG_CACHE=0, elaborates anew; the text equals
    sim.hdl.verilog's."""
    from amaranth.hdl import Module
    from amaranth.lib import wiring
    from amaranth.lib.wiring import In, Out

    from sim import hdl
    from sim.hdl import cached_verilog, verilog

    monkeypatch.setattr(hdl, "VERILOG_CACHE", tmp_path / "verilog")

    class Inc(wiring.Component):
        def __init__(self):
            super().__init__({"a": In(8), "y": Out(8)})

        def elaborate(self, platform):
            m = Module()
            m.d.comb += self.y.eq(self.a + 1)
            return m

    made = []

    def make():
        made.append(1)
        return Inc()

    token = uuid.uuid4().hex  # a fresh key per pytest run: the first call is a real elaboration
    first = cached_verilog(make, "inc", ["Inc", token])
    assert first == verilog(Inc(), "inc") and len(made) == 1
    assert cached_verilog(make, "inc", ["Inc", token]) == first and len(made) == 1
    assert cached_verilog(make, "inc", ["Inc", token, 2]) == first and len(made) == 2
    assert len(list((tmp_path / "verilog").glob("inc-*.v"))) == 2
    monkeypatch.setenv("SEEING_EYE_VERILOG_CACHE", "0")
    assert cached_verilog(make, "inc", ["Inc", token]) == first and len(made) == 3


# ---- the testbenches' pack and unpack (tb/common.py) --------------------------------------------
LAYOUT_NAMES = ("state", "condition", "pixel", "word_segment", "segment", "total", "signed")


def _layout(name):
    """The layouts the testbenches drive and read (imported here, not at the top: this module is
    also the counter's cocotb test module, imported in every simulation of it)."""
    from amaranth.lib import data

    from golden.config import Config, preset
    from rtl.control import condition_layout, state_layout
    from rtl.fitness import segment_layout, total_layout
    from rtl.smoother import pixel_layout, word_layout

    return {
        "state": state_layout, "condition": condition_layout,
        "pixel": lambda: pixel_layout(Config()), "word_segment": lambda: word_layout(preset("segment")),
        "segment": lambda: segment_layout(preset("segment"), 4), "total": lambda: total_layout(Config(), 4),
        "signed": lambda: data.StructLayout({"a": data.signed(5), "b": data.unsigned(3),
                                             "c": data.signed(1)}),
    }[name]()


def _plain(layout):
    from amaranth.hdl import ShapeCastable

    return [name for name, field in layout if not isinstance(field.shape, ShapeCastable)]


@pytest.mark.parametrize("name", LAYOUT_NAMES)
@hypothesis_settings(max_examples=150, deadline=None)
@given(data_=st.data())
def test_pack_and_unpack_are_amaranths(name, data_):
    from common import pack, unpack

    layout = _layout(name)
    names = _plain(layout)
    fields = data_.draw(st.dictionaries(st.sampled_from(names), st.integers(-(1 << 40), 1 << 40)))
    assert pack(layout, **fields) == layout.const(fields).as_bits()
    bits = data_.draw(st.integers(0, (1 << layout.size) - 1))
    const = layout.from_bits(bits)
    assert unpack(layout, bits) == {field: const[field] for field in names}


def test_pack_falls_back_to_amaranth_for_a_nested_layout():
    """An array field (the fitness citizen's genes) is packed by Layout.const itself."""
    from common import pack
    from golden.config import Config
    from rtl.fitness import tagged_citizen_layout

    layout = tagged_citizen_layout(Config(), 4)
    genes = list(range(-16, 16))
    assert pack(layout, genes=genes, tag=9) == layout.const({"genes": genes, "tag": 9}).as_bits()
    with pytest.raises(ValueError, match="not a part of the layout"):
        pack(layout, nope=1)
