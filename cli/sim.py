"""``seeing-eye sim``: the options and their checks; the co-simulation of the pair is
:func:`sim.simulate.simulate_pair`."""

from __future__ import annotations

import shutil
import sys
from contextlib import contextmanager

from golden.cycles import has_model
from rtl.limits import check_hardware
from sim.hdl import SIMULATORS, SimulatorMissing, check_simulator, run_folder, tool_env
from sim.simulate import simulate_pair

from .common import (
    add_config_arguments,
    add_image_arguments,
    check_seed,
    config_from_args,
    load_inputs,
    output_folder,
    parse_lines,
    parse_size,
    progress_bar,
)
from .configuration import Resolved, resolve
from .errors import UserError
from .validate import check_truth_lines

__all__ = ["add_parser", "run", "simulate", "over_budget", "sim_work_folder", "KINDS"]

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
    add_config_arguments(s)
    add_image_arguments(s)
    s.add_argument("--seed", type=int, default=0, help="frame seed of the random streams")
    s.add_argument("--clock-mhz", type=float, default=100.0,
                   help="clock for the frame rate (default 100)")
    s.add_argument("--out", default="build/sim", help="output folder (default build/sim)")
    s.add_argument("--waves", action="store_true", help="write an FST waveform (large for a frame)")
    s.add_argument("--vs-native", action="store_true",
                   help="also run the native Verilator harness and report the speed ratio")
    s.add_argument("--budget", action="store_true",
                   help="fail (exit 1) when the frame takes more cycles than the configured bound")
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
             simulator="verilator", clock_mhz=100.0, waves=False, vs_native=False, quiet=False,
             config: Resolved | None = None, resize=None, calib=None) -> dict:
    """Check the input, then co-simulate into the output folder ``out`` (untouched when anything is
    refused); the model comes from the cache under ``build/models``, the run happens in a work folder
of its own (:func:`sim_work_folder`)."""
    check_simulator_option(simulator)
    resolved = config or resolve(mode)
    seed = check_seed(seed)
    if not clock_mhz > 0:
        raise UserError(f"--clock-mhz {clock_mhz}: must be positive")
    inp = load_inputs(left, right, gt, resolved, resize=resize, calib=calib)
    cfg = inp.cfg
    check_hardware(cfg)
    sel = parse_lines(lines, cfg.height)
    inp.info["config_source"] = resolved.source
    check_truth_lines(inp.truth, sel, f"ground truth {gt}" if gt else "the demo ground truth")

    def progress(what, name):
        return None if quiet else progress_bar(len(sel), f"{what} {name}")

    with output_folder(out) as stage, sim_work_folder(simulator, keep=waves) as work:
        return simulate_pair(inp.left, inp.right, inp.truth, inp.info, cfg, sel, seed, stage, work,
                             lines or f"0:{cfg.height}:1", simulator, clock_mhz, waves, vs_native,
                             progress=progress, image_width=inp.image_width)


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
    resolved = config_from_args(args)
    if args.budget and not has_model(resolved.cfg):
        raise UserError(f"--budget: mode {resolved.cfg.mode} has no cycle bound (golden/cycles.py models "
                        "the segment GA with its sweep)")
    rep = simulate(args.left, args.right, args.gt, None, args.seed, args.lines, args.out,
                   args.simulator, args.clock_mhz, args.waves, args.vs_native,
                   config=resolved, resize=parse_size(args.resize), calib=args.calib)
    cpl = rep["cycles_per_line"]
    fps = rep["fps"] if rep["fps"] is not None else rep["fps_estimate"]
    kind = "measured" if rep["fps"] is not None else "estimated from the selected lines"
    lines = [
        f"seeing-eye sim: {rep['simulator']}, mode {rep['mode']}, {rep['width']}x{rep['height']}, "
        f"{rep['lines_checked']} lines checked against the golden model",
        f"  lines mismatched : {rep['lines_mismatched']}",
        f"  cycles per line  : min {cpl['min']}  median {cpl['median']:.0f}  worst {cpl['max']}",
        f"  cycles in total  : {rep['cycles_total']}  (frame latency {rep['frame_latency_ms']:.2f} ms, "
        f"first pixel in to last disparity out)",
        f"  frame rate       : {fps:.2f} fps at {rep['clock_hz'] / 1e6:g} MHz ({kind})",
        f"  wall time        : {rep['wall_s']} s simulation + {rep['build_s']} s build "
        f"(golden model {rep['golden_s']} s)",
    ]
    if rep["frame_cycle_bound"] is not None:
        lines.append(f"  cycle bound      : line {rep['line_cycle_bound']}, frame {rep['frame_cycle_bound']} "
                     f"({rep['frame_bound_fps']:.2f} fps); {rep['cycle_model_mismatches']} lines differ "
                     f"from the cycle model")
    if "speed_ratio_vs_native" in rep:
        lines.append(f"  vs native        : {rep['speed_ratio_vs_native']}x the native Verilator run "
                     f"({rep['native_wall_s']} s)")
    if "metrics" in rep:
        m = rep["metrics"]
        lines.append(f"  accuracy         : bad-2 {m['bad2']:.1f} %  MAE {m['mae']:.2f} px")
    lines += [f"  note             : {note}" for note in rep.get("notes", [])]
    lines.append(f"  wrote {args.out}/report.json, disparity.png, compare.png")
    print("\n".join(lines))
    if rep["lines_mismatched"]:
        first = rep["mismatches"][0]
        where = ("did not finish" if first["first_pixel"] < 0 else
                 f"first differs at pixel {first['first_pixel']}: RTL {first['rtl']}, "
                 f"golden {first['golden']}")
        print(f"seeing-eye sim: error: {rep['lines_mismatched']} lines differ from the golden model; "
              f"line {first['line']} {where} (1/{rep['config']['spacing']} px)", file=sys.stderr)
        return 1
    over = over_budget(rep) if args.budget else None
    if over:
        print(f"seeing-eye sim: error: {over}", file=sys.stderr)
        return 1
    return 0


def over_budget(rep: dict) -> str | None:
    """Why the simulated frame of report ``rep`` breaks the configured cycle bound, or None."""
    if rep["within_bound"]:
        return None
    return (f"over budget: the frame took {rep['cycles_total']} cycles (worst line "
            f"{rep['cycles_worst_line']}), the bound is {rep['frame_cycle_bound']} "
            f"(line {rep['line_cycle_bound']})")
