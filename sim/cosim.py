"""Full-frame co-simulation of the top level against the golden model (``seeing-eye sim``).

Flow: the stereo pair (camera pixels, 8-bit grey) is written as hex files; the top level and the
host's random generator (one per line engine, :class:`sim.host_model.HostedTop`) are elaborated to
Verilog beside the hand-written harness
``sim/verilog/cosim_tb.v``; the harness runs one frame under cocotb (Verilator or Icarus) or under
Verilator's own C++ main (``native``), and writes every disparity beat and every line's statistics
to a text file; the record is parsed and each line compared with :func:`golden.frame.match_frame`.
"""

from __future__ import annotations

import dataclasses
import shutil
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from golden.config import Config
from golden.frame import match_frame
from rtl.top import output_layout

from .hdl import LINT_WAIVERS, ROOT, SimSettings, SimulatorMissing, build, cached_verilog, tool_env
from .host_model import HostedTop

__all__ = ["CosimRecord", "prepare", "run", "parse", "check"]

HARNESS = ROOT / "sim" / "verilog" / "cosim_tb.v"


@dataclass
class CosimRecord:
    disparity: np.ndarray          # (H, W) int, N(x) in units of 1/spacing pixel; NaN-free, -1 unset
    lines: list = field(default_factory=list)       # line indices, in the order they finished
    stats: dict = field(default_factory=dict)       # line -> (cycles, generations, best cost, done at)
    frame_cycles: int = 0
    resets: list = field(default_factory=list)      # frame cycles at which a +reset_at fault reset all
    wall_s: float = 0.0            # the simulation run, build excluded
    build_s: float = 0.0


def parameters(cfg: Config) -> dict:
    lay = output_layout(cfg)
    return {"WIDTH": cfg.width, "HEIGHT": cfg.height, "DISP_BITS": cfg.disparity_bits * cfg.lanes,
            "PAYLOAD_BITS": lay.size, "GEN_BITS": max(1, cfg.generations.bit_length()),
            "COST_BITS": cfg.cost_bits, "LEVEL_BITS": cfg.fifo_depth.bit_length()}


def prepare(cfg: Config, left: np.ndarray, right: np.ndarray, workdir: Path) -> list:
    """Hex images and the Verilog sources in ``workdir``; returns the source list."""
    workdir.mkdir(parents=True, exist_ok=True)
    for name, img in (("left", left), ("right", right)):
        (workdir / f"{name}.hex").write_text("\n".join(f"{v:02x}" for v in img.reshape(-1)) + "\n")
    # the Top with one host generator per line engine (issue 17), as one module
    # (elaborated once per configuration and design sources, build/verilog/: sim.hdl.cached_verilog)
    dut = workdir / "seeing_eye_cosim.v"
    dut.write_text(cached_verilog(lambda: HostedTop(cfg), "seeing_eye_cosim",
                                  ["HostedTop", dataclasses.asdict(cfg)]))
    return [dut, HARNESS]


def plusargs(workdir: Path, seed: int, sel: range) -> list:
    files = [f"+{name}={workdir.resolve() / file}" for name, file in
             (("left", "left.hex"), ("right", "right.hex"), ("out", "record.txt"))]
    return files + [f"+seed={seed}", f"+sel_start={sel.start}", f"+sel_stop={sel.stop}",
                    f"+sel_step={sel.step}", f"+lines={len(sel)}"]


def run(cfg: Config, left, right, sel: range, seed: int, simulator: str, workdir: Path,
        progress=None, waves: bool = False, faults: dict | None = None) -> CosimRecord:
    """Simulate one frame; ``progress(done, total)`` is called as lines finish. ``faults`` (the
    soak's) sets the harness's ``starve``, ``cam_gap``, ``backpressure``, ``reset_at`` and
    ``fault_seed`` plusargs (see
    ``sim/verilog/cosim_tb.v``)."""
    workdir = Path(workdir).resolve()
    if workdir.exists():
        shutil.rmtree(workdir)
    sources = prepare(cfg, left, right, workdir)
    (workdir / "record.txt").unlink(missing_ok=True)
    args = plusargs(workdir, seed, sel) + [f"+{k}={int(v)}" for k, v in (faults or {}).items()]
    timing = {}
    if simulator == "native":
        timing["build_s"], timing["run_s"] = _native(cfg, sources, workdir, args)
    else:
        prog = workdir / "progress.txt"
        stop = threading.Event()
        watcher = threading.Thread(target=_watch, args=(prog, progress, stop), daemon=True)
        watcher.start()
        try:
            settings = SimSettings(simulator, "cosim_tb", waves=waves, parameters=parameters(cfg),
                                   plusargs=args, build_args=["--timing"], public_all=False)
            model = build(settings, sources=sources)
            run = model.run("sim.cosim_test", run_dir=workdir,
                            env={"COSIM_PROGRESS": str(prog), "COSIM_LINES": str(len(sel))})
            timing.update(build_s=model.build_s, run_s=run.run_s)
        finally:
            stop.set()
            watcher.join()
    rec = parse(workdir / "record.txt", cfg)
    rec.wall_s, rec.build_s = timing["run_s"], timing["build_s"]
    return rec


