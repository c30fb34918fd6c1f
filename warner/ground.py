"""The ground in every frame: pitch, roll and camera height from the disparity map itself.

Glasses move with the head, so the warner cannot take the horizon row and the camera height as
given. Seen from a rectified stereo rig, a flat floor is a plane in (column ``u``, row ``v``,
disparity ``d``)::

    d = a (u - cx) + b (v - cy) + c,     (a, b, c / f) = (B / H) n

with ``n = (cos(pitch) sin(roll), cos(pitch) cos(roll), sin(pitch))`` the floor's downward unit
normal in camera coordinates (:class:`warner.camera.Camera`). So the plane's three coefficients
give the camera height ``H = B / |(a, b, c / f)|``, the pitch ``asin(n_z)`` and the roll
``atan2(n_x, n_y)``. Per frame (:func:`fit_ground`):

1. **v-disparity** (Labayrade, Aubert and Tarel 2002): a histogram of the disparities of each row
   (0.5 px bins) over the middle half of the columns (so a roll smears the line less). The floor is
   a slanted straight line ``d = b (v - horizon)`` in it; obstacles are vertical lines, the ceiling a
   line of the other slope, side walls a spread. The line is found by RANSAC on the histogram's
   cells, weighted by their counts, among the lines a floor can make (a height of 0.4-3 m, a pitch
   of -30 to 60 degrees).
2. **The plane.** Every pixel of the map near that line (every 16th column) is a ground candidate;
   a least-squares plane in (u, v, d) through them, refitted three times on the pixels within
   ``max(3 x MAD, 0.4 px)`` of the last fit (the tolerance grows with the disparity), gives the roll
   and refines pitch and height. The parameters' standard errors come from the fit's covariance.
3. **Checks.** The ground is *measured* only when enough pixels support it (at least 2 % of the
   candidates and of the grid, on at least 10 % of the rows) and the plane is one a walker's floor
   can be (pitch, roll and height within range).

:class:`GroundEstimator` smooths the measurements over frames with a Kalman filter per parameter
(a random walk whose step is the head's fastest plausible motion in one frame interval; the
measurement noise is the fit's standard error with a floor), and gates them: a measurement more
than ``gate_sigma`` standard deviations from the prediction is refused (a lower floor beyond a stair,
a wall). When the ground is not measured, or refused, the estimate is the last good one, marked
``source="fallback"``; from the second such frame on it returns to the median of the measurements
of the last ``revert_window_s`` (time constant ``revert_s``): a head's pose varies about its
posture, so the last good estimate (a bob's extreme, or a plane half on the floor beyond a stair's
edge as that floor leaves the view) ages into the posture. Before any measurement the estimate is
the prior (the camera the user gave, or the default glasses camera), ``source="prior"``. Once
settled (after ``settle_frames`` measurements), a measured height more than ``max_height_step_m``
(0.1 m) from the estimate is refused outright: the wearer's eye height does not jump, so that plane
is a stair's tread or the floor beyond a kerb (a drop-off), not the ground. Measurements refused
for ``relock_s`` in a row that agree with each other (and keep the height) restart the filter (the
glasses were pushed up or down).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from .camera import Camera

__all__ = ["GroundParams", "GroundFit", "GroundEstimate", "GroundEstimator", "fit_ground", "plane_to_pose",
           "SOURCES"]

SOURCES = ("measured", "fallback", "prior")


@dataclass(frozen=True)
class GroundParams:
    """Parameters of :func:`fit_ground` and :class:`GroundEstimator`."""

    col_step: int = 16                # every col_step-th column of the map is a ground candidate
    bin_px: float = 0.5               # v-disparity bin width
    min_disparity_px: float = 0.5     # nearer than the horizon's noise only
    min_height_m: float = 0.4
    max_height_m: float = 3.0
    min_pitch_deg: float = -30.0
    max_pitch_deg: float = 60.0
    max_roll_deg: float = 20.0
    line_tol_px: float = 0.75         # v-disparity line: inlier band half-width ...
    line_tol_rel: float = 0.04        # ... growing with the disparity
    plane_tol_px: float = 0.4         # plane refits: the tolerance's floor ...
    plane_tol_rel: float = 0.03       # ... growing with the disparity
    ransac_iters: int = 128
    refit_widen: tuple = (1.0, 1.0, 0.7, 0.7)   # least-squares refits: band widths in tolerances
    ransac_points: int = 1000         # the plane hypotheses are scored on at most this many pixels
    min_support: float = 0.02         # inliers: this share of the candidates and of the grid ...
    min_rows: float = 0.10            # ... on this share of the map's rows
    full_support: float = 0.15        # confidence 1: this share of the grid on the ground
    # Kalman filter: the head's fastest plausible motion (random-walk step per second) ...
    pitch_rate_deg_s: float = 30.0
    roll_rate_deg_s: float = 10.0
    height_rate_m_s: float = 0.3
    # ... the measurement noise's floor ...
    pitch_sigma_deg: float = 0.3
    roll_sigma_deg: float = 0.2
    height_sigma_m: float = 0.03
    # ... the prior's uncertainty, the gate and the restart
    prior_pitch_deg: float = 15.0
    prior_roll_deg: float = 5.0
    prior_height_m: float = 0.4
    gate_sigma: float = 4.0
    max_sigma_pitch_deg: float = 4.0  # the prediction's uncertainty is capped (the gate with it)
    max_sigma_roll_deg: float = 2.0
    relock_s: float = 1.5
    relock_height_m: float = 0.1      # ... onto a ground at most this much higher or lower
    max_height_step_m: float = 0.1    # a measured height this far from the estimate is refused: the
                                      # floor beyond a stair's edge or a tread is a drop-off, not the ground
    settle_frames: int = 5            # ... once this many measurements have been taken (the first
                                      # one, with no history, may be 10-15 cm off with a level camera)
    replace_unconfirmed: bool = True   # the walk's first estimate, until settled, is replaced by a
                                       # measurement that disagrees with it instead of refusing it (a
                                       # first plane may fit a wall; on since 2026-12-24, docs/warning.md)
    height_band_m: float = 0.0        # > 0: also refit on the pixels whose disparity places them within
                                      # this height of the plane (plane_tol_px there), and take that near
                                      # floor's plane when the far pixels pull the height by more
                                      # (_refit: a lower floor beyond a stair); 0 (default): off. 0.1
                                      # was measured (2026-12-21, warn8) and not adopted
    revert_s: float = 1.0             # while the ground is not measured, the estimate returns to the
                                      # median of the measurements of the last revert_window_s with this
                                      # time constant: a head's pose varies about its posture, and the
                                      # last estimate before the floor left the view (a stair's edge
                                      # under it) is the least trustworthy one; 0: held (before 2026-12-24)
    revert_window_s: float = 3.0
    fit_before_drop_off: bool = False  # True: the warning chain fits the plane to the floor nearer
                                       # than a confirmed in-path drop-off's edge (the tracker's
                                       # prediction), and the pixels beyond on that plane join it.
                                       # Measured 2026-12-24 (session 11), not adopted: docs/warning.md
    ransac_seed: int = 0              # frame k's RANSAC is seeded with ransac_seed + k (another value
                                      # is another draw: scripts/eval_ground_draws.py judges over several)

    def __post_init__(self):
        if not (isinstance(self.col_step, int) and self.col_step >= 1):
            raise ValueError(f"col_step must be a positive integer, not {self.col_step!r}")
        if not self.bin_px > 0:
            raise ValueError(f"bin_px must be positive, not {self.bin_px!r}")
        if not 0 < self.min_height_m < self.max_height_m:
            raise ValueError(f"height range {self.min_height_m!r}..{self.max_height_m!r} m is empty")
        if not (self.revert_s >= 0 and self.revert_window_s > 0):
            raise ValueError(f"revert_s must be >= 0 and revert_window_s > 0, not {self.revert_s!r} and "
                             f"{self.revert_window_s!r}")
        if not (isinstance(self.ransac_seed, int) and self.ransac_seed >= 0):
            raise ValueError(f"ransac_seed must be a non-negative integer, not {self.ransac_seed!r}")


@dataclass(frozen=True)
class GroundFit:
    """One frame's measurement (``ok`` False: the ground was not found, ``why`` says why)."""

    ok: bool
    why: str
    pitch_deg: float = math.nan
    roll_deg: float = math.nan
    height_m: float = math.nan
    sigma: tuple = (math.nan, math.nan, math.nan)   # standard errors of pitch (deg), roll (deg), height (m)
    inliers: int = 0                                 # supporting pixels of the map
    candidates: int = 0                              # pixels of the map with a usable disparity
    support: float = 0.0                             # inliers / the grid's pixels


