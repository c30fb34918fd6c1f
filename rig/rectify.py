"""Rectification of a calibrated stereo pair: undistorted, row-aligned images for the line matcher.

:class:`Rectifier` runs ``cv2.stereoRectify`` once with ``CALIB_ZERO_DISPARITY`` (the principal points
of the two rectified images coincide, so a point at infinity has disparity 0), builds the two
remapping tables with ``cv2.initUndistortRectifyMap`` and applies them with ``cv2.remap`` (bilinear,
black outside the source image). After it, a scene point lies on the same row in both images and its
depth is ``focal_px * baseline_m / disparity``.

:func:`vertical_offset` measures how well rows are aligned on real frames: the median of
``|y_left - y_right|`` over SIFT features matched between the two images (SIFT rather than ORB:
ORB's keypoints sit on whole pixels of their pyramid level, which hides offsets below a pixel).
"""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np

from .calibration import StereoCalibration, stereo_rectify
from .errors import RigError


class Rectifier:
    """Rectify the image pairs of one calibrated rig.

    Parameters
    ----------
    calib : StereoCalibration
        The rig; images must have its ``image_size``. The rectified images have the same size.
    alpha : float, keyword-only
        OpenCV's free scaling: 0 (default) zooms so that every output pixel comes from inside both
        source images; 1 keeps every source pixel (black borders appear); -1 lets OpenCV choose.

    Members
    -------
    size : (int, int)
        (width, height) of the input and of the output images.
    focal_px, baseline_m : float
        Focal length of the rectified images in pixels and distance between the cameras in metres.
    P1, P2 : (3, 4) float64
        Projection matrices of the rectified left and right camera.
    Q : (4, 4) float64
        Disparity-to-depth matrix (``cv2.reprojectImageTo3D``).
    R1, R2 : (3, 3) float64
        Rectifying rotations of the two cameras.

    Raises
    ------
    RigError
        For an alpha out of range, a vertical rig (the matcher searches along rows), or a rig whose
        right camera is to the left of the left camera (the images or calibration files are swapped).
    """

    def __init__(self, calib: StereoCalibration, *, alpha: float = 0.0):
        if not isinstance(calib, StereoCalibration):
            raise TypeError(f"calib must be a StereoCalibration, not {type(calib).__name__}")
        if not (alpha == -1 or 0 <= alpha <= 1):
            raise RigError(f"{calib.source}: alpha must be -1 or between 0 and 1, not {alpha!r}")
        self.calib = calib
        self.alpha = float(alpha)
        r1, r2, p1, p2, q, _roi1, _roi2 = stereo_rectify(calib, self.alpha)
        if abs(p2[1, 3]) > abs(p2[0, 3]):
            raise RigError(f"{calib.source}: the cameras are one above the other; "
                           "a side-by-side rig is needed")
        if p2[0, 3] >= 0:
            raise RigError(f"{calib.source}: the second camera is left of the first; swap left and right")
        self._matrices = {"R1": r1, "R2": r2, "P1": p1, "P2": p2, "Q": q}
        for matrix in self._matrices.values():
            matrix.flags.writeable = False
        self._maps = [
            cv2.initUndistortRectifyMap(k, d, r, p, calib.image_size, cv2.CV_16SC2)
            for k, d, r, p in ((calib.K1, calib.D1, r1, p1), (calib.K2, calib.D2, r2, p2))
        ]

    @property
    def size(self) -> tuple[int, int]:
        return self.calib.image_size

    @property
    def focal_px(self) -> float:
        return float(self.P1[0, 0])

    @property
    def baseline_m(self) -> float:
        return float(-self.P2[0, 3] / self.P2[0, 0])

    @property
    def P1(self) -> np.ndarray:
        return self._matrices["P1"]

    @property
    def P2(self) -> np.ndarray:
        return self._matrices["P2"]

    @property
    def Q(self) -> np.ndarray:
        return self._matrices["Q"]

    @property
    def R1(self) -> np.ndarray:
        return self._matrices["R1"]

    @property
    def R2(self) -> np.ndarray:
        return self._matrices["R2"]

    @property
    def principal_point(self) -> tuple[float, float]:
        """(cx, cy) of the rectified images, the same in both (``CALIB_ZERO_DISPARITY``)."""
        return float(self.P1[0, 2]), float(self.P1[1, 2])

    def rectified_calibration(self) -> StereoCalibration:
        """The calibration of the rectified images: no distortion, no rotation, T along x only.

        Saved with :func:`rig.save_opencv` beside rectified frames, it tells other tools (and this
        package) that they need no further rectification.
        """
        return StereoCalibration(
            K1=self.P1[:, :3], D1=np.zeros(5), K2=self.P2[:, :3], D2=np.zeros(5), R=np.eye(3),
            T=[self.P2[0, 3] / self.P2[0, 0], 0.0, 0.0], image_size=self.size,
            source=f"{self.calib.source}, rectified",
        )

    def rectify(self, left: np.ndarray, right: np.ndarray, *, left_name: str = "left image",
                right_name: str = "right image") -> tuple[np.ndarray, np.ndarray]:
        """The rectified (left, right) pair, of the same size, channels and dtype as the input.

        The names appear in the error raised for an image whose size is not the calibration's.
        """
        return (self._remap(left, 0, left_name), self._remap(right, 1, right_name))

    def _remap(self, image: np.ndarray, side: int, name: str) -> np.ndarray:
        if not isinstance(image, np.ndarray) or image.ndim not in (2, 3):
            raise RigError(f"{name}: an image array (h, w) or (h, w, channels) is expected")
        h, w = image.shape[:2]
        cw, ch = self.size
        if (w, h) != (cw, ch):
            raise RigError(f"{name}: {w}x{h} pixels, but the calibration {self.calib.source} "
                           f"is for {cw}x{ch}")
        if image.dtype not in (np.uint8, np.uint16, np.int16, np.float32, np.float64):
            raise RigError(f"{name}: pixel type {image.dtype} cannot be remapped")
        map1, map2 = self._maps[side]
        return cv2.remap(image, map1, map2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0)


