"""A study of candidate costs by their exact optimum (issue 19): which cost, optimised exactly over
the same linear spline, has the lowest bad-2 on the development pairs?

Not a test and not part of ``make evaluate``: a measurement script. For every development pair at its
fitted range (as :mod:`accuracy.evaluate` sets it), every scan line top to bottom, it forms the
per-segment cost tables S_i(a, b) of a matching term (:func:`golden.dp.segment_tables`' layout), adds
per-gene terms that couple a line to the previous line's solution, and finds the exact optimum by
dynamic programming (Viterbi over the genes). The coupled settings each keep their own previous line,
so each is the optimum of a chain of lines, as the hardware would run it.

Usage::

    .venv/bin/python scripts/cost_study.py [--pairs a,b] [--step K] [--jobs J] [--out FILE.json] TERM...

where a TERM is ``name:key=value,...`` (see :func:`parse_term`). Prints bad-2 per pair; ``--out``
appends the run to a JSON list (``docs/cost_study.json`` is the one ``make evaluate`` reports).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from accuracy.evaluate import development_pairs, load_pair, pair_config  # noqa: E402
from accuracy.io import pad_pair  # noqa: E402
from golden import preset  # noqa: E402
from golden.dp import pair_penalties  # noqa: E402
from golden.frame import matcher_lines  # noqa: E402
from golden.spline import disparity_float, round_table  # noqa: E402


def census(lines: np.ndarray, radius: int) -> np.ndarray:
    """Horizontal census codes (H, W, 2*radius) of each line: [I(x + j) > I(x)] for j = +-1..radius,
    the line's end pixel repeated past either end."""
    h, w = lines.shape
    x = np.arange(w)
    bits = []
    for j in [*range(-radius, 0), *range(1, radius + 1)]:
        bits.append(lines[:, np.clip(x + j, 0, w - 1)] > lines)
    return np.stack(bits, axis=-1)


def census2d(img: np.ndarray, rx: int, ry: int, sx: int = 1, sy: int = 1) -> np.ndarray:
    """2-D census codes (H, W, bits) of a whole (smoothed) image: [I(y + dy, x + dx) > I(y, x)] for the
    offsets of the (2 rx + 1) x (2 ry + 1) window every sx-th column and sy-th row (the centre left
    out), the image's edge pixels repeated past its edges."""
    h, w = img.shape
    ys, xs = np.arange(h), np.arange(w)
    bits = []
    for dy in range(-ry, ry + 1, sy):
        for dx in range(-rx, rx + 1, sx):
            if dx or dy:
                bits.append(img[np.clip(ys + dy, 0, h - 1)][:, np.clip(xs + dx, 0, w - 1)] > img)
    return np.stack(bits, axis=-1)


def highpass(lines: np.ndarray, radius: int) -> np.ndarray:
    """I(x) * (2r+1) minus the sum of the 2r+1 pixels around x (ends repeated): the line less its local
    mean, in integers (scaled by 2r+1)."""
    w = lines.shape[1]
    x = np.arange(w)
    acc = np.zeros_like(lines, dtype=np.int64)
    for j in range(-radius, radius + 1):
        acc += lines[:, np.clip(x + j, 0, w - 1)]
    return lines.astype(np.int64) * (2 * radius + 1) - acc


def parse_term(text: str) -> dict:
    """``name:k=v,k=v``: keys ``ssd`` (weight of squared differences, default 1), ``trunc`` (clip the
    squared difference there), ``sad``, ``cen`` (census weight per differing bit), ``cr`` (census
    radius, 4), ``hp`` (high-pass radius: match I - local mean instead of I), ``P`` (w2 = w3),
    ``lam``/``cap`` lists separated by ``/`` (coupling penalty min(lam * |d - prev|, cap) per gene);
    ``cy`` (vertical census radius: a 2-D census of (2 cr + 1) x (2 cy + 1) pixels of the smoothed
    images), ``csx``/``csy`` (the 2-D census window's column and row step: sparse windows), ``agg``
    (sum the matching term over the lines y - agg .. y + agg), and two stages after the DP on the
    disparity map: ``ref`` (per pixel, the level within +-ref of the spline's rounded disparity with the
    least matching term summed over x - rw .. x + rw) then ``med`` (the median of lines y - med ..
    y + med of the map, the frame's edge lines repeated)."""
    name, _, body = text.partition(":")
    t = {"name": name, "ssd": 1, "trunc": 0, "sad": 0, "cen": 0, "cr": 4, "hp": 0, "P": 256,
         "lam": "0", "cap": "0", "cy": 0, "csx": 1, "csy": 1, "agg": 0, "med": 0, "ref": 0, "rw": 0}
    for kv in filter(None, body.split(",")):
        k, v = kv.split("=")
        t[k] = v if k in ("lam", "cap") else int(v)
    lams = [int(v) for v in str(t["lam"]).split("/")]
    caps = [int(v) for v in str(t["cap"]).split("/")]
    t["coupling"] = [(a, c) for a in lams for c in caps if (a == 0) == (c == 0)] or [(0, 0)]
    return t


