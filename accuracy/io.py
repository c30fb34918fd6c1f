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

Sizes: the matcher runs at the images' own size. :func:`pad_pair` widens a pair whose width is not a
whole number of control-point spacings by repeating its last column (the ground truth gets unknown
columns there), and the map is cropped back to the input's grid. :func:`resize_pair` (``--resize``,
and the demo pair, which is shown at the configured size) resizes with ``cv2.INTER_AREA`` when
shrinking and ``cv2.INTER_LINEAR`` when growing, the ground truth by nearest neighbour with the
disparities multiplied by the horizontal scale; the report and the summary say so.
"""

from __future__ import annotations

import math
import os
import zipfile

import cv2
import numpy as np
from skimage import data

from golden.config import Config

__all__ = ["InputError", "load_image", "load_truth", "check_pair", "resize_pair", "pad_pair", "work_width",
           "fit_pair", "demo_pair"]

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


def check_pair(left: np.ndarray, right: np.ndarray, truth: np.ndarray | None,
               names=("left", "right", "ground truth")) -> None:
    """InputError unless the two images and the ground truth have one size."""
    if left.shape != right.shape:
        raise InputError(f"{names[0]} is {left.shape[1]}x{left.shape[0]} but {names[1]} is "
                         f"{right.shape[1]}x{right.shape[0]}: a stereo pair must have one size")
    if truth is not None and truth.shape != left.shape:
        raise InputError(f"{names[2]} is {truth.shape[1]}x{truth.shape[0]} but the images are "
                         f"{left.shape[1]}x{left.shape[0]}")


def resize_pair(left: np.ndarray, right: np.ndarray, truth: np.ndarray | None, size: tuple[int, int]):
    """The pair (and its ground truth) resized to ``size`` = (width, height); returns (left, right,
    truth, note), note None when the size is already right."""
    h, w = left.shape
    width, height = size
    if (w, h) == (width, height):
        return left, right, truth, None
    interp = cv2.INTER_AREA if w >= width and h >= height else cv2.INTER_LINEAR
    left = cv2.resize(left, size, interpolation=interp)
    right = cv2.resize(right, size, interpolation=interp)
    scale = width / w
    if truth is not None:
        truth = cv2.resize(truth, size, interpolation=cv2.INTER_NEAREST) * np.float32(scale)
    return left, right, truth, f"resized from {w}x{h} to {width}x{height}; disparities scaled by {scale:.4f}"


def work_width(cfg: Config, image_width: int) -> int:
    """The smallest width >= ``image_width`` that is a multiple of the spacing and of the lanes."""
    step = math.lcm(cfg.spacing, cfg.lanes)
    return max(2 * cfg.spacing, -(-image_width // step) * step)


def pad_pair(left: np.ndarray, right: np.ndarray, truth: np.ndarray | None, width: int):
    """The pair widened to ``width`` by repeating each line's last pixel (the ground truth: unknown
    pixels), so that the line holds a whole number of control-point spacings; (left, right, truth)."""
    extra = width - left.shape[1]
    if extra < 0:
        raise ValueError(f"cannot pad a {left.shape[1]}-pixel line to {width}")
    if extra == 0:
        return left, right, truth
    left = np.pad(left, ((0, 0), (0, extra)), mode="edge")
    right = np.pad(right, ((0, 0), (0, extra)), mode="edge")
    if truth is not None:
        truth = np.pad(truth, ((0, 0), (0, extra)), constant_values=np.nan)
    return left, right, truth


def fit_pair(left: np.ndarray, right: np.ndarray, truth: np.ndarray | None, cfg: Config,
             names=("left", "right", "ground truth")):
    """Check sizes and resize to cfg; returns (left, right, truth, note) with note None or a text."""
    check_pair(left, right, truth, names)
    return resize_pair(left, right, truth, (cfg.width, cfg.height))


def demo_pair(cfg: Config, size: tuple[int, int] | None = None):
    """The Middlebury 2014 motorcycle pair shipped in scikit-image, resized to ``size`` = (W, H)
    (default the configured size); (left, right, truth, note)."""
    left, right, truth = data.stereo_motorcycle()
    left = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY)
    right = cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)
    truth = _unknown_to_nan(truth)
    return resize_pair(left, right, truth, size or (cfg.width, cfg.height))