@dataclass(frozen=True)
class GroundEstimate:
    """The ground the warner uses for one frame."""

    pitch_deg: float
    roll_deg: float
    height_m: float
    horizon_row: float
    confidence: float         # 0..1: the measurement's support (0 when not measured this frame)
    source: str               # measured | fallback | prior
    reason: str = ""          # why the ground was not measured (fallback, prior)
    inliers: int = 0
    age_s: float = 0.0        # since the last accepted measurement
    measured: GroundFit | None = None

    def camera(self, base: Camera) -> Camera:
        """``base`` with this estimate's pitch (as its horizon row), roll and height."""
        return dataclasses.replace(base, horizon_row=float(self.horizon_row), roll_deg=float(self.roll_deg),
                                   height_m=float(self.height_m))

    def as_dict(self) -> dict:
        out = {"pitch_deg": round(self.pitch_deg, 3), "roll_deg": round(self.roll_deg, 3),
               "height_m": round(self.height_m, 4), "horizon_row": round(self.horizon_row, 2),
               "confidence": round(self.confidence, 3), "source": self.source, "inliers": int(self.inliers)}
        if self.source != "measured":
            out["reason"] = self.reason
            out["age_s"] = round(self.age_s, 3)
        m = self.measured
        if m is not None and m.ok and self.source != "measured":
            out["refused"] = {"pitch_deg": round(m.pitch_deg, 3), "roll_deg": round(m.roll_deg, 3),
                              "height_m": round(m.height_m, 4)}
        return out


