"""Full-frame co-simulation (sim/cosim.py, `seeing-eye sim`) on a subset of lines, both simulators.

The whole 640x480 frame runs in `make sim`; here a few lines per mode go through the top level
(cameras, smoothers, double-buffered line memories, engine, host generator) and each is compared
with the golden model. The camera sends every line up to the last selected one, so the subsets
start near the top of the frame to keep Icarus short.

Configurations other than the default (issue 14) run through the command line as a user types them,
on one Verilator model with several pairs: a 752-pixel camera line (EuRoC's raw frames, rectified
with their calibration and padded to 760) over the range 0..127.
"""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from accuracy.io import demo_pair
from cli import main
from cli.errors import USER_ERRORS as InputError
from cli.sim import over_budget, simulate
from golden import preset
from golden.cycles import frame_cycle_bound, frame_cycles, line_cycle_bound, line_cycles
from golden.frame import match_frame
from sim import cosim

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

# Icarus runs this design at a few hundred cycles per second (a paper line is 47k cycles), so the
# default suite gives it the top level at 160x120 (test_cosim_icarus_160), and the full-size lines to
# the slow suite
CASES = [
    ("verilator", "segment", "0:480:40"),
    ("verilator", "paper", "0:3:1"),
    pytest.param("icarus", "segment", "0:1:1", marks=pytest.mark.slow),
    pytest.param("icarus", "paper", "1:2:1", marks=pytest.mark.slow),
]


@pytest.mark.parametrize("sim,mode,lines", CASES, ids=["segment-verilator", "paper-verilator",
                                                       "segment-icarus", "paper-icarus"])
def test_cosim_subset(sim, mode, lines, tmp_path):
    out = tmp_path / "out"
    rep = simulate(mode=mode, lines=lines, out=str(out), simulator=sim, quiet=True)
    start, stop, step = (int(v) for v in lines.split(":"))
    assert rep["lines_checked"] == len(range(start, stop, step))
    assert rep["lines_mismatched"] == 0, rep["mismatches"]
    assert rep["cycles_total"] > 0 and rep["cycles_per_line"]["min"] > 0
    saved = json.loads((out / "report.json").read_text())
    for key in ("simulator", "mode", "width", "height", "lines_checked", "lines_mismatched", "cycles_total",
                "cycles_per_line", "clock_hz", "fps", "wall_s"):
        assert key in saved
    assert (out / "disparity.png").exists() and (out / "compare.png").exists()
    if mode == "segment":  # every line's cycles as golden/cycles.py models them, within the bound
        assert rep["cycle_model_mismatches"] == 0, rep["cycle_model_first"]
        assert rep["within_bound"] and over_budget(rep) is None
    print(f"{mode} on {sim}: {rep['cycles_per_line']} cycles per line, {rep['wall_s']} s simulation")


def test_uniform_noise_within_the_bound(tmp_path):
    """The first lines of a uniform-noise pair through the top level on Verilator: each line's
    cycles equal the cycle model's, the frame's count equals the frame model's, both within the
    bounds, and the lines run into the generation cap."""
    cfg = preset("segment")
    rng = np.random.default_rng(17)
    paths = []
    for name in ("left", "right"):
        paths.append(str(tmp_path / f"{name}.png"))
        cv2.imwrite(paths[-1], rng.integers(0, 256, (cfg.height, cfg.width), dtype=np.uint8))
    out = tmp_path / "out"
    rep = simulate(left=paths[0], right=paths[1], mode="segment", lines="0:4:1", out=str(out), quiet=True)
    assert rep["lines_mismatched"] == 0, rep["mismatches"]
    assert rep["cycle_model_mismatches"] == 0, rep["cycle_model_first"]
    left, right = (cv2.imread(p, cv2.IMREAD_GRAYSCALE) for p in paths)
    gens = match_frame(left, right, cfg, 0, np.arange(4)).per_line("generations")
    model = [line_cycles(cfg, int(g), j > 0) for j, g in enumerate(gens)]
    assert rep["cycles_total"] == frame_cycles(cfg, model)
    assert max(model) <= line_cycle_bound(cfg) and rep["cycles_total"] <= frame_cycle_bound(cfg, range(4))
    assert gens.max() == cfg.generations
    assert rep["within_bound"] and rep["frame_latency_ms"] > 0
    print(f"uniform noise: lines of {model} cycles, frame {rep['cycles_total']}")


