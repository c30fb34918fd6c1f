#!/usr/bin/env python3
"""Accuracy evaluation on every development pair: ``make evaluate``.

Runs :mod:`accuracy.evaluate` on the motorcycle pair and the eight Middlebury pairs of
``../shared/data/middlebury`` (in parallel, one process per core unless ``--jobs``), and writes
``docs/evaluation.md``, ``docs/evaluation.json``, ``docs/images/eval_<pair>.png``,
``docs/images/compare.png`` and the README's accuracy table (between its ``evaluate:begin`` /
``evaluate:end`` marks). ``--render-only`` rewrites the Markdown and the README table from an
existing ``evaluation.json``. The rules (range, counting, lines) are in :mod:`accuracy.evaluate`.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

from accuracy.evaluate import (
    DATA_DIR,
    MIDDLEBURY_PAIRS,
    EvaluationError,
    development_pairs,
    evaluate_pairs,
    main_error,
    summarize,
    write_report,
)
from cli.configuration import resolve
from golden.config import ConfigError


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="docs", help="folder of evaluation.md/.json and images/ (default docs)")
    ap.add_argument("--readme", help="rewrite the accuracy table of this README")
    ap.add_argument("--render-only", action="store_true",
                    help="rewrite OUT/evaluation.md (and the README table) from OUT/evaluation.json "
                         "without re-running")
    ap.add_argument("--data", default=str(DATA_DIR),
                    help="folder of the Middlebury pairs (default ../shared/data/middlebury beside the "
                         "repository)")
    ap.add_argument("--pairs", help="comma-separated subset of motorcycle," + ",".join(MIDDLEBURY_PAIRS))
    ap.add_argument("--seeds", default="0,1,2", help="frame seeds of the GA modes (default 0,1,2)")
    ap.add_argument("--line-step", type=int, default=1, help="evaluate every n-th line only (a quick look)")
    ap.add_argument("--config", metavar="FILE.toml", help="configuration keys over both GA modes' presets")
    ap.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="one configuration key over both GA modes' presets (repeatable); disp_min/disp_max "
                         "replace the range fitted to each pair")
    ap.add_argument("--jobs", type=int, default=os.cpu_count(),
                    help="pairs evaluated at once, one process each (default: the machine's cores)")
    args = ap.parse_args(argv)
    if args.render_only:
        src = Path(args.out) / "evaluation.json"
        if not src.is_file():
            main_error(f"--render-only: {src} does not exist (run make evaluate first)")
        write_report(args.out, json.loads(src.read_text()), args.readme)
        return
    try:
        seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        main_error(f"--seeds {args.seeds!r}: expected comma-separated integers")
    if args.line_step < 1 or (args.jobs or 1) < 1:
        main_error("--line-step and --jobs must be at least 1")
    try:
        pairs = development_pairs(args.data, args.pairs.split(",") if args.pairs else None)
    except EvaluationError as exc:
        main_error(str(exc))
    try:
        resolved = resolve("segment", args.config, args.sets)
    except ConfigError as exc:
        main_error(str(exc))
    overrides = {k: getattr(resolved.cfg, k) for k in resolved.explicit}
    t0 = time.perf_counter()
    reports = evaluate_pairs(pairs, args.out, args.jobs, seeds, args.line_step, overrides=overrides)
    rep = summarize(reports, time.perf_counter() - t0, min(args.jobs or 1, len(pairs)))
    partial = args.pairs or args.line_step != 1 or overrides
    write_report(args.out, rep, None if partial else args.readme)
    if partial and args.readme:
        print("evaluate: a subset of the pairs or lines, or another configuration: the README table is "
              "left as it is")
    print(f"evaluate: wrote {args.out}/evaluation.md, evaluation.json and images/ in "
          f"{rep['wall_time_s'] / 60:.1f} min")


if __name__ == "__main__":
    main()
