"""The segment GA (golden model) with configuration overrides on the development pairs (issue 19).

A measurement script beside :mod:`scripts.cost_study`: every line, at each pair's fitted range, one
frame seed; prints bad-2 per pair and the mean for each variant.

Usage::

    .venv/bin/python scripts/ga_study.py [--pairs a,b] [--seed N] [--jobs J] [--out F.json] \\
        "name:key=value,key=value" ...
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from accuracy.evaluate import development_pairs, load_pair, pair_config  # noqa: E402
from accuracy.io import pad_pair  # noqa: E402
from accuracy.metrics import metrics  # noqa: E402
from golden import preset  # noqa: E402
from golden.frame import match_frame  # noqa: E402


def parse_variant(text: str) -> tuple[str, dict]:
    name, _, body = text.partition(":")
    over = {}
    for kv in filter(None, body.split(",")):
        k, v = kv.split("=")
        over[k] = int(v)
    return name, over


def run(args) -> dict:
    pair, variants, seed = args
    left, right, truth = load_pair(pair, preset("paper"))
    w = left.shape[1]
    out = {"name": pair.name}
    for name, over in variants:
        cfg = pair_config("segment", truth, w, over)
        lp, rp, tp = pad_pair(left, right, truth, cfg.width)
        t0 = time.perf_counter()
        res = match_frame(lp, rp, cfg, seed)
        r = metrics(res.disparity[:, :w], truth)
        out[name] = {"bad2": round(r["bad2"], 2), "gens": round(float(res.per_line("generations").mean()), 2),
                     "time_s": round(time.perf_counter() - t0, 1)}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("variants", nargs="+")
    ap.add_argument("--pairs", default=None)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    variants = [parse_variant(v) for v in a.variants]
    pairs = development_pairs(names=a.pairs.split(",") if a.pairs else None)
    with ProcessPoolExecutor(a.jobs) as ex:
        reps = list(ex.map(run, [(p, variants, a.seed) for p in pairs]))
    for r in reps:
        print(r["name"], json.dumps({k: v for k, v in r.items() if k != "name"}), flush=True)
    for name, _ in variants:
        vals = [r[name]["bad2"] for r in reps]
        print(f"{name}: mean {np.mean(vals):.2f}  " + " ".join(f"{v:.1f}" for v in vals))
    if a.out:
        Path(a.out).write_text(json.dumps(reps, indent=1))


if __name__ == "__main__":
    main()