def describe(t: dict) -> str:
    """The matching term and weights of a parsed term, in words (the report's row label)."""
    parts = []
    if t["ssd"] or t["sad"]:
        kind = "SAD" if t["sad"] else "SSD"
        if t["hp"]:
            kind += f" of the line less its {2 * t['hp'] + 1}-pixel mean"
        if t["trunc"]:
            kind += f" truncated at {t['trunc']}"
        w = t["sad"] or t["ssd"]
        parts.append(kind if w == 1 else f"{w} x {kind}")
    if t["cen"] and t["cy"]:
        nb = sum(1 for dy in range(-t["cy"], t["cy"] + 1, t["csy"])
                 for dx in range(-t["cr"], t["cr"] + 1, t["csx"]) if dx or dy)
        sparse = f", every {t['csx']}x{t['csy']}" if t["csx"] > 1 or t["csy"] > 1 else ""
        window = f"{2 * t['cr'] + 1}x{2 * t['cy'] + 1}"
        parts.append(f"{t['cen']} x 2-D census Hamming ({window}{sparse}, {nb} bits)")
    elif t["cen"]:
        parts.append(f"{t['cen']} x census Hamming ({2 * t['cr']} bits)")
    text = " + ".join(parts)
    if t["agg"]:
        text = f"({text}) summed over {2 * t['agg'] + 1} lines"
    text += f"; w2 = w3 = {t['P']}"
    if t["ref"]:
        text += f"; then per pixel +-{t['ref']} search ({2 * t['rw'] + 1}-pixel window)"
    if t["med"]:
        text += f"; then vertical median of {2 * t['med'] + 1} lines"
    return text


