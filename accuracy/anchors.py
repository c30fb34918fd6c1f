"""OpenCV's block matchers on the same pair: the anchors every GA mode is measured against.

StereoBM with an 11-pixel block and StereoSGBM with a 5-pixel block, 64 disparities (the matcher's
limit 0..63), OpenCV's usual settings otherwise (SGBM: P1 = 8 x 5 x 5, P2 = 32 x 5 x 5). Pixels the
matchers leave without an estimate are NaN.
"""

from __future__ import annotations

import time

import cv2
import numpy as np

from golden.config import Config

__all__ = ["ANCHORS", "run_anchor"]

ANCHORS = ("StereoBM", "StereoSGBM")


def _num_disparities(cfg: Config) -> int:
    return max(16, -(-(cfg.disp_max + 1) // 16) * 16)


def run_anchor(name: str, left: np.ndarray, right: np.ndarray, cfg: Config):
    """(disparity float32 with NaN holes, seconds) of an OpenCV matcher on a grey pair."""
    nd = _num_disparities(cfg)
    if name == "StereoBM":
        m = cv2.StereoBM_create(numDisparities=nd, blockSize=11)
    elif name == "StereoSGBM":
        m = cv2.StereoSGBM_create(minDisparity=0, numDisparities=nd, blockSize=5, P1=8 * 25, P2=32 * 25,
                                  mode=cv2.STEREO_SGBM_MODE_SGBM)
    else:
        raise ValueError(f"unknown anchor {name!r}")
    t0 = time.perf_counter()
    raw = m.compute(left, right)
    seconds = time.perf_counter() - t0
    d = raw.astype(np.float32) / 16.0
    d[raw <= 0] = np.nan  # OpenCV marks pixels without an estimate by values <= 0 (minDisparity 0)
    return d, seconds
