"""``seeing-eye sim``: the options and their checks; the co-simulation of the pair is
:func:`sim.simulate.simulate_pair`."""

from __future__ import annotations

import shutil
import sys
from contextlib import contextmanager

from sim.hdl import SIMULATORS, SimulatorMissing, check_simulator, run_folder, tool_env
from sim.simulate import simulate_pair

from .common import check_seed, load_inputs, output_folder, parse_lines, parse_mode, progress_bar
from .errors import UserError
from .validate import check_truth_lines

__all__ = ["add_parser", "run", "simulate", "sim_work_folder", "KINDS"]

#: The simulators ``--simulator`` takes (native: Verilator's own main, no cocotb).
KINDS = SIMULATORS + ("native",)


def add_parser(sub):
    s = sub.add_parser("sim", help="co-simulate the RTL on a stereo pair, every line checked against "
                                   "the golden model")
    s.add_argument("--simulator", default="verilator", help=f"one of {', '.join(KINDS)} (native: "
                   "Verilator's own main, no cocotb, for speed comparisons)")
    s.add_argument("--left", help="left image (default: the demo pair)")
    s.add_argument("--right", help="right image")
    s.add_argument("--gt", help="ground truth for the comparison picture and metrics")
    s.add_argument("--lines", help="START:STOP:STEP of the scan lines to match (default all)")
    s.add_argument("--mode", default="paper", help="matcher mode (seeing-eye match --list-modes)")
    s.add_argument("--seed", type=int, default=0, help="frame seed of the random streams")
    s.add_argument("--clock-mhz", type=float, default=100.0,
                   help="clock for the frame rate (default 100)")
    s.add_argument("--out", default="build/sim", help="output folder (default build/sim)")
    s.add_argument("--waves", action="store_true", help="write an FST waveform (large for a frame)")
    s.add_argument("--vs-native", action="store_true",
                   help="also run the native Verilator harness and report the speed ratio")
    s.set_defaults(func=run)


def check_simulator_option(name: str) -> None:
    """UserError unless ``--simulator name`` is known and installed."""
    if name not in KINDS:
        raise UserError(f"--simulator {name!r}: choose one of {', '.join(KINDS)}")
    try:
        check_simulator(name, tool_env(), KINDS)
    except SimulatorMissing as exc:
        raise UserError(f"--{exc}") from None


def simulate(left=None, right=None, gt=None, mode="paper", seed=0, lines=None, out="build/sim",
             simulator="verilator", clock_mhz=100.0, waves=False, vs_native=False, quiet=False) -> dict:
    """Check the input, then co-simulate into the output folder ``out`` (untouched when anything is
    refused); the model comes from the cache under ``build/models``, the run happens in a work folder
of its own (:func:`sim_work_folder`)."""
    check_simulator_option(simulator)
    cfg = parse_mode(mode)
    seed = check_seed(seed)
    if not clock_mhz > 0:
        raise UserError(f"--clock-mhz {clock_mhz}: must be positive")
    sel = parse_lines(lines, cfg.height)
    l_img, r_img, truth, info = load_inputs(left, right, gt, cfg)
    check_truth_lines(truth, sel, f"ground truth {gt}" if gt else "the demo ground truth")

    def progress(what, name):
        return None if quiet else progress_bar(len(sel), f"{what} {name}")

    with output_folder(out) as stage, sim_work_folder(simulator, keep=waves) as work:
        return simulate_pair(l_img, r_img, truth, info, cfg, sel, seed, stage, work,
                             lines or f"0:{cfg.height}:1", simulator, clock_mhz, waves, vs_native,
                             progress=progress)


@contextmanager
def sim_work_folder(simulator: str, keep: bool = False):
    """The run's work folder: new and uniquely named under ``build/runs`` (:func:`sim.hdl.run_folder`,
    never beside OUT, no space in its path), removed after a successful run unless ``keep`` (the
    waveform is in it); kept after a failure, for its logs."""
    work = str(run_folder(f"sim-{simulator}"))
    yield work
    if not keep:
        shutil.rmtree(work, ignore_errors=True)
        shutil.rmtree(work + "-native", ignore_errors=True)


def run(args) -> int:
    rep = simulate(args.left, args.right, args.gt, args.mode, args.seed, args.lines, args.out,
                   args.simulator, args.clock_mhz, args.waves, args.vs_native)
    cpl = rep["cycles_per_line"]
    fps = rep["fps"] if rep["fps"] is not None else rep["fps_estimate"]
    kind = "measured" if rep["fps"] is not None else "estimated from the selected lines"
    lines = [
        f"seeing-eye sim: {rep['simulator']}, mode {rep['mode']}, {rep['width']}x{rep['height']}, "
        f"{rep['lines_checked']} lines checked against the golden model",
        f"  lines mismatched : {rep['lines_mismatched']}",
        f"  cycles per line  : min {cpl['min']}  median {cpl['median']:.0f}  max {cpl['max']}",
        f"  cycles in total  : {rep['cycles_total']}",
        f"  frame rate       : {fps:.2f} fps at {rep['clock_hz'] / 1e6:g} MHz ({kind})",
        f"  wall time        : {rep['wall_s']} s simulation + {rep['build_s']} s build "
        f"(golden model {rep['golden_s']} s)",
    ]
    if "speed_ratio_vs_native" in rep:
        lines.append(f"  vs native        : {rep['speed_ratio_vs_native']}x the native Verilator run "
                     f"({rep['native_wall_s']} s)")
    if "metrics" in rep:
        m = rep["metrics"]
        lines.append(f"  accuracy         : bad-2 {m['bad2']:.1f} %  MAE {m['mae']:.2f} px")
    lines.append(f"  wrote {args.out}/report.json, disparity.png, compare.png")
    print("\n".join(lines))
    if rep["lines_mismatched"]:
        first = rep["mismatches"][0]
        where = ("did not finish" if first["first_pixel"] < 0 else
                 f"first differs at pixel {first['first_pixel']}: RTL {first['rtl']}, "
                 f"golden {first['golden']}")
        print(f"seeing-eye sim: error: {rep['lines_mismatched']} lines differ from the golden model; "
              f"line {first['line']} {where} (1/{parse_mode(args.mode).spacing} px)", file=sys.stderr)
        return 1
    return 0
