"""Reading stereo pairs and ground truth, and bringing them to the configured size.

Every problem with a user's input raises :class:`InputError` with a one-line message that names the
file and the problem; the command line prints it and exits with status 2.

Images: anything OpenCV reads (PNG, JPEG, TIFF, PPM, ...), grey or colour (converted to grey with
OpenCV's BT.601 weights), 8-bit or 16-bit (16-bit is reduced to its top 8 bits).

Ground truth (a disparity map on the left image's grid, in pixels):
``.npy`` (one 2-D array), ``.npz`` (the array named ``disparity``, or the only array), ``.pfm``
(Middlebury 2014), or an image: a 16-bit PNG holds disparity x 256 (the KITTI convention), an 8-bit
image the disparity itself, a float TIFF or EXR the disparity. Unknown pixels are ``inf``, NaN, 0 or
negative (so a true disparity of exactly 0 cannot be given in a ground truth file; a negative one,
impossible for a rectified pair seen by the left camera, is a marker such as KITTI's -1).

Sizes: a pair of another size is resized to the configured width x height (``cv2.INTER_AREA`` when
shrinking, ``cv2.INTER_LINEAR`` when growing) and its ground truth by nearest neighbour, with the
disparities multiplied by the horizontal scale; the report says so.
"""

from __future__ import annotations

import os
import zipfile

import cv2
import numpy as np
from skimage import data

from golden.config import Config

__all__ = ["InputError", "load_image", "load_truth", "fit_pair", "demo_pair"]

cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


class InputError(Exception):
    """A user input is missing, unreadable or inconsistent. The message is one line."""


def _check_file(path: str, what: str) -> None:
    if not os.path.exists(path):
        raise InputError(f"{what} {path}: no such file")
    if not os.path.isfile(path):
        raise InputError(f"{what} {path}: not a file")
    if not os.access(path, os.R_OK):
        raise InputError(f"{what} {path}: not readable (permission denied)")


def to_grey(img: np.ndarray, name: str = "image") -> np.ndarray:
    """An 8-bit grey image from a grey/BGR/BGRA image of 8 or 16 bits."""
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise InputError(f"{name}: unsupported pixel type {img.dtype} (need 8- or 16-bit integers)")
    if img.ndim == 3 and img.shape[2] == 1:
        img = img[:, :, 0]
    if img.ndim == 3:
        code = {3: cv2.COLOR_BGR2GRAY, 4: cv2.COLOR_BGRA2GRAY}.get(img.shape[2])
        if code is None:
            raise InputError(f"{name}: {img.shape[2]} channels (need 1, 3 or 4)")
        img = cv2.cvtColor(img, code)
    if img.ndim != 2 or min(img.shape) < 1:
        raise InputError(f"{name}: not a 2-D image (shape {img.shape})")
    return np.ascontiguousarray(img)


def load_image(path: str, what: str = "image") -> np.ndarray:
    _check_file(path, what)
    img = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if img is None:
        raise InputError(f"{what} {path}: not an image OpenCV can read")
    return to_grey(img, f"{what} {path}")


def _unknown_to_nan(d: np.ndarray) -> np.ndarray:
    d = d.astype(np.float32)
    d[~np.isfinite(d) | (d <= 0)] = np.nan
    return d


def load_truth(path: str) -> np.ndarray:
    """Ground-truth disparity as float32 with NaN where unknown."""
    _check_file(path, "ground truth")
    ext = os.path.splitext(path)[1].lower()
    try:
        if ext == ".npy":
            d = np.load(path, allow_pickle=False)
        elif ext == ".npz":
            with np.load(path, allow_pickle=False) as z:
                names = list(z.keys())
                if "disparity" in names:
                    d = z["disparity"]
                elif len(names) == 1:
                    d = z[names[0]]
                else:
                    raise InputError(f"ground truth {path}: several arrays ({', '.join(names)}) "
                                     "and none named 'disparity'")
        else:
            d = cv2.imread(path, cv2.IMREAD_UNCHANGED)
            if d is None:
                raise InputError(f"ground truth {path}: not a disparity file OpenCV can read")
            if d.ndim == 3:
                raise InputError(f"ground truth {path}: has {d.shape[2]} channels, need one")
            if d.dtype == np.uint16:
                d = d.astype(np.float32) / 256.0
    except InputError:
        raise
    except (ValueError, OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise InputError(f"ground truth {path}: cannot read ({exc})") from None
    d = np.asarray(d)
    if d.ndim != 2 or d.dtype.kind not in "fiu":
        raise InputError(f"ground truth {path}: need a 2-D numeric array, not {d.dtype} {d.shape}")
    return _unknown_to_nan(d)


def fit_pair(left: np.ndarray, right: np.ndarray, truth: np.ndarray | None, cfg: Config,
             names=("left", "right", "ground truth")):
    """Check sizes and resize to cfg; returns (left, right, truth, note) with note None or a text."""
    if left.shape != right.shape:
        raise InputError(f"{names[0]} is {left.shape[1]}x{left.shape[0]} but {names[1]} is "
                         f"{right.shape[1]}x{right.shape[0]}: a stereo pair must have one size")
    if truth is not None and truth.shape != left.shape:
        raise InputError(f"{names[2]} is {truth.shape[1]}x{truth.shape[0]} but the images are "
                         f"{left.shape[1]}x{left.shape[0]}")
    h, w = left.shape
    if (w, h) == (cfg.width, cfg.height):
        return left, right, truth, None
    interp = cv2.INTER_AREA if w >= cfg.width and h >= cfg.height else cv2.INTER_LINEAR
    size = (cfg.width, cfg.height)
    left = cv2.resize(left, size, interpolation=interp)
    right = cv2.resize(right, size, interpolation=interp)
    scale = cfg.width / w
    if truth is not None:
        truth = cv2.resize(truth, size, interpolation=cv2.INTER_NEAREST) * np.float32(scale)
    note = (f"resized from {w}x{h} to {cfg.width}x{cfg.height}; disparities scaled by {scale:.4f}")
    return left, right, truth, note


def demo_pair(cfg: Config):
    """The Middlebury 2014 motorcycle pair shipped in scikit-image, at the configured size."""
    left, right, truth = data.stereo_motorcycle()
    left = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
    right = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    truth = _unknown_to_nan(truth)
    return fit_pair(left, right, truth, cfg, ("demo left", "demo right", "demo ground truth"))