def volumes(il: np.ndarray, ir: np.ndarray, cfg, t: dict):
    """A function y -> vol (W, levels) of the matching term ``t`` on line y."""
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    w = cfg.width
    x = np.arange(w)
    pos = np.clip(x[:, None] + lv[None, :], 0, w - 1)
    al, ar = il.astype(np.int64), ir.astype(np.int64)
    if t["hp"]:
        al, ar = highpass(al, t["hp"]), highpass(ar, t["hp"])
        scale = 2 * t["hp"] + 1
    else:
        scale = 1
    cl = cr = None
    if t["cen"] and t["cy"]:
        cl, cr = (census2d(v, t["cr"], t["cy"], t["csx"], t["csy"]) for v in (il, ir))
    elif t["cen"]:
        cl, cr = census(il, t["cr"]), census(ir, t["cr"])
    h = il.shape[0]

    def vol1(y):
        v = np.zeros((w, len(lv)), dtype=np.int64)
        if t["ssd"] or t["sad"]:
            diff = al[y][pos] - ar[y][:, None]
            if t["hp"]:
                diff = (diff + scale // 2) // scale  # back to grey levels
            e = np.abs(diff) if t["sad"] else diff * diff
            if t["trunc"]:
                e = np.minimum(e, t["trunc"])
            v += (t["sad"] or t["ssd"]) * e
        if t["cen"]:
            ham = (cl[y][pos] != cr[y][:, None, :]).sum(-1)
            v += t["cen"] * ham
        return v

    if not t["agg"]:
        return vol1

    def vol(y):  # the matching term summed over lines y - agg .. y + agg (edge lines repeated)
        return sum(vol1(min(max(y + dy, 0), h - 1)) for dy in range(-t["agg"], t["agg"] + 1))
    return vol


def solve_chain(tables, last, unary):
    """Exact optimum of K chains at once: tables (n-1, L, L), last (L,), unary (K, n, L) -> genes
    (K, n) as level indices."""
    k, n, levels = unary.shape
    acc = unary[:, 0].astype(np.int64)
    back = np.zeros((k, n, levels), dtype=np.int64)
    for i in range(n - 1):
        tot = acc[:, :, None] + tables[i][None]
        back[:, i + 1] = tot.argmin(1)
        acc = tot.min(1) + unary[:, i + 1]
    acc = acc + last[None]
    g = np.zeros((k, n), dtype=np.int64)
    g[:, -1] = acc.argmin(-1)
    rows = np.arange(k)
    for i in range(n - 1, 0, -1):
        g[:, i - 1] = back[rows, i, g[:, i]]
    return g


def refine(disp: np.ndarray, v: np.ndarray, cfg, r: int, rw: int) -> np.ndarray:
    """Per pixel, the whole-pixel level within +-r of the spline's rounded disparity ``disp`` (K, W)
    whose matching term ``v`` (W, levels), summed over the pixels x - rw .. x + rw, is least (ties to
    the nearest level)."""
    w, levels = v.shape
    c = np.concatenate([np.zeros((1, levels), dtype=np.int64), np.cumsum(v, axis=0)])
    x = np.arange(w)
    box = c[np.clip(x + rw + 1, 0, w)] - c[np.clip(x - rw, 0, w)]  # (W, levels)
    offs = np.array([0] + [s * j for j in range(1, r + 1) for s in (-1, 1)])
    base = np.rint(disp).astype(np.int64) - cfg.disp_min
    idx = np.clip(base[..., None] + offs, 0, levels - 1)  # (K, W, 2r+1)
    cost = box[x[None, :, None], idx]
    best = np.take_along_axis(idx, cost.argmin(-1)[..., None], -1)[..., 0]
    return (best + cfg.disp_min).astype(np.float64)


def study_pair(args) -> dict:
    pair, terms, step = args
    left, right, truth = load_pair(pair, preset("paper"))
    h, w = left.shape
    cfg = pair_config("segment", truth, w)
    lp, rp, tp = pad_pair(left, right, truth, cfg.width)
    # the smoothed pixels, whatever the segment preset matches (its census codes are formed here)
    il, ir = matcher_lines(lp, rp, dataclasses.replace(cfg, match="ssd"))
    m, n = cfg.spacing, cfg.n_genes
    levels = cfg.disp_levels
    lv = np.arange(cfg.disp_min, cfg.disp_max + 1)
    q = round_table(cfg)
    dd = lv[:, None, None] - cfg.disp_min + q.T[lv[None, :] - lv[:, None] + levels - 1]  # (a, b, r)
    seg_x = (np.arange(n - 1)[:, None] * m + np.arange(m)[None, :])[:, None, None, :]  # (n-1,1,1,m)
    pen1 = pair_penalties(dataclasses.replace(cfg, w2=1, w3=1))
    rows = np.arange(0, h, step)
    out = {"name": pair.name, "range": [cfg.disp_min, cfg.disp_max], "lines": len(rows), "terms": {}}
    t0 = time.perf_counter()
    for t in terms:
        vol_of = volumes(il, ir, cfg, t)
        pen = t["P"] * pen1
        coup = t["coupling"]
        lam = np.array([c[0] for c in coup])[:, None, None]
        cap = np.array([c[1] for c in coup])[:, None, None]
        prev = None
        bad = np.zeros(len(coup))
        known = 0
        k = t["med"]
        # the lines to solve: the studied ones and, for the vertical median, their neighbours
        need = sorted({min(max(int(y) + dy, 0), h - 1) for y in rows for dy in range(-k, k + 1)})
        maps = {}
        for y in need:
            v = vol_of(y)
            tables = v[seg_x, dd[None]].sum(-1) + pen[None]
            last = v[(n - 1) * m + np.arange(m)].sum(0)
            if prev is None:
                unary = np.zeros((len(coup), n, levels), dtype=np.int64)
            else:
                delta = np.abs(np.arange(levels)[None, None, :] - prev[:, :, None])
                unary = np.minimum(lam * delta, cap)
            g = solve_chain(tables, last, unary)
            prev = g
            disp = disparity_float(lv[g], cfg)
            if t["ref"]:
                disp = refine(disp, v, cfg, t["ref"], t["rw"])
            maps[y] = disp[:, ::-1][:, :w]
        for y in rows:
            if k:
                disp = np.median(np.stack([maps[min(max(int(y) + dy, 0), h - 1)]
                                           for dy in range(-k, k + 1)]), axis=0)
            else:
                disp = maps[y]
            tr = truth[y]
            ok = np.isfinite(tr)
            known += ok.sum()
            bad += (np.abs(disp[:, ok] - tr[ok][None]) > 2).sum(-1)
        out["terms"][t["name"]] = {f"{a}/{c}": round(100 * float(b) / known, 2)
                                   for (a, c), b in zip(coup, bad)}
    out["time_s"] = round(time.perf_counter() - t0, 1)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("terms", nargs="+")
    ap.add_argument("--pairs", default=None)
    ap.add_argument("--step", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None)
    a = ap.parse_args(argv)
    terms = [parse_term(s) for s in a.terms]
    pairs = development_pairs(names=a.pairs.split(",") if a.pairs else None)
    with ProcessPoolExecutor(a.jobs) as ex:
        reps = list(ex.map(study_pair, [(p, terms, a.step) for p in pairs]))
    for r in reps:
        print(r["name"], r["range"], r["time_s"], "s", json.dumps(r["terms"]), flush=True)
    keys = [(t["name"], k) for t in terms for k in reps[0]["terms"][t["name"]]]
    print("mean:")
    for name, k in keys:
        vals = [r["terms"][name][k] for r in reps]
        print(f"  {name} {k}: {np.mean(vals):.2f}  " + " ".join(f"{v:.1f}" for v in vals))
    if a.out:  # appended to the runs already in the file (docs/cost_study.json feeds the report)
        out = Path(a.out)
        runs = json.loads(out.read_text()) if out.exists() else []
        runs.append({"step": a.step, "terms": [{"name": t["name"], "spec": spec, "desc": describe(t)}
                                               for t, spec in zip(terms, a.terms)], "pairs": reps})
        out.write_text(json.dumps(runs, indent=1) + "\n")


if __name__ == "__main__":
    main()
