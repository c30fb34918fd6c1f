"""Accuracy of a disparity map against ground truth.

Ground truth is a float map with NaN where unknown. ``bad1``/``bad2``/``bad4`` are the percentages of
pixels with known ground truth whose error exceeds 1, 2, 4 pixels, a pixel without an estimate (NaN
or infinite in the map) counting as bad. ``mae`` is the mean absolute error over the pixels that have
both, ``density`` the percentage of known-truth pixels that have an estimate.
"""

from __future__ import annotations

import numpy as np

__all__ = ["metrics"]


def metrics(disparity: np.ndarray, truth: np.ndarray) -> dict:
    disparity = np.asarray(disparity, dtype=np.float64)
    truth = np.asarray(truth, dtype=np.float64)
    if disparity.shape != truth.shape:
        raise ValueError(f"disparity {disparity.shape} and ground truth {truth.shape} differ in size")
    known = np.isfinite(truth)
    if not known.any():
        raise ValueError("the ground truth has no known pixel")
    est = np.isfinite(disparity) & known
    err = np.full(truth.shape, np.inf)
    err[est] = np.abs(disparity[est] - truth[est])
    e = err[known]
    out = {f"bad{t}": float(100.0 * np.mean(e > t)) for t in (1, 2, 4)}
    out["mae"] = float(np.mean(err[est])) if est.any() else float("nan")
    out["density"] = float(100.0 * est.sum() / known.sum())
    return out
