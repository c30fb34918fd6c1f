#!/usr/bin/env python3
"""False-warning soak: the clear corridor at many unseen seeds, pooled.

``make warn-soak`` (or ``python scripts/warn_soak.py --seeds 2-9 --matcher segment``) runs
``seeing-eye warn --evaluate --eval-scenes corridor`` once per seed (20 s at 10 fps and 10 s at
30 fps each, every seed a different corridor, texture and noise) with every head motion
(``--heads``: level, pitched, bobbing, rolled; the ground estimated in every frame, no pose given)
and pools the false warnings per detector and head motion, so that "at most one false warning a
minute" is measured over minutes, not seconds.
Writes ``OUT/soak.json`` and ``OUT/soak.md``; the per-seed evaluations stay in ``OUT/seedN/``.
The scenes' seeds 10 and 11 were used to design the detector: the default seeds avoid them.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from collections import defaultdict
from pathlib import Path


def parse_seeds(text: str) -> list[int]:
    seeds = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        seeds += list(range(int(a), int(b) + 1)) if b else [int(a)]
    return seeds


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="2-9", help="seeds, e.g. 2-9 or 2,5,7 (default 2-9)")
    ap.add_argument("--matcher", default="segment", help="matchers, comma-separated (default segment)")
    ap.add_argument("--eval-fps", default="10,30")
    ap.add_argument("--heads", default="level,pitched,bobbing,rolled",
                    help="head motions, comma-separated ('none': the camera's own pose)")
    ap.add_argument("--out", default="build/warn-soak")
    args = ap.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds)
    except ValueError:
        ap.error(f"--seeds {args.seeds!r}: whole numbers or ranges like 2-9")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    exe = Path(sys.executable).with_name("seeing-eye")
    pooled = defaultdict(lambda: {"false_warnings": 0, "seconds": 0.0, "sequences": 0})
    for k, s in enumerate(seeds):
        folder = out / f"seed{s}"
        if not (folder / "evaluation.json").exists():
            print(f"soak: seed {s} ({k + 1} of {len(seeds)}) ...", flush=True)
            cmd = [str(exe), "warn", "--evaluate", "--eval-scenes", "corridor", "--eval-fps", args.eval_fps,
                   "--matcher", args.matcher, "--eval-heads", args.heads, "--seed", str(s),
                   "--out", str(folder)]
            if subprocess.run(cmd, stdout=subprocess.DEVNULL).returncode:
                print(f"soak: seed {s} failed: {' '.join(cmd)}", file=sys.stderr)
                return 1
        for row in json.loads((folder / "evaluation.json").read_text()):
            p = pooled[(row["matcher"], row["rule"], row.get("head") or "-")]
            for seq in row["sequences"]:
                p["false_warnings"] += seq["false_warnings"]
                p["seconds"] += seq["seconds"]
                p["sequences"] += 1
    rows = []
    for (matcher, rule, head), p in sorted(pooled.items()):
        minutes = p["seconds"] / 60.0
        rows.append({"matcher": matcher, "detector": rule, "head": head, "sequences": p["sequences"],
                     "minutes": round(minutes, 2), "false_warnings": p["false_warnings"],
                     "false_per_min": round(p["false_warnings"] / minutes, 2) if minutes else None})
    doc = {"seeds": seeds, "fps": args.eval_fps, "rows": rows}
    (out / "soak.json").write_text(json.dumps(doc, indent=2) + "\n")
    lines = [f"Clear corridor, seeds {args.seeds}, {args.eval_fps} fps, pooled:", "",
             "| matcher | detector | head | sequences | minutes | false warnings | per minute |",
             "| --- | --- | --- | --- | --- | --- | --- |"]
    lines += [f"| {r['matcher']} | {r['detector']} | {r['head']} | {r['sequences']} | {r['minutes']} | "
              f"{r['false_warnings']} | {r['false_per_min']} |" for r in rows]
    (out / "soak.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