@dataclasses.dataclass(frozen=True)
class VerticalOffset:
    """Vertical misalignment of features matched between two images of a stereo pair.

    Members
    -------
    median_px : float
        Median of ``|y_left - y_right|`` over the matches (NaN without matches).
    p90_px : float
        Its 90th percentile.
    matches : int
        Number of matches measured.
    """

    median_px: float
    p90_px: float
    matches: int


def match_features(left: np.ndarray, right: np.ndarray, *, features: int = 1000,
                   ratio: float = 0.75) -> tuple[np.ndarray, np.ndarray]:
    """Points (n, 2) in the left and right image of SIFT features matched by Lowe's ratio test.

    Matching is mutual (left-to-right and right-to-left agree) and blind to geometry: no epipolar or
    disparity constraint, so the vertical offsets are measured, not selected.
    """
    sift = cv2.SIFT_create(nfeatures=features)
    kl, dl = sift.detectAndCompute(_grey(left), None)
    kr, dr = sift.detectAndCompute(_grey(right), None)
    if dl is None or dr is None or len(kl) < 2 or len(kr) < 2:
        return np.zeros((0, 2)), np.zeros((0, 2))
    matcher = cv2.BFMatcher(cv2.NORM_L2)
    back = {m.queryIdx: m.trainIdx for m in matcher.match(dr, dl)}
    pairs = [
        (best.queryIdx, best.trainIdx)
        for best, second in (m for m in matcher.knnMatch(dl, dr, k=2) if len(m) == 2)
        if best.distance < ratio * second.distance and back.get(best.trainIdx) == best.queryIdx
    ]
    pl = np.array([kl[i].pt for i, _ in pairs]).reshape(-1, 2)
    pr = np.array([kr[j].pt for _, j in pairs]).reshape(-1, 2)
    return pl, pr


def vertical_offset(pairs, *, features: int = 1000) -> VerticalOffset:
    """Vertical offset of SIFT matches pooled over an iterable of (left, right) image pairs."""
    matched = (match_features(left, right, features=features) for left, right in pairs)
    dy = np.concatenate([np.abs(pl[:, 1] - pr[:, 1]) for pl, pr in matched] or [np.zeros(0)])
    if dy.size == 0:
        return VerticalOffset(float("nan"), float("nan"), 0)
    return VerticalOffset(float(np.median(dy)), float(np.percentile(dy, 90)), int(dy.size))


def _grey(image: np.ndarray) -> np.ndarray:
    if image.ndim == 3:
        image = cv2.cvtColor(image, cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    if image.dtype != np.uint8:
        image = cv2.normalize(image, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)
    return image