def plane_to_pose(a: float, b: float, c: float, cam: Camera) -> tuple:
    """(pitch deg, roll deg, height m) of the floor plane ``d = a (u - cx) + b (v - cy) + c``."""
    g = np.array([a, b, c / cam.focal_px], dtype=np.float64)
    norm = float(np.linalg.norm(g))
    if not norm > 0:
        return math.nan, math.nan, math.nan
    n = g / norm
    return (math.degrees(math.asin(max(-1.0, min(1.0, n[2])))), math.degrees(math.atan2(n[0], n[1])),
            cam.baseline_m / norm)


def _horizon(pitch_deg: float, cam: Camera) -> float:
    return cam.cy - cam.focal_px * math.tan(math.radians(pitch_deg))


def _line_ransac(v, d, w, cam: Camera, p: GroundParams, rng):
    """Best floor line ``d = s (v - h)`` among the v-disparity cells (v, d, weight w): (s, h, score)."""
    n = len(v)
    if n < 2:
        return None
    prob = w / w.sum()
    i = rng.choice(n, p.ransac_iters, p=prob)
    j = rng.choice(n, p.ransac_iters, p=prob)
    dv = v[j] - v[i]
    with np.errstate(divide="ignore", invalid="ignore"):
        s = (d[j] - d[i]) / dv
        h = v[i] - d[i] / s
    # the lines a floor can make: slope B cos(pitch) / H, horizon from the pitch
    steepest = math.radians(max(abs(p.min_pitch_deg), p.max_pitch_deg))
    s_lo = cam.baseline_m * math.cos(steepest) / p.max_height_m
    s_hi = cam.baseline_m / p.min_height_m
    h_lo, h_hi = _horizon(p.max_pitch_deg, cam), _horizon(p.min_pitch_deg, cam)
    ok = (np.abs(dv) >= 2) & (s >= s_lo) & (s <= s_hi) & (h >= h_lo) & (h <= h_hi)
    if not ok.any():
        return None
    s, h = s[ok], h[ok]
    tol = np.maximum(p.line_tol_px, p.line_tol_rel * d)
    res = np.abs(d[None, :] - s[:, None] * (v[None, :] - h[:, None]))
    score = ((res <= tol[None, :]) * w[None, :]).sum(axis=1)
    k = int(np.argmax(score))
    return float(s[k]), float(h[k]), float(score[k])


