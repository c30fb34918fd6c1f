"""The glasses' stereo camera: disparity to metres, and the ground plane seen from a known height.

A rectified pair, both cameras pitched down by the same angle and rolled by the same angle about
their optical axes (``roll_deg``, positive: the right side lower; the baseline then tilts with it). Image
coordinates: column ``u`` to the right, row ``v`` down, from the principal point ``(cx, cy)`` (the
image centre unless the rectification says otherwise: ``cx_px``, ``cy_px``). World
coordinates relative to the rig: ``x`` to the right, ``forward`` along the walking direction
(horizontal), ``height`` above the floor the walker stands on.

Defaults (a 640x480 imager on a glasses frame, the matcher's 0..63 px disparity range):

======================  ========  ===============================================================
focal length            500 px    a 65 degree horizontal field of view; the figure the matcher's
                                  configuration assumes (``golden.config``)
baseline                0.06 m    the two cameras 6 cm apart on the frame
camera height           1.60 m    eye height of a standing adult
horizon row             120       the row the horizontal at infinity falls on: the cameras look
                                  atan((239.5 - 120) / 500) = 13.4 degrees down, a walker's relaxed
                                  gaze; the floor is in view from 1.97 m ahead
======================  ========  ===============================================================

With these, disparity ``d`` px is ``f * B / d = 30 / d`` m along the optical axis (63 px: 0.48 m,
1 px: 30 m), and the floor at row ``v`` has disparity ``B * cos(pitch) / H * (v - horizon)``,
a straight line in ``v`` that is zero at the horizon and does not depend on the column.

In general (any pitch and roll) the floor is the plane ``d = (B / H) * (n_x (u - cx) + n_y (v - cy) +
n_z f)`` in (column, row, disparity), with ``n = (cos(pitch) sin(roll), cos(pitch) cos(roll),
sin(pitch))`` the floor's downward normal in camera coordinates; :mod:`warner.ground` fits that plane
to every frame's map.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

__all__ = ["Camera", "CameraError", "DEFAULT"]


class CameraError(ValueError):
    """A camera parameter is impossible (negative focal length, horizon outside reason, ...)."""


@dataclass(frozen=True)
class Camera:
    """Pinhole stereo rig on the walker's head.

    Parameters
    ----------
    focal_px : focal length in pixels (> 0).
    baseline_m : distance between the two cameras' centres in metres (> 0).
    height_m : height of the cameras above the floor in metres (> 0).
    horizon_row : image row of the horizon; less than ``cy`` when the cameras look down. Any
        finite row is accepted as long as the pitch it implies lies within +-60 degrees.
    width, height : image size in pixels.
    roll_deg : roll about the optical axis in degrees (positive: the right side lower), within +-30.
    cx_px, cy_px : the principal point (column, row) of the rectified images; None (the default) is
        the image centre ``((width - 1) / 2, (height - 1) / 2)``. A calibrated rig's rectification puts
        it elsewhere (``rig.Rectifier.principal_point``, 11 px from the centre on EuRoC): every
        bearing, the floor's plane and the horizon row's pitch are measured from it.
    """

    focal_px: float = 500.0
    baseline_m: float = 0.06
    height_m: float = 1.60
    horizon_row: float = 120.0
    width: int = 640
    height: int = 480
    roll_deg: float = 0.0
    cx_px: float | None = None
    cy_px: float | None = None

    def __post_init__(self):
        def check(ok, msg):
            if not ok:
                raise CameraError(msg)

        for name in ("focal_px", "baseline_m", "height_m", "horizon_row", "roll_deg"):
            v = getattr(self, name)
            check(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v),
                  f"{name} must be a finite number, not {v!r}")
        check(self.focal_px > 0, f"focal length must be positive, not {self.focal_px!r} px")
        check(self.baseline_m > 0, f"baseline must be positive, not {self.baseline_m!r} m")
        check(0 < self.height_m < 10, f"camera height must be 0..10 m, not {self.height_m!r} m")
        for name in ("width", "height"):
            v = getattr(self, name)
            check(isinstance(v, int) and not isinstance(v, bool) and v > 0,
                  f"image {name} must be a positive integer, not {v!r}")
        check(abs(self.roll_deg) <= 30, f"roll must be within +-30 degrees, not {self.roll_deg!r}")
        for name, size in (("cx_px", self.width), ("cy_px", self.height)):
            v = getattr(self, name)
            check(v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                and -0.5 <= v <= size - 0.5),
                  f"principal point {name} must lie in the image (0 .. {size - 1}), not {v!r}")
        check(abs(self.pitch_deg) <= 60,
              f"horizon row {self.horizon_row!r} implies a pitch of {self.pitch_deg:.0f} degrees "
              "(beyond +-60)")

    # ---- derived -------------------------------------------------------------------------------
    @property
    def cx(self) -> float:
        """Column of the principal point (the image centre unless ``cx_px`` is given)."""
        return (self.width - 1) / 2.0 if self.cx_px is None else float(self.cx_px)

    @property
    def cy(self) -> float:
        """Row of the principal point (the image centre unless ``cy_px`` is given)."""
        return (self.height - 1) / 2.0 if self.cy_px is None else float(self.cy_px)

    @property
    def pitch(self) -> float:
        """Downward pitch of the optical axis in radians (positive: looking down)."""
        return math.atan2(self.cy - self.horizon_row, self.focal_px)

    @property
    def pitch_deg(self) -> float:
        return math.degrees(self.pitch)

    @property
    def roll(self) -> float:
        """Roll about the optical axis in radians (positive: the right side lower)."""
        return math.radians(self.roll_deg)

    @property
    def normal(self) -> np.ndarray:
        """The floor's downward unit normal in camera coordinates (x right, y down, z along the axis)."""
        c = math.cos(self.pitch)
        return np.array([c * math.sin(self.roll), c * math.cos(self.roll), math.sin(self.pitch)])

    @property
    def fb(self) -> float:
        """focal length x baseline (px m): depth along the optical axis is ``fb / d``."""
        return self.focal_px * self.baseline_m

    def scaled(self, width: int, height: int) -> Camera:
        """The same rig seen through an image resized to ``width`` x ``height``."""
        sx = width / self.width
        sy = height / self.height
        horizon = (self.horizon_row + 0.5) * sy - 0.5
        cx = None if self.cx_px is None else (self.cx_px + 0.5) * sx - 0.5
        cy = None if self.cy_px is None else (self.cy_px + 0.5) * sy - 0.5
        return dataclasses.replace(self, focal_px=self.focal_px * sx, horizon_row=horizon,
                                   width=width, height=height, cx_px=cx, cy_px=cy)

    def describe(self) -> dict:
        d = dataclasses.asdict(self)
        d["cx_px"], d["cy_px"] = round(self.cx, 3), round(self.cy, 3)
        d["pitch_deg"] = round(self.pitch_deg, 3)
        d["nearest_floor_m"] = round(self.floor_distance(self.height - 1), 3)
        return d

    # ---- geometry ------------------------------------------------------------------------------
    def depth(self, disparity):
        """Depth along the optical axis (m) of a disparity (px); inf where d <= 0, NaN stays NaN
        (float64, or float32 for a float32 map)."""
        d = np.asarray(disparity)
        d = d if d.dtype == np.float32 else d.astype(np.float64)
        with np.errstate(divide="ignore", invalid="ignore"):
            z = self.fb / d
            if z.ndim:
                z[d <= 0] = np.inf
            elif d <= 0:
                z = np.float64(np.inf)
        return z

    def disparity_of_depth(self, depth):
        return self.fb / np.asarray(depth, dtype=np.float64)

    def points(self, disparity, rows=None, cols=None, dtype=np.float64):
        """(x, forward, height) in metres of every pixel of a disparity map.

        ``rows`` are the image rows of the map's rows (default 0 .. H-1), ``cols`` its columns. The
        map is on the left camera's grid; ``x`` is measured from the middle of the rig, ``forward``
        and ``height`` from the left camera (the two differ by millimetres under a roll). ``dtype``
        of the results (float32: half the memory traffic, for the warner's per-frame work).
        """
        d = np.asarray(disparity).astype(np.float32 if dtype == np.float32 else np.float64, copy=False)
        rows = np.arange(d.shape[0]) if rows is None else np.asarray(rows, dtype=np.float64)
        cols = np.arange(d.shape[1]) if cols is None else np.asarray(cols, dtype=np.float64)
        z = self.depth(d)
        ry = ((rows - self.cy) / self.focal_px)[:, None].astype(z.dtype)
        rx = ((cols - self.cx) / self.focal_px)[None, :].astype(z.dtype)
        if self.roll_deg:
            cr, sr = math.cos(self.roll), math.sin(self.roll)
            rx, ry = rx * cr - ry * sr, rx * sr + ry * cr
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        with np.errstate(invalid="ignore"):
            x = z * rx - self.baseline_m / 2.0 * math.cos(self.roll)
            down = z * (ry * c + s)
            forward = z * (c - ry * s)
        return x, forward, self.height_m - down

    def floor_disparity(self, rows, cols=None):
        """Disparity (px) of a flat floor at ``height_m`` below the cameras; <= 0 above the horizon.

        ``cols`` (default: the centre column) matters only with a roll; rows and columns broadcast."""
        v = np.asarray(rows, dtype=np.float64)
        if not self.roll_deg:
            d = self.baseline_m * math.cos(self.pitch) / self.height_m * (v - self.horizon_row)
            return d if cols is None else d + np.zeros(np.shape(cols))
        u = self.cx if cols is None else np.asarray(cols, dtype=np.float64)
        n = self.normal
        return self.baseline_m / self.height_m * (n[0] * (u - self.cx) + n[1] * (v - self.cy)
                                                  + n[2] * self.focal_px)

    def floor_distance(self, rows, cols=None):
        """Forward distance (m) of the floor seen at ``rows`` (and ``cols``, default the centre
        column, which matters only with a roll); inf at and above the horizon."""
        v = np.asarray(rows, dtype=np.float64)
        ry = (v - self.cy) / self.focal_px
        if self.roll_deg and cols is not None:
            rx = (np.asarray(cols, dtype=np.float64) - self.cx) / self.focal_px
            ry = rx * math.sin(self.roll) + ry * math.cos(self.roll)
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        g = ry * c + s
        with np.errstate(divide="ignore", invalid="ignore"):
            out = np.where(g > 1e-9, self.height_m * (c - ry * s) / np.where(g > 1e-9, g, 1.0), np.inf)
        return float(out) if out.ndim == 0 else out

    def bearing_deg(self, x, forward):
        """Bearing in degrees of a point (positive: to the right of the walking direction)."""
        return np.degrees(np.arctan2(x, forward))

    def project(self, x, forward, height):
        """(column, row, disparity) of world points on the left camera's grid (inverse of points)."""
        x = np.asarray(x, dtype=np.float64) + self.baseline_m / 2.0 * math.cos(self.roll)
        c, s = math.cos(self.pitch), math.sin(self.pitch)
        down = self.height_m - np.asarray(height, dtype=np.float64)
        fwd = np.asarray(forward, dtype=np.float64)
        zc = fwd * c + down * s
        yc = down * c - fwd * s
        if self.roll_deg:
            cr, sr = math.cos(self.roll), math.sin(self.roll)
            x, yc = x * cr + yc * sr, -x * sr + yc * cr
        u = self.cx + self.focal_px * x / zc
        v = self.cy + self.focal_px * yc / zc
        return u, v, self.fb / zc


DEFAULT = Camera()