def test_over_budget_message():
    rep = {"within_bound": False, "cycles_total": 3_200_000, "cycles_worst_line": 7000,
           "frame_cycle_bound": 3_192_167, "line_cycle_bound": 6649}
    msg = over_budget(rep)
    assert msg.startswith("over budget: the frame took 3200000 cycles") and "\n" not in msg
    assert over_budget({**rep, "within_bound": True}) is None


def test_mismatch_is_reported():
    """A corrupted RTL record must fail the check and name the line and the first pixel."""
    cfg = preset("segment")
    left, right, _, _ = demo_pair(cfg)
    sel = range(0, 2)
    from golden.frame import match_frame

    golden = match_frame(left, right, cfg, 0, np.array(sel))
    disp = np.zeros((cfg.height, cfg.width), np.int64)
    disp[:2] = np.rint(golden.disparity[:2] * cfg.spacing)
    rec = cosim.CosimRecord(disparity=disp.copy(), stats={0: (1, 1, 1, 1), 1: (1, 1, 1, 1)})
    _, bad = cosim.check(rec, left, right, cfg, sel, 0, golden=golden)
    assert bad == []
    rec.disparity[1, 17] += 1
    _, bad = cosim.check(rec, left, right, cfg, sel, 0, golden=golden)
    assert bad == [(1, 17, int(disp[1, 17]) + 1, int(disp[1, 17]))]
    del rec.stats[0]
    _, bad = cosim.check(rec, left, right, cfg, sel, 0, golden=golden)
    assert bad[0] == (0, -1, None, None)


@pytest.mark.parametrize("kwargs,needle", [
    ({"simulator": "modelsim"}, "--simulator 'modelsim'"),
    ({"lines": "9:3"}, "--lines '9:3'"),
    ({"mode": "fast"}, "unknown mode"),
    ({"left": "nofile.png", "right": "x.png"}, "no such file"),
    ({"clock_mhz": 0}, "--clock-mhz 0"),
])
def test_bad_input(kwargs, needle, tmp_path):
    with pytest.raises(InputError, match=needle.replace("(", r"\(")):
        simulate(out=str(tmp_path / "never"), quiet=True, **kwargs)
    assert not (tmp_path / "never").exists()


def test_cosim_faults_change_timing_only(tmp_path):
    """A starved random FIFO (host bytes held back in 200 of 256 cycles), camera pixels with gaps
    (100 of 256 cycles empty) and back-pressure on the disparity output (``ready`` high in about 1 of 256
    cycles, so that a line drains slower than the engine matches the next, which then waits in OUT
    for room in the output FIFO), through the top level on Verilator:
    the same disparities and per-line statistics as the golden model, only later (the soak, ``make
    soak``, does this for 30 frames)."""
    cfg = preset("segment")
    left, right, _, _ = demo_pair(cfg)
    sel = range(0, 3)
    cycles = []
    runs = ({}, {"starve": 200, "cam_gap": 100, "fault_seed": 12345}, {"backpressure": 255, "fault_seed": 7})
    for k, faults in enumerate(runs):
        rec = cosim.run(cfg, left, right, sel, 5, "verilator", tmp_path / f"run{k}", faults=faults)
        _, bad = cosim.check(rec, left, right, cfg, sel, 5)
        assert bad == [], (faults, bad[:3])
        cycles.append(rec.frame_cycles)
        if k == 0:
            clean = rec
    assert cycles[1] > cycles[0] and cycles[2] > cycles[0], f"the faults did not slow the frame: {cycles}"
    # the output's back-pressure holds the matched lines in their engine, so the lines that follow
    # start later: a line's own cycles (to the engine's done) grow, its generations and cost do not
    held = rec.stats
    assert [s[1:3] for s in held.values()] == [s[1:3] for s in clean.stats.values()]
    assert sum(s[0] for s in held.values()) > sum(s[0] for s in clean.stats.values())