def _plane_ransac(A, d, tol, cam: Camera, p: GroundParams, rng, extra=None):
    """Best plausible floor plane through the band's pixels (rows of ``A``: u - cx, v - cy, 1);
    ``extra`` is one more hypothesis (the predicted plane)."""
    n = len(d)
    k = p.ransac_iters
    idx = rng.integers(0, n, size=(k, 3))
    M = A[idx]                                  # (k, 3, 3)
    det = np.linalg.det(M)
    good = np.abs(det) > 1e-6
    if not good.any():
        return None
    coef = np.linalg.solve(M[good], d[idx[good]][..., None])[..., 0]   # (k', 3)
    if extra is not None:
        coef = np.vstack([coef, extra[None, :]])
    g = coef * np.array([1.0, 1.0, 1.0 / cam.focal_px])
    norm = np.linalg.norm(g, axis=1)
    nz = np.clip(g[:, 2] / np.maximum(norm, 1e-12), -1, 1)
    pitch = np.degrees(np.arcsin(nz))
    roll = np.degrees(np.arctan2(g[:, 0], g[:, 1]))
    height = cam.baseline_m / np.maximum(norm, 1e-12)
    ok = ((pitch >= p.min_pitch_deg) & (pitch <= p.max_pitch_deg) & (np.abs(roll) <= p.max_roll_deg)
          & (height >= p.min_height_m) & (height <= p.max_height_m))
    if not ok.any():
        return None
    coef = coef[ok]
    sub = slice(None) if n <= p.ransac_points else rng.choice(n, p.ransac_points, replace=False)
    res = np.abs(A[sub].astype(np.float32) @ coef.T.astype(np.float32) - d[sub, None].astype(np.float32))
    score = (res <= tol[sub, None].astype(np.float32)).sum(axis=0)
    return coef[int(np.argmax(score))]