def _watch(path: Path, progress, stop: threading.Event):
    last = -1
    while not stop.wait(0.5):
        if progress and path.exists():
            try:
                done, total = map(int, path.read_text().split())
            except ValueError:
                continue
            if done != last:
                progress(done, total)
                last = done


def _native(cfg: Config, sources, workdir: Path, args):
    """The same harness built by ``verilator --binary`` (its own main, no cocotb) and run."""
    env = tool_env()
    if shutil.which("verilator", path=env["PATH"]) is None:
        raise SimulatorMissing("simulator native: verilator is not installed (run make install)")
    obj = workdir / "native"
    cmd = ["verilator", "--binary", "-O3", "-j", "2", "--top-module", "cosim_tb", "-Mdir", str(obj),
           "-o", "cosim_native", "--timescale", "1ns/1ps"]
    cmd += [f"-Wno-{w}" for w in LINT_WAIVERS]
    cmd += [f"-G{k}={v}" for k, v in parameters(cfg).items()]
    cmd += [str(s) for s in sources]
    t0 = time.perf_counter()
    with open(workdir / "build.log", "w") as log:
        res = subprocess.run(cmd, env=env, stdout=log, stderr=subprocess.STDOUT)
    if res.returncode:
        raise RuntimeError(f"native Verilator build failed (see {workdir / 'build.log'})")
    t1 = time.perf_counter()
    with open(workdir / "sim.log", "w") as log:
        res = subprocess.run([str(obj / "cosim_native"), *args, "+finish"], env=env, stdout=log,
                             stderr=subprocess.STDOUT)
    if res.returncode:
        raise RuntimeError(f"native simulation failed (see {workdir / 'sim.log'})")
    return t1 - t0, time.perf_counter() - t1


def parse(path: Path, cfg: Config) -> CosimRecord:
    """Read the harness's record: D (line, beat, pixels), L (line stats), F (frame cycles)."""
    w, lanes, bits = cfg.width, cfg.lanes, cfg.disparity_bits
    disp = np.full((cfg.height, w), np.iinfo(np.int32).min, dtype=np.int64)
    rec = CosimRecord(disparity=disp)
    mask = (1 << bits) - 1
    if not path.exists():
        raise RuntimeError(f"the simulation wrote no record ({path})")
    for row in path.read_text().splitlines():
        kind, *f = row.split()
        if kind == "D":
            y, beat, value = int(f[0]), int(f[1]), int(f[2], 16)
            for r in range(lanes):
                v = (value >> (r * bits)) & mask
                disp[y, beat * lanes + r] = v - (1 << bits) if v >> (bits - 1) else v
        elif kind == "L":
            y = int(f[0])
            rec.lines.append(y)
            rec.stats[y] = tuple(int(v) for v in f[1:5])
        elif kind == "F":
            rec.frame_cycles = int(f[0])
        elif kind == "R":  # a reset (the +reset_at fault): a whole frame follows
            disp[:] = np.iinfo(np.int32).min
            rec.lines.clear()
            rec.stats.clear()
            rec.frame_cycles = 0
            rec.resets.append(int(f[0]))
    return rec


def check(rec: CosimRecord, left, right, cfg: Config, sel: range, seed: int, golden=None):
    """Compare each selected line with the golden model; returns (golden FrameResult, mismatches).

    A mismatch is (line, first differing camera pixel, RTL value, golden value), in units of
    1/spacing pixel; a line the RTL never finished counts with pixel -1."""
    golden = golden or match_frame(left, right, cfg, seed, np.array(sel))
    bad = []
    for y in sel:
        expected = np.rint(golden.disparity[y] * cfg.spacing).astype(np.int64)
        got = rec.disparity[y]
        if y not in rec.stats:
            bad.append((y, -1, None, None))
            continue
        diff = np.flatnonzero(got != expected)
        if len(diff):
            x = int(diff[0])
            bad.append((y, x, int(got[x]), int(expected[x])))
    return golden, bad

