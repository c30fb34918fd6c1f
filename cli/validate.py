"""Checks of the inputs that several commands share, each refusing a user mistake with one line
(:class:`cli.errors.UserError`) before any long work starts.

* :func:`check_fps`: a frame rate, bounded to :data:`FPS_RANGE` (a rate of 1e-6 would make the
  warning's WAV 715 GiB long, one of 0.001 a 184 MB file for three frames);
* :func:`check_truth_lines`: a ground truth must have a known pixel on the selected lines, or no
  metric can be computed; ``seeing-eye sim`` checks it before the model is built.
"""

from __future__ import annotations

import math

import numpy as np

from .errors import UserError

__all__ = ["FPS_RANGE", "check_fps", "check_truth_lines"]

#: Frame rates a sequence may have, in frames per second: a camera of one frame a second up to a
#: high-speed camera (the warning's taps and its WAV are laid out on this time base).
FPS_RANGE = (1.0, 240.0)


def check_fps(fps, option: str = "--fps") -> float | None:
    """``fps`` (None passes) as a float within :data:`FPS_RANGE`; ``option`` names it in the error."""
    if fps is None:
        return None
    lo, hi = FPS_RANGE
    try:
        value = float(fps)
    except (TypeError, ValueError):
        raise UserError(f"{option} {fps!r}: must be a number") from None
    if not (math.isfinite(value) and lo <= value <= hi):
        raise UserError(f"{option} {fps}: must be {lo:g} .. {hi:g} frames per second")
    return value


def check_truth_lines(truth: np.ndarray | None, sel: range, what: str = "ground truth") -> None:
    """UserError if ``truth`` (NaN where unknown) has no known pixel on any of the lines ``sel``."""
    if truth is None:
        return
    rows = np.asarray(list(sel), dtype=np.intp)
    if not np.isfinite(truth[rows]).any():
        lines = f"{sel.start}:{sel.stop}:{sel.step}" if len(sel) > 1 else str(sel.start)
        raise UserError(f"{what}: no known disparity on the selected lines ({lines}); choose other --lines "
                        "or a ground truth that covers them")