def fit_ground(disparity: np.ndarray, rows, cam: Camera, params: GroundParams | None = None,
               seed: int = 0, predicted: tuple | None = None, map_col_step: int = 1,
               max_forward_m: float | None = None) -> GroundFit:
    """Measure the floor plane in one left-view disparity map (its rows ``rows``; NaN unknown).

    Only ``cam``'s focal length, baseline and image size are used; its pitch, roll and height are
    what is measured. ``seed`` seeds the RANSAC (a frame's result does not depend on the others).
    ``predicted`` (pitch deg, roll deg, height m, and their standard deviations) is where the
    ground is expected: the candidates are then the pixels near that plane (tracking), and the
    v-disparity search runs only when too few are there (acquisition). ``map_col_step``: the map
    holds every map_col_step-th image column from column 0 (:func:`warner.obstacles.trusted`).
    ``max_forward_m``: the candidates are the pixels of the rows where the floor is no farther ahead
    than this (under the predicted pose, else ``cam``'s): the walker's own floor ends at a drop-off's
    edge, and the lower floor beyond it must not tilt the plane."""
    p = params or GroundParams()
    rng = np.random.default_rng(seed)
    d_all = np.asarray(disparity, dtype=np.float32)
    rows = np.arange(d_all.shape[0]) if rows is None else np.asarray(rows, dtype=np.float64)
    mcs = max(1, int(map_col_step))
    idx = np.arange(p.col_step // 2, d_all.shape[1] * mcs, p.col_step) // mcs
    idx = idx[idx < d_all.shape[1]]
    cols = idx * mcs                                  # their image columns
    d = d_all[:, idx]
    ok = np.isfinite(d) & (d > p.min_disparity_px)
    rr, cc = np.nonzero(ok)
    grid = d.size
    need = max(20.0, p.min_support * grid)
    dv = d[rr, cc].astype(np.float64)
    vv = rows[rr]
    uu = cols[cc].astype(np.float64)
    A = np.stack([uu - cam.cx, vv - cam.cy, np.ones_like(uu)], axis=1)
    tol = np.maximum(p.plane_tol_px, p.plane_tol_rel * dv)
    n_cand = len(rr)
    if max_forward_m is None:
        coef = _plane(rr, dv, vv, uu, A, tol, rows, cam, p, rng, predicted, grid, need, "")
    else:
        # the rows where the floor is nearer than the edge: chosen by the row, not by each pixel's
        # own disparity (which would keep the pixels whose noise brings them nearer, and tilt the
        # plane); the lower floor is seen above the edge's row
        seen = cam if predicted is None else dataclasses.replace(
            cam, horizon_row=_horizon(predicted[0], cam), roll_deg=float(predicted[1]),
            height_m=float(predicted[2]))
        k = seen.floor_distance(vv, uu) <= max_forward_m
        coef = _plane(rr[k], dv[k], vv[k], uu[k], A[k], tol[k], rows, cam, p, rng, predicted, grid, need,
                      f" nearer than the drop-off at {max_forward_m:.2f} m")
        if not isinstance(coef, GroundFit):
            # the pixels beyond on that plane join it (a floor that goes on past a patch); a lower
            # floor's do not
            coef = _lsq_refits(coef, A, dv, tol, p.refit_widen[-1:])
    if isinstance(coef, GroundFit):
        return coef
    return _finish(coef, A, dv, tol, rr, rows, cam, p, n_cand, grid, need)


def _plane(rr, dv, vv, uu, A, tol, rows, cam: Camera, p: GroundParams, rng, predicted, grid: int,
           need: float, which: str):
    """The floor plane's coefficients among the candidate pixels (map rows ``rr``, disparities, image
    rows and columns, design matrix, tolerances), or a failed :class:`GroundFit` (``which`` names
    the candidates in its reason)."""
    if len(rr) < need:
        return GroundFit(False, f"too few pixels with a disparity{which} ({len(rr)} of {grid})",
                         candidates=len(rr))
    coef = None
    if predicted is not None:
        coef = _tracked_plane(A, dv, tol, predicted, cam, p, rng, need)
    if coef is None:
        coef = _acquire(rr, dv, vv, uu, A, tol, rows, cam, p, rng, need)
        if isinstance(coef, GroundFit):
            return dataclasses.replace(coef, candidates=len(rr))
    return _refit(coef, A, dv, tol, cam, p, need)


def _lsq_refits(coef, A, dv, tol, widths, mask=None):
    """Least-squares refits on the inliers, band by band (``widths`` in tolerances); ``mask``: the
    pixels allowed to be inliers."""
    for widen in widths:
        inl = np.abs(A @ coef - dv) <= widen * tol
        if mask is not None:
            inl &= mask
        if inl.sum() < 3:
            break
        coef, *_ = np.linalg.lstsq(A[inl], dv[inl], rcond=None)
    return coef


def _refit(coef, A, dv, tol, cam: Camera, p: GroundParams, need: float):
    """The plane's refits on its inliers, from a wider band down to the tolerance (a hypothesis a
    little off is pulled onto the whole floor first).

    With ``p.height_band_m`` > 0 the refits are also run on the *near* pixels alone: those whose
    disparity places them within height_band_m of the plane (the height plane_tol_px makes at
    disparity d is H plane_tol_px / d). Far away, near the horizon, a lower floor or a stair's treads
    beyond an edge pass the tolerance of a plane tilted towards them, and the refits on every pixel
    settle on that compromise (pitch and height both low). The near floor's plane (the far pixels on
    it joining its last refit) is taken instead when the two planes' camera heights differ by more
    than height_band_m (the far pixels are another level) and it explains more of the near pixels
    (not a mirror image or another patch below the floor)."""
    full = _lsq_refits(coef, A, dv, tol, p.refit_widen)
    if not p.height_band_m > 0:
        return full
    near = dv >= p.plane_tol_px * _plane_height(coef, cam) / p.height_band_m
    if (np.abs(A @ coef - dv) <= tol)[near].sum() < need:
        return full    # too few such pixels (the floor seen only far away)
    nf = _lsq_refits(coef, A, dv, tol, p.refit_widen, near)
    nf = _lsq_refits(nf, A, dv, tol, p.refit_widen[-1:])
    if abs(_plane_height(full, cam) - _plane_height(nf, cam)) <= p.height_band_m:
        return full
    n_full = int((near & (np.abs(A @ full - dv) <= tol)).sum())
    n_nf = int((near & (np.abs(A @ nf - dv) <= tol)).sum())
    return nf if n_nf > n_full else full


def _plane_height(coef, cam: Camera) -> float:
    """The camera height of a plane's coefficients (a, b, c)."""
    g = np.asarray(coef, dtype=np.float64) * np.array([1.0, 1.0, 1.0 / cam.focal_px])
    return float(cam.baseline_m / max(float(np.linalg.norm(g)), 1e-12))


def plane_of(pitch_deg: float, roll_deg: float, height_m: float, cam: Camera) -> np.ndarray:
    """Coefficients (a, b, c) of the floor plane of a pose (the inverse of :func:`plane_to_pose`)."""
    t, r = math.radians(pitch_deg), math.radians(roll_deg)
    n = (math.cos(t) * math.sin(r), math.cos(t) * math.cos(r), math.sin(t))
    return cam.baseline_m / height_m * np.array([n[0], n[1], n[2] * cam.focal_px])


def _tracked_plane(A, dv, tol, predicted, cam: Camera, p: GroundParams, rng, need):
    pitch, roll, height, sp, sr, sh = predicted
    if sp > 10 or sr > 10 or sh > 0.3:
        return None   # too uncertain to track: acquire
    coef = plane_of(pitch, roll, height, cam)
    # how far the plane may have moved: 3 sigma of the prediction, in disparity
    dp = np.abs(A @ (plane_of(pitch + 3 * sp, roll, height, cam) - coef))
    dr = np.abs(A @ (plane_of(pitch, roll + 3 * sr, height, cam) - coef))
    dd = A @ coef
    band = np.abs(dv - dd) <= tol + dp + dr + np.abs(dd) * min(0.5, 3 * sh / height)
    if band.sum() < need:
        return None
    return _plane_ransac(A[band], dv[band], tol[band], cam, p, rng, extra=coef)


def _acquire(rr, dv, vv, uu, A, tol, rows, cam: Camera, p: GroundParams, rng, need):
    # 1. v-disparity of the middle half of the columns; in each row only its dominant disparities
    #    (a floor row puts its pixels in one or two bins, a side wall spreads them); the floor line
    mid = np.abs(uu - cam.cx) <= cam.width / 4
    nb = int(math.ceil(float(dv.max()) / p.bin_px)) + 1
    cell = rr[mid] * nb + np.floor(dv[mid] / p.bin_px).astype(np.int64)
    vdisp = np.bincount(cell, minlength=len(rows) * nb).reshape(len(rows), nb).astype(np.float64)
    peak = vdisp >= np.maximum(2.0, 0.3 * vdisp.max(axis=1, keepdims=True))
    ri, bi = np.nonzero(peak)
    line = _line_ransac(rows[ri].astype(np.float64), (bi + 0.5) * p.bin_px, np.sqrt(vdisp[ri, bi]), cam, p,
                        rng)
    if line is None:
        return GroundFit(False, "no floor line in the v-disparity")
    s, h = line[0], line[1]
    # 2. the ground candidates: pixels near that line, wide enough for a roll of max_roll_deg;
    #    a RANSAC plane through them, then least squares on its inliers
    smear = cam.baseline_m / p.min_height_m * math.sin(math.radians(p.max_roll_deg)) * np.abs(uu - cam.cx)
    smear = np.minimum(smear, s * np.abs(uu - cam.cx) * math.tan(math.radians(p.max_roll_deg)))
    band = np.abs(dv - s * (vv - h)) <= np.maximum(p.line_tol_px, p.line_tol_rel * dv) + smear
    if band.sum() < need:
        return GroundFit(False, f"too few pixels near the floor line ({int(band.sum())})")
    coef = _plane_ransac(A[band], dv[band], tol[band], cam, p, rng)
    if coef is None:
        return GroundFit(False, "no floor plane through the v-disparity line")
    return coef


def _finish(coef, A, dv, tol, rr, rows, cam: Camera, p: GroundParams, n_cand: int, grid: int, need: float):
    inl = np.abs(A @ coef - dv) <= tol
    n_in = int(inl.sum())
    support = n_in / grid
    if n_in < need:
        return GroundFit(False, f"too few ground pixels ({n_in}, {need:.0f} needed)", inliers=n_in,
                         candidates=n_cand, support=support)
    n_rows = len(np.unique(rr[inl]))
    if n_rows < max(3, p.min_rows * len(rows)):
        return GroundFit(False, f"ground pixels on {n_rows} rows only", inliers=n_in, candidates=n_cand,
                         support=support)
    pitch, roll, height = plane_to_pose(*coef, cam)
    if not (p.min_pitch_deg <= pitch <= p.max_pitch_deg and abs(roll) <= p.max_roll_deg
            and p.min_height_m <= height <= p.max_height_m):
        return GroundFit(False, f"not a floor: pitch {pitch:.1f} deg, roll {roll:.1f} deg, "
                                f"height {height:.2f} m",
                         pitch, roll, height, inliers=n_in, candidates=n_cand, support=support)
    # standard errors: the plane's covariance through the pose's Jacobian (finite differences)
    r = dv[inl] - A[inl] @ coef
    sig2 = float(np.sum(r * r)) / max(1, n_in - 3)
    try:
        cov = sig2 * np.linalg.inv(A[inl].T @ A[inl])
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.nan)
    J = np.zeros((3, 3))
    base = np.array([pitch, roll, height])
    for k in range(3):
        e = np.zeros(3)
        e[k] = 1e-6 * max(1.0, abs(coef[k]))
        J[:, k] = (np.array(plane_to_pose(*(coef + e), cam)) - base) / e[k]
    sigma = tuple(float(v) for v in np.sqrt(np.abs(np.diag(J @ cov @ J.T))))
    return GroundFit(True, "", pitch, roll, height, sigma, n_in, n_cand, support)


