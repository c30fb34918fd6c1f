"""From a disparity map to obstacles, drop-offs and overhangs, and from frames to time to impact.

What the paper's PowerPC software does with the map (section 4.2), kept as ``rule="paper"``: keep the
pixels whose disparity is at least the maximum minus an automated threshold (the top 20 % of the
disparity range), filter with a 3x3 erosion and a 3x3 dilation, and take the connected regions. A
single outlier pixel sets the maximum, so on a real matcher's map the rule often keeps a handful of
wrong pixels; ``rule="percentile"`` is the same with the 99th percentile for the maximum and a
minimum region size.

The default, ``rule="robust"``, does what section 4.2 leaves as future work, with the camera model
(:class:`warner.camera.Camera`) and the known camera height:

1. a 5x5 median of the disparity and a texture test on the left image (a matcher cannot be trusted
   where the image is flat);
2. every pixel to (x, forward, height); the floor (height within a tolerance that grows with the
   disparity's uncertainty) and its glare are discarded, and so is anything above the head;
3. pixels above the floor form obstacle candidates; pixels where the floor should be but the surface
   is lower form drop-off candidates (a curb, a descending stair, a hole);
4. 3x3 erosion and dilation (OpenCV), cuts at depth discontinuities, connected regions (OpenCV), a
   minimum region size;
5. for each region: the part inside the walking corridor (``corridor_m`` either side of the walking
   line), its distance (10th percentile of the forward distance), its bearing, and its kind: an
   *overhang* when its lowest point is above a cane's reach (and it does not run out of the bottom of
   the image), else an *obstacle*; a drop-off's distance is the floor distance of its near edge.

Tracking over frames and time to impact are in :mod:`warner.tracking`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from .camera import Camera

__all__ = ["RULES", "DetectorParams", "Detection", "FrameDetections", "detect", "trusted", "paper_mask",
           "side_of"]

RULES = ("robust", "paper", "percentile")
KINDS = ("obstacle", "overhang", "drop-off")
_K3 = np.ones((3, 3), np.uint8)


@dataclass(frozen=True)
class DetectorParams:
    """Parameters of :func:`detect` (lengths in metres, areas in full-resolution pixels)."""

    rule: str = "robust"
    top_fraction: float = 0.20        # the paper's automated threshold: the top 20 % of the range
    percentile: float = 99.0          # "percentile": the robust stand-in for the maximum
    min_area_px: int = 200            # smallest region kept (0.07 % of a 640x480 image)
    corridor_m: float = 0.30          # half-width of the walking corridor
    min_in_path_px: int = 60          # corridor pixels a region needs to count as in the path
    max_range_m: float = 8.0          # farther is not a warning (6.7 s at walking speed)
    median_ksize: int = 5             # median filter of the disparity (0: none)
    texture_min: float = 1.5          # grey levels: local std below this is "flat", not trusted
    texture_along_rows: bool = True   # obstacles: the std along the rows too (texture_mask)
    min_confidence: float = 0.5       # the two images must agree (NCC) at the map's disparity
    disparity_sigma_px: float = 0.5   # disparity noise behind the floor tolerance
    floor_k: float = 2.5              # floor tolerance: floor_k sigma of the height ...
    drop_k: float = 2.0               # ... and below the floor, for drop-offs (a region must also be
                                      # drop_min_width_m wide with its median drop_min_m down)
    floor_min_m: float = 0.15         # ... and at least this
    head_clearance_m: float = 0.25    # above camera height + this: overhead, ignored
    overhang_min_m: float = 0.70      # lowest point above a cane's reach: an overhang
    drop_min_m: float = 0.10          # a drop-off is at least this far below the floor
    drop_min_width_m: float = 0.30    # ... and at least this wide
    depth_jump: float = 0.15          # relative disparity jump that separates two regions
    depth_jump_px: float = 1.5        # ... and at least this many pixels
    close_px: int = 7                 # closing that joins the pieces of one surface across holes
    rim_rows: int = 2                 # a drop-off's edge: the floor within this many map rows below it
    col_step: int = 2                 # the robust rule works on every col_step-th column (the map's
                                      # rows are every 4th line already; 2 columns still resolve 1 cm at 1 m)

    def __post_init__(self):
        if self.rule not in RULES:
            raise ValueError(f"rule must be one of {', '.join(RULES)}, not {self.rule!r}")
        if not 0 < self.top_fraction < 1:
            raise ValueError(f"top_fraction must be in (0, 1), not {self.top_fraction!r}")
        if self.median_ksize not in (0, 3, 5):
            raise ValueError(f"median_ksize must be 0, 3 or 5, not {self.median_ksize!r}")
        if not (isinstance(self.col_step, int) and 1 <= self.col_step <= 4):
            raise ValueError(f"col_step must be 1 .. 4, not {self.col_step!r}")


@dataclass
class Detection:
    kind: str
    distance_m: float       # along the walking direction, to the region's near part
    x_m: float              # lateral position of the near part (+ right)
    bearing_deg: float      # + right
    in_path: bool
    box: tuple              # (u0, v0, u1, v1) image pixels, inclusive
    area_px: int            # full-resolution pixels
    height_lo_m: float
    height_hi_m: float
    touches_bottom: bool
    label: int              # region number in FrameDetections.labels
    tag: str | None = None  # what it is, when the ground truth is known (evaluation only)
    bounded: bool = False   # the near part is out of view: distance_m is only an upper bound

    @property
    def side(self) -> str:
        return side_of(self.bearing_deg)

    def as_dict(self) -> dict:
        return {"kind": self.kind, "distance_m": round(self.distance_m, 3), "x_m": round(self.x_m, 3),
                "bearing_deg": round(self.bearing_deg, 2), "side": self.side, "in_path": self.in_path,
                "box": [int(v) for v in self.box], "area_px": int(self.area_px)}


@dataclass
class FrameDetections:
    """One frame's detections and its per-pixel maps, on the map's grid: its rows ``rows`` and every
    ``col_step``-th image column (:meth:`full` gives a map at the image's ``width``)."""

    detections: list
    labels: np.ndarray               # int32 (rows, columns): region number + 1 of each pixel, 0 none
    rows: np.ndarray                 # image rows of the map's rows
    classes: np.ndarray | None = None  # uint8: 0 unknown, 1 floor, 2 obstacle, 3 drop, 4 overhead/far
    corridor: np.ndarray | None = None  # bool: inside the walking corridor
    col_step: int = 1
    width: int | None = None

    def full(self, name: str):
        """``labels``, ``classes`` or ``corridor`` at every image column (each map column stands for
        ``col_step`` of them); None stays None."""
        a = getattr(self, name)
        if a is None or self.col_step == 1:
            return a
        return np.repeat(a, self.col_step, axis=1)[:, :self.width]


def side_of(bearing_deg: float, centre_deg: float = 5.0) -> str:
    """``left``, ``centre`` or ``right`` of a bearing (centre: within +-centre_deg)."""
    if bearing_deg < -centre_deg:
        return "left"
    if bearing_deg > centre_deg:
        return "right"
    return "centre"


# ---- the paper's rule -----------------------------------------------------------------------------
def paper_mask(disparity: np.ndarray, top_fraction: float = 0.2, percentile: float | None = None,
               step: int = 1):
    """Pixels with disparity >= top - top_fraction x (top - bottom), eroded and dilated 3x3.

    ``top`` and ``bottom`` are the maximum and minimum of the finite disparities (the paper), or the
    ``percentile`` and ``100 - percentile`` percentiles. ``step``: the map holds every step-th image
    row, and the 3x3 element shrinks vertically to match.
    """
    d = np.asarray(disparity, dtype=np.float32)
    ok = np.isfinite(d)
    if not ok.any():
        return np.zeros(d.shape, bool)
    vals = d[ok]
    if percentile is None:
        hi, lo = float(vals.max()), float(vals.min())
    else:
        hi, lo = (float(v) for v in np.percentile(vals, [percentile, 100 - percentile]))
    thr = hi - top_fraction * (hi - lo)
    mask = (ok & (np.where(ok, d, -np.inf) >= thr)).astype(np.uint8)
    k3 = _kernel(step)
    mask = cv2.dilate(cv2.erode(mask, k3), k3)
    return mask.astype(bool)


def _regions(mask: np.ndarray, connectivity: int = 8):
    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=connectivity)
    return n, lab, stats