def test_cosim_reset_mid_frame(tmp_path):
    """A reset in the middle of a frame, once in the middle of a line's matching and once just after
    a line's start, while the host refills the random FIFO with that line's bytes: the design starts
    from nothing again (the frame is sent anew) and every line equals the golden model's, nothing
    stale from before the reset (the seeding from the previous line, the FIFO's bytes, the line
    memories), and the frame after the reset takes the undisturbed frame's cycles exactly. The reset
    points are taken from an undisturbed run of the same lines."""
    cfg = preset("segment")
    left, right, _, _ = demo_pair(cfg)
    sel = range(0, 3)
    clean = cosim.run(cfg, left, right, sel, 3, "verilator", tmp_path / "clean")
    done = [clean.stats[y][3] for y in sel]      # the frame cycle of each line's last beat
    mid_line = done[0] + clean.stats[1][0] // 2  # line 1 half matched (seeded from line 0)
    refill = done[1] + 8                         # line 2 started, its random bytes arriving
    for name, at in (("mid-line", mid_line), ("refill", refill)):
        rec = cosim.run(cfg, left, right, sel, 3, "verilator", tmp_path / name, faults={"reset_at": at})
        assert rec.resets == [at], (name, rec.resets)
        _, bad = cosim.check(rec, left, right, cfg, sel, 3)
        assert bad == [], (name, at, bad[:3])
        # the frame after the reset is the undisturbed one, to the cycle
        assert (rec.frame_cycles, rec.stats) == (clean.frame_cycles, clean.stats), name


# ---- configurations other than the default (issue 14) ----------------------------------------
def sim_cli(argv, out, capsys) -> dict:
    """``seeing-eye sim ARGV --out OUT`` in this process; every checked line must equal the golden
    model's (exit status 0, no mismatch in the report); returns the report."""
    code = main(["sim", *argv, "--out", str(out)])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert rep["lines_mismatched"] == 0, rep["mismatches"]
    assert "lines mismatched : 0" in stdout
    print(stdout)
    return rep


def middlebury(name: str) -> Path:
    folder = DATA / "middlebury" / name
    if not (folder / "left.png").is_file():
        pytest.fail(f"the Middlebury pair is missing: looked for {folder}/left.png")
    return folder


def test_cosim_752_camera_and_range_0_127(tmp_path, capsys):
    """Two configurations other than the default on one model, as a user types them: a real 752x480
    camera (EuRoC's raw frames, rectified with their sensor.yaml) seen as 760-pixel lines (38 control
    points, the map cropped back to 752), over ``--set disp_max=127`` (a 128-level sweep, 13-bit
    disparities); then Middlebury Art (true disparities 37..112 at its 695x555, read in place)
    resized to the same 752x480, on lines where the scene is nearer than the default range's 63
    pixels, on the same model."""
    euroc = DATA / "euroc_micro"
    frames = sorted((euroc / "mav0" / "cam0" / "data").glob("*.png"))
    if not frames:
        pytest.fail(f"the EuRoC frames are missing: looked for {euroc}/mav0/cam0/data")
    left, right = frames[10], euroc / "mav0" / "cam1" / "data" / frames[10].name
    wide = ["--mode", "segment", "--set", "disp_max=127"]
    rep = sim_cli([*wide, "--left", str(left), "--right", str(right), "--calib", str(euroc / "mav0"),
                   "--lines", "200:204"], tmp_path / "euroc", capsys)
    assert (rep["width"], rep["matcher_width"], rep["lines_checked"]) == (752, 760, 4)
    assert rep["config"]["disp_max"] == 127
    art = middlebury("art")
    rep = sim_cli([*wide, "--left", str(art / "left.png"), "--right", str(art / "right.png"),
                   "--resize", "752x480", "--lines", "150:480:110"], tmp_path / "art", capsys)
    assert rep["build_s"] == 0 and rep["lines_checked"] == 3  # the EuRoC run's model, reused
    assert (rep["width"], rep["matcher_width"]) == (752, 760)


def test_cosim_icarus_160(tmp_path, capsys):
    """The top level on Icarus at 160x120 (the demo pair resized; 8 control points): two lines, the
    second seeded from the first, equal to the golden model bit for bit and to the cycle model.

    This case found an Icarus defect (2026-12-16): with ``always @*`` turned into ``always_comb``,
    Icarus 11 re-triggered the top level's combinational blocks without end at the first cycle of
    the engine's OUT step (simulated time stopped at cycle 1,185). :func:`sim.hdl.icarus_source`
    now keeps ``always @*``; the run ends in 2,581 cycles, as on Verilator."""
    rep = sim_cli(["--simulator", "icarus", "--mode", "segment", "--set", "width=160", "--set", "height=120",
                   "--resize", "160x120", "--lines", "0:2"], tmp_path / "small", capsys)
    assert (rep["simulator"], rep["width"], rep["lines_checked"]) == ("icarus", 160, 2)
    assert rep["cycle_model_mismatches"] == 0, rep["cycle_model_first"]


