"""Issue 16's judging set over several draws of the ground estimate's RANSAC seed.

The ground estimate seeds its RANSAC with the frame number plus ``GroundParams.ransac_seed``,
so one evaluation is one draw. On the golden segment matcher's stair maps that draw alone moves a
stair's lead by up to 3 s (warned or not) and its median time-to-impact error from 5 % to 79 %
(2026-12-21, session 7, docs/warning.md): a change judged on one draw is judged on noise. This runs
the warner as it is on each draw (``--draws``: RANSAC seed offsets) and prints, per sequence, every
draw's lead, median TTI error and false warnings, and a summary over the stair runs.

Cached maps only (``--cache``, as ``seeing-eye warn --evaluate`` keeps them); the segment set needs
its maps there (they take hours to compute). Sequences (sequence seeds as ``--seed`` 12 / 16 give):
segment: stair level, pitched, bobbing at 120, stair bobbing at 160, corridor pitched at 120 (201
frames) and at 160 (first 100 frames); truth: corridor, stair, bin, person, doorway with the level,
pitched and bobbing heads at 120 and 160 (no doorway at 160).

    .venv/bin/python scripts/eval_ground_draws.py --matcher segment --draws 0,1000,2000,3000,4000,5000
"""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))

from warner.evaluate import EVAL_DURATIONS, _pool, disparity_maps, load_sequence, run_chain, score  # noqa: E402
from warner.ground import GroundParams  # noqa: E402
from warner.obstacles import DetectorParams  # noqa: E402
from warner.tracking import TrackerParams  # noqa: E402

SEGMENT = [("step", "level", 120, None), ("step", "pitched", 120, None), ("step", "bobbing", 120, None),
           ("step", "bobbing", 160, None), ("corridor", "pitched", 120, None),
           ("corridor", "pitched", 160, 100)]
TRUTH = [(sc, hd, s, None) for s in (120, 160) for hd in ("level", "pitched", "bobbing")
         for sc in ("corridor", "step", "bin", "person", "doorway") if not (s == 160 and sc == "doorway")]


def run(matcher: str, offset: int, cache: str, height_band_m: float = 0.0, sequences=None,
        speed_gate: bool = False, replace_unconfirmed: bool | None = None, fit_before_drop_off: bool = False,
        drop_confirm_fraction: float | None = None, fps: float = 10.0) -> list:
    """One draw: every sequence of the set through the chain, the RANSAC seeds offset by ``offset``
    (``GroundParams.ransac_seed``); ``height_band_m``: ``GroundParams.height_band_m``;
    ``replace_unconfirmed``: ``GroundParams.replace_unconfirmed`` (None: the warner's default);
    ``fit_before_drop_off``: ``GroundParams.fit_before_drop_off``; ``drop_confirm_fraction``:
    ``TrackerParams.drop_confirm_fraction`` (None: the default); ``fps``: the walks' frame rate."""
    chosen = {} if replace_unconfirmed is None else {"replace_unconfirmed": replace_unconfirmed}
    params = GroundParams(ransac_seed=offset, height_band_m=height_band_m,
                          fit_before_drop_off=fit_before_drop_off, **chosen)
    tracker = TrackerParams(speed_gate=speed_gate, **({} if drop_confirm_fraction is None else
                                                      {"drop_confirm_fraction": drop_confirm_fraction}))
    out = []
    for sc, hd, s, mf in sequences or (SEGMENT if matcher == "segment" else TRUTH):
        seq = load_sequence(sc, s, fps, 4, cache, None, mf, EVAL_DURATIONS.get((sc, fps)), head=hd,
                            images=matcher != "truth")
        maps, _ = disparity_maps(seq, matcher, cache)
        r = score(seq, run_chain(seq, maps, DetectorParams(rule="robust"), ground_params=params,
                                 tracker=tracker))
        r.update(matcher=matcher, head=hd, seed=s, draw=offset)
        out.append(r)
    return out


