"""OpenCV's block matchers on the same pair: the anchors every GA mode is measured against.

StereoBM with an 11-pixel block and StereoSGBM with a 5-pixel block, OpenCV's usual settings
otherwise (SGBM: P1 = 8 x 5 x 5, P2 = 32 x 5 x 5). Both search the configured range: ``minDisparity``
is ``disp_min`` and ``numDisparities`` the smallest multiple of 16 that covers ``disp_max``, so a
pair whose range is fitted to its ground truth gives the anchors the same range as the GA. Pixels the
matchers leave without an estimate (OpenCV's values at or below ``16 * disp_min``) are NaN.

:func:`fill_holes` fills those holes from the background side along each line, the usual way to
compare a sparse matcher with a dense one.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from golden.config import Config

__all__ = ["ANCHORS", "num_disparities", "run_anchor", "fill_holes"]

ANCHORS = ("StereoBM", "StereoSGBM")


def num_disparities(cfg: Config) -> int:
    """OpenCV's ``numDisparities``: the smallest multiple of 16 that reaches ``disp_max`` from
    ``disp_min``."""
    return max(16, -(-(cfg.disp_max - cfg.disp_min + 1) // 16) * 16)


def run_anchor(name: str, left: np.ndarray, right: np.ndarray, cfg: Config):
    """(disparity float32 with NaN holes, seconds) of an OpenCV matcher on a grey pair."""
    nd = num_disparities(cfg)
    if name == "StereoBM":
        m = cv2.StereoBM_create(numDisparities=nd, blockSize=11)
        m.setMinDisparity(cfg.disp_min)
    elif name == "StereoSGBM":
        m = cv2.StereoSGBM_create(minDisparity=cfg.disp_min, numDisparities=nd, blockSize=5, P1=8 * 25,
                                  P2=32 * 25, mode=cv2.STEREO_SGBM_MODE_SGBM)
    else:
        raise ValueError(f"unknown anchor {name!r}")
    t0 = time.perf_counter()
    raw = m.compute(left, right)
    seconds = time.perf_counter() - t0
    d = raw.astype(np.float32) / 16.0
    d[raw <= 16 * cfg.disp_min] = np.nan  # OpenCV marks pixels without an estimate below the range
    return d, seconds


def fill_holes(disparity: np.ndarray) -> np.ndarray:
    """The map with every hole (NaN) filled from the background side along its line: each pixel
    without an estimate takes the smaller (farther) of the disparities of the nearest estimated
    pixels to its left and to its right on the same line, or the one of them that exists at the
    ends of a line. A line without any estimate stays empty."""
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim == 1:
        return fill_holes(d[None])[0]
    h, w = d.shape
    known = np.isfinite(d)
    x = np.arange(w)
    left = np.maximum.accumulate(np.where(known, x, -1), axis=1)  # nearest estimate at or left of x
    right = np.minimum.accumulate(np.where(known, x, w)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(h)[:, None]
    from_left = np.where(left >= 0, d[rows, np.clip(left, 0, w - 1)], np.nan)
    from_right = np.where(right < w, d[rows, np.clip(right, 0, w - 1)], np.nan)
    return np.where(known, d, np.fmin(from_left, from_right)).astype(np.float32)