def _paper_detect(d, rows, cam: Camera, p: DetectorParams) -> FrameDetections:
    pct = None if p.rule == "paper" else p.percentile
    step = _row_step(rows)
    mask = paper_mask(d, p.top_fraction, pct, step)
    min_area = 1 if p.rule == "paper" else max(1, p.min_area_px // step)
    n, lab, stats = _regions(mask)
    x, fwd, h = cam.points(np.where(mask, d, np.nan), rows)
    dets, labels = [], np.zeros(d.shape, np.int32)
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_area:
            continue
        sel = lab == k
        dd = float(np.median(d[sel]))
        if not dd > 0:
            continue
        cols = np.nonzero(sel)[1]
        u = float(np.median(cols))
        v = float(np.median(rows[np.nonzero(sel)[0]]))
        xx, ff, hh = (float(a[0, 0]) for a in cam.points(np.array([[dd]]), [v], [u]))
        in_path = int(np.sum(np.abs(x[sel]) <= p.corridor_m)) * step >= p.min_in_path_px
        labels[sel] = len(dets) + 1
        dets.append(Detection("obstacle", ff, xx, float(math.degrees(math.atan2(xx, ff))), bool(in_path),
                              _box(sel, rows), int(stats[k, cv2.CC_STAT_AREA]) * step,
                              float(np.nanpercentile(h[sel], 5)), float(np.nanpercentile(h[sel], 95)),
                              bool(sel[-1].any()), len(dets) + 1))
    return FrameDetections(dets, labels, rows)


# ---- the default: camera model, floor, corridor ---------------------------------------------------
def _kernel(step: int, size: int = 3, col_step: int = 1) -> np.ndarray:
    """A size x size structuring element (the paper's is 3x3) on a map of every ``step``-th image row
    and every ``col_step``-th column."""
    return np.ones((max(1, int(round(size / step))) | 1, max(1, int(round(size / col_step))) | 1), np.uint8)


def _median(d: np.ndarray, k: int, step: int, col_step: int = 1) -> np.ndarray:
    """k x k median in image pixels, ignoring NaN, on a map of every ``step``-th row (k columns,
    about k/step rows), at every ``col_step``-th column (from column 0; the window still spans k
    neighbouring columns). NaN where the whole window is NaN."""
    kh = max(1, int(round(k / step))) | 1
    pad = np.pad(np.asarray(d, np.float32), ((kh // 2, kh // 2), (k // 2, k // 2)), mode="edge")
    # np.nanmedian, fast: sorting puts the NaN last; the median of the n finite values is the mean
    # of the sorted values (n - 1) // 2 and n // 2 (one value when n is odd); all-NaN stays NaN
    if kh == 1 and k == 5:
        return _median5([pad[:, i:i + d.shape[1]:col_step] for i in range(5)])
    win = np.lib.stride_tricks.sliding_window_view(pad, (kh, k)).reshape(d.shape + (kh * k,))[:, ::col_step]
    srt = np.sort(win, axis=-1)
    n = np.isfinite(srt).sum(axis=-1)
    lo = np.take_along_axis(srt, np.maximum((n - 1) // 2, 0)[..., None], axis=-1)[..., 0]
    hi = np.take_along_axis(srt, np.minimum(n // 2, kh * k - 1)[..., None], axis=-1)[..., 0]
    with np.errstate(invalid="ignore"):
        return np.where(n > 0, (lo + hi) / np.float32(2), np.float32(np.nan)).astype(np.float32)


def _median5(win: list) -> np.ndarray:
    """NaN-ignoring median of five arrays: a 9-comparator sorting network with NaN as +inf, then
    the middle of the finite ones. Equal to ``np.nanmedian`` of their stack (float32)."""
    fin = [np.isfinite(w) for w in win]
    v = [np.where(f, w, np.float32(np.inf)) for f, w in zip(fin, win)]
    # the sorting network, without the comparators whose larger output is never used again (only
    # the three smallest values are needed)
    for i, j in ((0, 1), (3, 4), (2, 4), (2, 3), (0, 3), (0, 2), (1, 4), (1, 3), (1, 2)):
        if (i, j) in ((1, 4), (1, 3)):
            v[i] = np.minimum(v[i], v[j])
        else:
            v[i], v[j] = np.minimum(v[i], v[j]), np.maximum(v[i], v[j])
    n = fin[0].astype(np.int8)
    for f in fin[1:]:
        n += f
    lo = np.where(n >= 5, v[2], np.where(n >= 3, v[1], v[0]))
    hi = np.where(n >= 4, v[2], np.where(n >= 2, v[1], v[0]))
    with np.errstate(invalid="ignore"):
        return np.where(n > 0, (lo + hi) / np.float32(2), np.float32(np.nan)).astype(np.float32)


def match_confidence(left: np.ndarray, right: np.ndarray, disparity: np.ndarray, window: int = 9,
                     col_step: int = 1):
    """Zero-mean normalised cross-correlation of the left image and the right image shifted by the
    disparity, over ``window`` columns: near 1 where the map really matches the two images, low
    where the matcher guessed (flat or repetitive texture). NaN disparity gives 0. ``col_step``:
    the result at every col_step-th column only (the windows still span their neighbours)."""
    L = np.asarray(left, np.float32)
    R = np.asarray(right, np.float32)
    d = np.asarray(disparity, np.float32)
    ok = np.isfinite(d)
    h, w = L.shape
    mx = (np.arange(w, dtype=np.float32)[None, :] - np.where(ok, d, 0)).astype(np.float32)
    my = np.repeat(np.arange(h, dtype=np.float32)[:, None], w, axis=1)
    Rw = cv2.remap(R, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    k = (window, 1)
    c = slice(None, None, col_step)
    ml, mr = cv2.blur(L, k)[:, c], cv2.blur(Rw, k)[:, c]
    vl = cv2.blur(L * L, k)[:, c] - ml * ml
    vr = cv2.blur(Rw * Rw, k)[:, c] - mr * mr
    cov = cv2.blur(L * Rw, k)[:, c] - ml * mr
    ncc = cov / np.sqrt(np.maximum(vl, 1e-3) * np.maximum(vr, 1e-3))
    return np.where(ok[:, c] & (mx[:, c] >= 0), ncc, 0.0)


def _row_step(rows: np.ndarray) -> int:
    if len(rows) < 2:
        return 1
    return max(1, int(round(float(np.median(np.diff(rows))))))


def _box(sel: np.ndarray, rows: np.ndarray) -> tuple:
    rr, cc = np.nonzero(sel)
    return (int(cc.min()), int(rows[rr.min()]), int(cc.max()), int(rows[rr.max()]))


def texture_mask(left: np.ndarray, min_std: float, step: int = 1, col_step: int = 1,
                 along_rows: bool = False) -> np.ndarray:
    """Pixels whose neighbourhood (9 columns by about 9 image rows) has a grey-level std >= min_std
    (at every ``col_step``-th column). ``along_rows``: the std along each row's 9 columns, averaged
    over the rows, so that only texture along the epipolar line counts; a horizontal edge (a lintel,
    a shelf, the top of a wall) varies down the columns but not along a row, and gives the matcher
    nothing to match (the aperture problem)."""
    img = cv2.blur(np.asarray(left, np.float32), (5, 1))
    rows_k = max(1, 9 // step) | 1
    if along_rows:
        mean = cv2.blur(img, (9, 1))[:, ::col_step]
        var = cv2.blur(cv2.blur(img * img, (9, 1))[:, ::col_step] - mean * mean, (1, rows_k))
        return var >= np.float32(min_std) ** 2
    k = (9, rows_k)
    mean = cv2.blur(img, k)[:, ::col_step]
    var = cv2.blur(img * img, k)[:, ::col_step] - mean * mean
    return var >= np.float32(min_std) ** 2


def _cuts(d: np.ndarray, p: DetectorParams) -> np.ndarray:
    """Pixels beside a disparity jump (to a 4-neighbour) larger than the relative threshold."""
    cut = np.zeros(d.shape, bool)
    for axis in (0, 1):
        a, b = (d[:-1], d[1:]) if axis == 0 else (d[:, :-1], d[:, 1:])
        thr = np.maximum(p.depth_jump_px, p.depth_jump * np.maximum(a, b))
        with np.errstate(invalid="ignore"):
            j = np.abs(a - b) > thr
        nearer_a = j & (a < b)  # cut the farther side, so the nearer object keeps its outline
        nearer_b = j & (b < a)
        if axis == 0:
            cut[:-1] |= nearer_a
            cut[1:] |= nearer_b
        else:
            cut[:, :-1] |= nearer_a
            cut[:, 1:] |= nearer_b
    return cut


def trusted(d, rows, p: DetectorParams, left=None, right=None) -> np.ndarray:
    """Step 1 of the robust rule: the map where texture and the two images' agreement trust it,
    5x5-median filtered; NaN elsewhere (float32). The ground estimate reads this map too.

    The result holds every ``p.col_step``-th column of the map (image columns 0, col_step, ...;
    the median's window still spans its 5 neighbouring columns): what :func:`detect` (with
    ``prepared=True``) and :func:`warner.ground.fit_ground` (``map_col_step``) are given."""
    d = np.asarray(d, dtype=np.float32)
    rows = np.asarray(rows)
    step = _row_step(rows)
    cs = p.col_step
    valid = np.isfinite(d) & (d > 0.25)
    # the median reads 5 neighbouring columns: the texture and agreement tests are needed at every
    # column with a median, at the map's columns (every cs-th) only without one
    tc = cs if not p.median_ksize else 1
    if left is not None and p.texture_min > 0:
        valid[:, ::tc] &= texture_mask(left, p.texture_min, step, tc)
    if left is not None and right is not None and p.min_confidence > -1:
        with np.errstate(invalid="ignore"):
            valid[:, ::tc] &= match_confidence(left, right, d, col_step=tc) >= p.min_confidence
    df = np.where(valid, d, np.float32(np.nan))
    if p.median_ksize:
        df = _median(df, p.median_ksize, step, cs)
        valid = valid[:, ::cs] & (df > 0.25)
    else:
        df, valid = df[:, ::cs], valid[:, ::cs]
    return np.where(valid, df, np.float32(np.nan))


def _robust_detect(d, rows, cam: Camera, p: DetectorParams, left=None, right=None,
                   prepared: bool = False) -> FrameDetections:
    cs = p.col_step
    step = _row_step(rows)
    df = d if prepared else trusted(d, rows, p, left, right)
    cols = np.arange(0, cam.width, cs)
    if df.shape[1] != len(cols):
        raise ValueError(f"a prepared map of {df.shape[1]} columns does not hold every {cs}-th of "
                         f"{cam.width}")
    if left is not None and p.texture_along_rows and p.texture_min > 0:
        # Obstacles only from disparities with texture along the row (the ground estimate, which
        # reads the trusted map before this, keeps the floor's foreshortened texture): a horizontal
        # edge, a door's lintel, gives a line matcher no horizontal cue, and its guess there
        # made a phantom head-height obstacle (docs/warning.md, session 9).
        df = np.where(texture_mask(left, p.texture_min, step, cs, along_rows=True)[:, :df.shape[1]], df,
                      np.float32(np.nan))
    fdet = _robust_regions(df, rows, cols, cam, p, step, cs)
    fdet.col_step, fdet.width = cs, cam.width
    return fdet


def _robust_regions(df, rows, cols, cam: Camera, p: DetectorParams, step: int, cs: int) -> FrameDetections:
    """The robust rule's steps 2-5 on a trusted map of the image columns ``cols``."""
    d = df
    area = step * cs             # image pixels per map pixel
    valid = np.isfinite(df)
    x, fwd, h = cam.points(df, rows, cols, dtype=np.float32)
    with np.errstate(invalid="ignore", divide="ignore"):
        sigma_h = np.abs(cam.height_m - h) * p.disparity_sigma_px / df
        tol = np.maximum(p.floor_min_m, p.floor_k * sigma_h)
        near = valid & (fwd > 0) & (fwd <= p.max_range_m)
        floor = near & (np.abs(h) <= tol)
        above = near & (h > tol) & (h <= cam.height_m + p.head_clearance_m)
        # below the horizon (two rows down, in every column: the roll tilts it)
        below_floor_rows = (cam.floor_disparity(rows[:, None], cols[None, :])
                            > cam.floor_disparity(cam.horizon_row + 2))
        tol_drop = np.maximum(p.floor_min_m, p.drop_k * sigma_h)
        drop = near & below_floor_rows & (h < -np.maximum(tol_drop, p.drop_min_m))
    classes = np.zeros(d.shape, np.uint8)
    classes[valid] = 4
    classes[floor] = 1
    classes[above] = 2
    classes[drop] = 3

    dets = []
    labels = np.zeros(d.shape, np.int32)
    min_area = max(1, p.min_area_px // area)
    cuts = _cuts(df, p)
    k3 = _kernel(step, 3, cs)
    corridor = np.abs(x) <= p.corridor_m

    # obstacles and overhangs: the paper's 3x3 erosion and dilation remove specks; a closing joins
    # the pieces of one surface across the holes the texture and agreement tests leave; regions are
    # never joined across a depth discontinuity
    m = cv2.dilate(cv2.erode(above.astype(np.uint8), k3), k3)
    kc = _kernel(step, p.close_px, cs)
    m = cv2.erode(cv2.dilate(m, kc), kc).astype(bool) & ~cuts & ~(valid & ~above)
    n, lab, stats = _regions(m, connectivity=4)
    found = []
    for k in range(1, n):
        sel = (lab == k) & above
        if sel.sum() < min_area:
            continue
        det = _describe(sel, "obstacle", rows, cols, x, fwd, h, p, area)
        if det is not None:
            found.append((sel, det))
    # pieces of one object (split by a hole or a cut inside it): one above the other, at one distance
    merged = True
    while merged:
        merged = False
        for i in range(len(found)):
            for j in range(i + 1, len(found)):
                a, b = found[i][1], found[j][1]
                near = abs(a.distance_m - b.distance_m) <= 0.3 + 0.05 * max(a.distance_m, b.distance_m)
                overlap = min(a.box[2], b.box[2]) >= max(a.box[0], b.box[0])
                gap = max(a.box[1], b.box[1]) - min(a.box[3], b.box[3])
                if near and overlap and gap <= 3 * step + 3:
                    sel = found[i][0] | found[j][0]
                    det = _describe(sel, "obstacle", rows, cols, x, fwd, h, p, area)
                    found[i] = (sel, det)
                    del found[j]
                    merged = True
                    break
            if merged:
                break
    for sel, det in found:
        if det.height_lo_m >= p.overhang_min_m and not det.touches_bottom:
            det.kind = "overhang"
        det.label = len(dets) + 1
        labels[sel] = det.label
        dets.append(det)

    # drop-offs
    m = cv2.dilate(cv2.erode(drop.astype(np.uint8), k3), k3).astype(bool) & drop
    n, lab, stats = _regions(m, connectivity=8)
    for k in range(1, n):
        if stats[k, cv2.CC_STAT_AREA] < min_area:
            continue
        sel = lab == k
        hs = h[sel]
        if not np.median(hs) < -p.drop_min_m:
            continue
        xs = x[sel]
        if np.percentile(xs, 95) - np.percentile(xs, 5) < p.drop_min_width_m:
            continue
        if _floor_resumes_nearer(sel & corridor, floor, fwd, rows, cols, cam):
            continue
        det = _describe(sel, "drop-off", rows, cols, x, fwd, h, p, area)
        if det is None:
            continue
        # the near edge: where the floor stops. Measured where the map sees it: the floor pixels just
        # below the region's lower rim, in its columns (their disparity is the edge's distance, and a
        # pitch error of the ground hardly changes it); else the floor distance of the rim's row
        part = sel & (np.abs(x) <= p.corridor_m) if det.in_path else sel
        rr, cc = np.nonzero(part)
        low = np.full(d.shape[1], -1, np.int64)   # each column's lowest map row of the region
        np.maximum.at(low, cc, rr)
        ccol = np.flatnonzero(low >= 0)
        rim = rows[low[ccol]]
        lo = low[ccol]
        below = [floor[np.minimum(lo + k, d.shape[0] - 1), ccol] & (lo + k < d.shape[0])
                 for k in range(1, p.rim_rows + 1)]
        fb_ = np.stack([fwd[np.minimum(lo + k, d.shape[0] - 1), ccol] for k in range(1, p.rim_rows + 1)])
        ok = np.stack(below)
        at_rim = ok.any(axis=0)
        if at_rim.sum() * 4 >= len(ccol) and at_rim.sum() >= 3:
            # per column the nearest floor row below the rim; the edge is the 25th percentile of them
            first = np.argmax(ok, axis=0)
            dist_cols = fb_[first, np.arange(len(ccol))][at_rim]
            # the rim's floor pixel may carry the lower surface's disparity (a matcher blurs the
            # discontinuity: the golden segment matcher gives the rim row the next disparity level).
            # The floor rows further below calibrate the ground's row distances to the map
            # (disparity distance over row distance: the ground's height and pitch errors); the
            # rim's floor pixel is then no farther than its row's calibrated floor distance
            scale = _floor_row_scale(floor, fwd, lo + 1 + first, ccol, at_rim,
                                     rows, cols, cam, p.rim_rows)
            if scale is not None:
                rb = np.minimum(lo + 1 + first, d.shape[0] - 1)[at_rim]
                fdr = cam.floor_distance(rows[rb], cols[ccol[at_rim]] if cam.roll_deg else None)
                dist_cols = np.minimum(dist_cols, scale * fdr)
            det.distance_m = float(np.percentile(dist_cols, 25))
            det.bounded = False
        else:
            edge_row = float(np.percentile(rim, 75)) + step / 2.0
            edge_col = float(np.median(cols[cc])) if cam.roll_deg else None
            det.distance_m = float(cam.floor_distance(min(edge_row, cam.height - 1), edge_col))
            det.bounded = det.touches_bottom  # the edge itself is below the view
        det.label = len(dets) + 1
        labels[sel] = det.label
        dets.append(det)
    return FrameDetections(dets, labels, rows, classes, corridor)


def _floor_row_scale(floor, fwd, first_row, ccol, at_rim, rows, cols_img, cam: Camera, rim_rows: int):
    """Median of (disparity distance / the ground's floor distance of the row) over the floor pixels
    2 .. 2 * rim_rows + 1 map rows below each column's first floor row under a drop-off's rim (the
    columns ``ccol`` where ``at_rim``): how far the map's floor lies beyond the ground's, there.
    None with fewer than 3 such pixels."""
    n = floor.shape[0]
    out = []
    for k in range(2, 2 + 2 * rim_rows):
        r = first_row + k
        inside = r < n
        r = np.minimum(r, n - 1)
        fl = floor[r, ccol] & inside & at_rim
        if not fl.any():
            continue
        fd = cam.floor_distance(rows[r[fl]], cols_img[ccol[fl]] if cam.roll_deg else None)
        out.append(fwd[r[fl], ccol[fl]] / fd)
    ratios = np.concatenate(out) if out else np.zeros(0)
    ratios = ratios[np.isfinite(ratios)]
    return float(np.median(ratios)) if len(ratios) >= 3 else None


def _floor_resumes_nearer(sel, floor, fwd, rows, cols_img, cam: Camera) -> bool:
    """A drop-off region seen through a gap in the floor (the floor at the walker's level comes back
    beyond it, above it in the image) can only show what lies nearer than where the floor comes
    back: the ray through the gap meets the gap's far side first. A region whose median distance
    lies beyond the (median) distance at which the floor resumes in its columns is no surface
    below the floor: the floor's mirror image of a ceiling lamp (glare) or a mismatch. The floor
    beyond a real edge does not come back at the walker's level. ``sel`` is the region's part in
    the walking corridor (what would be warned; beside it a wall's foot at the floor's height
    could pass for the floor). Where the floor comes back is known to a map row: the region must
    lie beyond it by more than the floor's depth of one map row there (far away, where the floor's
    tolerance has widened, a lower floor's last row and the row above it are one surface)."""
    ri, ci = np.nonzero(sel)
    if not len(ri):
        return False
    cols = np.unique(ci)
    top = np.full(sel.shape[1], sel.shape[0], np.int64)
    np.minimum.at(top, ci, ri)
    above = floor[:, cols] & (np.arange(sel.shape[0])[:, None] < top[cols][None, :])
    has = above.any(axis=0)
    if has.sum() * 2 < len(cols):
        return False
    # in each column the floor pixel nearest above the region (the gap's far rim)
    last = sel.shape[0] - 1 - np.argmax(above[::-1], axis=0)
    r, c = last[has], cols[has]
    resume = fwd[r, c]
    up = np.maximum(r - 1, 0)
    with np.errstate(invalid="ignore"):
        row_depth = (cam.floor_distance(rows[up], cols_img[c]) - cam.floor_distance(rows[r], cols_img[c]))
    return bool(np.median(fwd[sel]) > np.median(resume) + np.nanmedian(np.abs(row_depth)))


def _describe(sel, kind, rows, cols, x, fwd, h, p: DetectorParams, area: int):
    # the region's bounding box first: the same pixels in the same order, from much smaller arrays
    ri, ci = np.flatnonzero(sel.any(axis=1)), np.flatnonzero(sel.any(axis=0))
    if not len(ri):
        return None
    win = (slice(ri[0], ri[-1] + 1), slice(ci[0], ci[-1] + 1))
    cs = int(cols[1] - cols[0]) if len(cols) > 1 else 1
    box = (int(cols[ci[0]]), int(rows[ri[0]]), int(cols[ci[-1]]) + cs - 1, int(rows[ri[-1]]))
    sw = sel[win]
    xs, fs, hs = x[win][sw], fwd[win][sw], h[win][sw]
    inp = np.abs(xs) <= p.corridor_m
    in_path = int(inp.sum()) * area >= p.min_in_path_px
    bottom = sel[-1]
    if in_path:
        # what the walker would run into is the part inside the corridor: its distance, bearing,
        # heights (a branch growing from a trunk beside the path is an overhang)
        xs_, fs_, hs = xs[inp], fs[inp], hs[inp]
        bottom = bottom & (np.abs(x[-1]) <= p.corridor_m)
    else:
        xs_, fs_ = xs, fs
    dist = float(np.percentile(fs_, 10))
    band = fs_ <= dist + 0.3
    xn = float(np.median(xs_[band]))
    fn = float(np.median(fs_[band]))
    if not (math.isfinite(dist) and dist > 0):
        return None
    h_lo, h_hi = np.percentile(hs, [5, 95])
    return Detection(kind, dist, xn, float(math.degrees(math.atan2(xn, max(fn, 1e-3)))), bool(in_path),
                     box, int(sw.sum()) * area, float(h_lo), float(h_hi), bool(bottom.any()), 0)


def detect(disparity: np.ndarray, cam: Camera, rows=None, params: DetectorParams | None = None,
           left: np.ndarray | None = None, right: np.ndarray | None = None,
           prepared: bool = False) -> FrameDetections:
    """Obstacles, overhangs and drop-offs in one left-view disparity map.

    ``disparity`` holds the map's computed rows only (NaN where unknown), ``rows`` their image rows
    (default 0 .. H-1); ``left`` and ``right`` the images' same rows (optional: the texture test
    needs ``left``, the agreement test both). ``prepared``: the map is already :func:`trusted`
    (every ``col_step``-th column; the robust rule then skips its step 1). The labels, classes and
    corridor of the result are on the map's grid (``FrameDetections.full`` at the image's width).
    ``cam`` is the ground of this frame: its pitch, roll and height (from :mod:`warner.ground`, or
    fixed).
    """
    p = params or DetectorParams()
    d = np.asarray(disparity, dtype=np.float32)
    rows = np.arange(d.shape[0]) if rows is None else np.asarray(rows, dtype=np.int64)
    if d.ndim != 2 or d.shape[0] != len(rows):
        raise ValueError(f"disparity of shape {d.shape} does not match {len(rows)} rows")
    width = len(range(0, cam.width, p.col_step)) if (prepared and p.rule == "robust") else cam.width
    if d.shape[1] != width:
        raise ValueError(f"disparity is {d.shape[1]} wide but the camera {cam.width}"
                         + (f" (every {p.col_step}-th column: {width})" if width != cam.width else ""))
    if p.rule == "robust":
        return _robust_detect(d, rows, cam, p, left, right, prepared)
    return _paper_detect(d, rows, cam, p)