def report(rows: list) -> str:
    lines = []
    by = {}
    for r in rows:
        by.setdefault((r["scene"], r["head"], r["seed"]), []).append(r)
    stairs = []
    for (sc, hd, s), rs in by.items():
        pe = np.concatenate([r["ground"]["pitch_err_deg"] for r in rs])
        he = np.concatenate([r["ground"]["height_err_cm"] for r in rs])
        cells = [f"{sc} {hd} {s}", f"false {[r['false_warnings'] for r in rs]}",
                 f"ground {np.median(pe):.2f}/{np.percentile(pe, 95):.1f} deg {np.median(he):.1f}/"
                 f"{np.percentile(he, 95):.0f} cm"]
        if rs[0]["hazards"]:
            hz = [r["hazards"][0] for r in rs]
            leads = [h["lead_s"] or 0.0 for h in hz]
            tti = [100 * float(np.median(h["tti_errors"])) if h["tti_errors"] else float("nan") for h in hz]
            if sc == "step":
                stairs += [(lv, t, r["false_warnings"]) for lv, t, r in zip(leads, tti, rs)]
            cells[1:1] = ["lead " + " ".join(f"{v:.2f}" for v in leads),
                          "TTI % " + " ".join(f"{v:.0f}" for v in tti)]
        lines.append(" | ".join(cells))
    if stairs:
        L, T, F = (np.array(v) for v in zip(*stairs))
        lines.append(f"stairs, {len(L)} runs: warned >= 2 s {int((L >= 2).sum())}, "
                     f">= 3 s {int((L >= 3).sum())}, median lead {np.median(L):.2f} s, "
                     f"median of the runs' TTI errors {np.nanmedian(T):.1f} %, "
                     f"runs with TTI error <= 15 % {int((T <= 15).sum())}, false warnings {int(F.sum())}")
    if rows and rows[0]["matcher"] == "truth":
        for s in (120, 160):
            for hd in ("level", "pitched", "bobbing"):
                for d in sorted({r["draw"] for r in rows}):
                    rs = [r for r in rows if r["seed"] == s and r["head"] == hd and r["draw"] == d]
                    if rs:
                        p = _pool(rs)
                        lines.append(f"pooled {s} {hd} draw {d}: {p['warned_2s']}/{p['in_path']} "
                                     f"warned >= 2 s, median lead {p['median_lead_s']:.2f} s, "
                                     f"TTI {100 * p['median_tti_err']:.1f} %, "
                                     f"false/min {p['all_false_per_min']:.1f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--matcher", choices=("segment", "truth"), default="segment")
    ap.add_argument("--draws", default="0",
                    help="RANSAC seed offsets, comma-separated (0: the warner as it runs)")
    ap.add_argument("--cache", default="build/warn-cache")
    ap.add_argument("--json", help="write every sequence's result here")
    ap.add_argument("--height-band-m", type=float, default=0.0,
                    help="GroundParams.height_band_m (0: the warner's default, off)")
    ap.add_argument("--speed-gate", action="store_true", help="TrackerParams.speed_gate (default off)")
    ap.add_argument("--replace-unconfirmed", action=argparse.BooleanOptionalAction, default=None,
                    help="GroundParams.replace_unconfirmed on or off (default: the warner's, on since "
                         "2026-12-24)")
    ap.add_argument("--fit-before-drop-off", action="store_true",
                    help="GroundParams.fit_before_drop_off (default off; measured 2026-12-24, session 11)")
    ap.add_argument("--drop-confirm-fraction", type=float, default=None,
                    help="TrackerParams.drop_confirm_fraction (default: the tracker's, 0.8)")
    ap.add_argument("--fps", type=float, default=10.0, help="the walks' frame rate (default 10)")
    ap.add_argument("--sequences",
                    help="instead of the set: scene:head:seed[:max_frames], comma-separated (e.g. "
                         "bin:level:120,doorway:bobbing:120); a segment map not in --cache is computed "
                         "and written there (minutes per sequence)")
    a = ap.parse_args(argv)
    if not a.fps > 0:
        ap.error(f"--fps must be positive, not {a.fps:g}")
    seqs = None
    if a.sequences:
        seqs = []
        for item in a.sequences.split(","):
            f = item.split(":")
            if len(f) not in (3, 4) or not all(x.isdigit() for x in f[2:]):
                ap.error(f"--sequences: {item!r} is not scene:head:seed[:max_frames] (seed and "
                         f"max_frames whole numbers)")
            seqs.append((f[0], f[1], int(f[2]), int(f[3]) if len(f) > 3 else None))
    rows = []
    for off in (int(x) for x in a.draws.split(",")):
        rows += run(a.matcher, off, a.cache, a.height_band_m, seqs, a.speed_gate, a.replace_unconfirmed,
                    a.fit_before_drop_off, a.drop_confirm_fraction, a.fps)
    print(report(rows))
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