class GroundEstimator:
    """The ground over frames: :func:`fit_ground` in each, a Kalman filter per parameter, the gate
    and the fallback (see the module's docstring).

    ``prior`` is the camera the user gave (its pitch, roll and height start the filter; with
    ``prior_given`` False they are only defaults, with a wide uncertainty)."""

    def __init__(self, prior: Camera, fps: float, params: GroundParams | None = None,
                 prior_given: bool = False):
        if not (isinstance(fps, (int, float)) and fps > 0):
            raise ValueError(f"fps must be positive, not {fps!r}")
        self.cam = prior
        self.fps = float(fps)
        self.p = params or GroundParams()
        p = self.p
        self.x = np.array([prior.pitch_deg, prior.roll_deg, prior.height_m], dtype=np.float64)
        scale = 1.0 if prior_given else 3.0
        self.P = (scale * np.array([p.prior_pitch_deg, p.prior_roll_deg, p.prior_height_m])) ** 2
        self.q = np.array([p.pitch_rate_deg_s, p.roll_rate_deg_s, p.height_rate_m_s])
        self.r_floor = np.array([p.pitch_sigma_deg, p.roll_sigma_deg, p.height_sigma_m])
        # while the ground is unseen the gate widens only so far: 16 degrees of pitch, 8 of roll (a
        # steeper plane is a stair's or a ramp's, not a nod's; a real change is taken by the restart)
        self.p_cap = np.array([p.max_sigma_pitch_deg, p.max_sigma_roll_deg,
                               p.max_height_step_m / p.gate_sigma]) ** 2
        self.last_t: float | None = None
        self.last_good_t: float | None = None
        self.refused: list = []     # (t, measurement) refused in a row
        self.frames = 0
        self.prior_given = bool(prior_given)
        self.n_good = 0             # measurements taken since the filter (re)started
        self.settled = False        # settle_frames measurements in a row taken once
        self.taken: list = []       # (t, measurement) taken in the last revert_window_s

    def update(self, disparity, rows, t_s: float, map_col_step: int = 1,
               drop_off_m: float | None = None) -> GroundEstimate:
        """One frame's map at time ``t_s`` (every ``map_col_step``-th image column): the estimate the
        detector is to use for it. ``drop_off_m``: the nearest drop-off's edge ahead, where it is
        expected in this frame (the tracker's): the plane is fitted to the floor nearer than it, and
        the pixels beyond join it only where they lie on it (:func:`fit_ground`'s ``max_forward_m``)."""
        p = self.p
        dt = 1.0 / self.fps if self.last_t is None else max(t_s - self.last_t, 1e-3)
        self.last_t = t_s
        if self.last_good_t is not None:
            # predict: the head may have moved; never so far that a lower floor passes the gate
            self.P = np.minimum(self.P + (self.q * dt) ** 2, self.p_cap)
            if p.revert_s > 0 and self.last_good_t < t_s - dt - 1e-9 and len(self.taken) >= p.settle_frames:
                # not measured last frame either: return towards the head's posture
                posture = np.median(np.array([e[1] for e in self.taken]), axis=0)
                self.x = posture + (self.x - posture) * math.exp(-dt / p.revert_s)
        predicted = None
        if self.last_good_t is not None or self.prior_given:
            predicted = tuple(self.x) + tuple(np.sqrt(self.P))
        fit = fit_ground(disparity, rows, self.cam, p, seed=p.ransac_seed + self.frames, predicted=predicted,
                         map_col_step=map_col_step, max_forward_m=drop_off_m)
        self.frames += 1
        reason = fit.why
        if fit.ok:
            z = np.array([fit.pitch_deg, fit.roll_deg, fit.height_m])
            R = np.maximum(np.nan_to_num(np.array(fit.sigma), nan=1e9), self.r_floor) ** 2
            innov = z - self.x
            gate = np.abs(innov) <= p.gate_sigma * np.sqrt(self.P + R)
            if self.n_good >= p.settle_frames:
                gate[2] &= abs(innov[2]) <= p.max_height_step_m
            if gate.all():
                K = self.P / (self.P + R)
                self.x = self.x + K * innov
                self.P = (1 - K) * self.P
                self.last_good_t = t_s
                self.refused = []
                self.n_good += 1
                self.taken = [e for e in self.taken if e[0] > t_s - p.revert_window_s] + [(t_s, z)]
                self.settled |= self.n_good >= p.settle_frames
                return self._estimate("measured", fit, "")
            if p.replace_unconfirmed and 0 < self.n_good < p.settle_frames and not self.settled:
                # the walk's first estimate, from fewer than settle_frames measurements, and this one
                # disagrees: it was never confirmed (a first plane may fit a wall or a lintel), so the
                # filter starts again from this measurement rather than let it refuse every later one
                self.x, self.P = z, R
                self.last_good_t, self.refused, self.n_good, self.taken = t_s, [], 1, [(t_s, z)]
                return self._estimate("measured", fit, "unconfirmed estimate replaced: this measurement "
                                                       "disagreed with it")
            # refused; a run of refusals that agree with each other restarts the filter
            self.refused.append((t_s, z, R))
            self.refused = [e for e in self.refused if e[0] > t_s - p.relock_s - 1e-9]
            span = self.refused[-1][0] - self.refused[0][0]
            zs = np.array([e[1] for e in self.refused])
            agree = (zs.max(axis=0) - zs.min(axis=0)) <= p.gate_sigma * np.sqrt(self.p_cap + R)
            near = abs(z[2] - self.x[2]) <= p.relock_height_m
            if span >= p.relock_s - 0.5 / self.fps and agree.all() and near:
                self.x, self.P = z, R
                self.last_good_t = t_s
                self.refused = []
                self.n_good = 1
                self.taken = [(t_s, z)]
                return self._estimate("measured", fit, "")
            names = ("pitch", "roll", "height")
            bad = [names[k] for k in range(3) if not gate[k]]
            reason = (f"measurement refused: {', '.join(bad)} {'jumps' if len(bad) > 1 else 'jumps'} "
                      f"beyond {p.gate_sigma:g} sigma of the last estimate")
        source = "prior" if self.last_good_t is None else "fallback"
        return self._estimate(source, fit, reason)

    def _estimate(self, source: str, fit: GroundFit, reason: str) -> GroundEstimate:
        p_full = self.p.full_support
        pitch, roll, height = (float(v) for v in self.x)
        age = 0.0 if self.last_good_t is None or source == "measured" else self.last_t - self.last_good_t
        conf = float(min(1.0, fit.support / p_full)) if source == "measured" else 0.0
        return GroundEstimate(pitch, roll, height, _horizon(pitch, self.cam), conf, source, reason,
                              fit.inliers, float(age), fit)
