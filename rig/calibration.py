"""Stereo calibration of a two-camera rig, read from the two common file forms, and written back.

A :class:`StereoCalibration` holds what ``cv2.stereoCalibrate`` returns: each camera's matrix and
distortion coefficients, the pose of the second (right) camera relative to the first (left), and the
image size they were calibrated at. Two file forms are read (the keys are in ``docs/cameras.md``):

- an OpenCV stereo calibration, YAML, XML or JSON as ``cv2.FileStorage`` writes it
  (:func:`read_opencv`, written by :func:`save_opencv`);
- a pair of EuRoC/Kalibr ``sensor.yaml`` files, one per camera, each with the camera's pose in the
  body frame (:func:`read_sensor_pair`).

:func:`load_calibration` picks the reader from what it is given. Every file is parsed by
``cv2.FileStorage`` from memory, so the ``%YAML:1.0`` header of the EuRoC files is no obstacle and no
YAML library is needed. Every user mistake raises :class:`rig.RigError` with one line naming the file.
"""

from __future__ import annotations

import dataclasses
import os
import re
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from .errors import RigError

# Accepted keys of an OpenCV stereo calibration file, the preferred (written) name first.
OPENCV_KEYS: dict[str, tuple[str, ...]] = {
    "K1": ("K1", "M1", "cameraMatrix1", "camera_matrix1", "CM1"),
    "D1": ("D1", "distCoeffs1", "dist_coeffs1", "distortion1"),
    "K2": ("K2", "M2", "cameraMatrix2", "camera_matrix2", "CM2"),
    "D2": ("D2", "distCoeffs2", "dist_coeffs2", "distortion2"),
    "R": ("R", "rotation"),
    "T": ("T", "translation"),
}
# The image size: one key holding [width, height], or a pair of keys.
SIZE_KEYS: tuple[str, ...] = ("image_size", "imageSize")
SIZE_PAIRS: tuple[tuple[str, str], ...] = (
    ("width", "height"), ("image_width", "image_height"), ("imageWidth", "imageHeight"),
)
# T is in metres unless the file says otherwise with this key.
UNIT_KEY = "T_unit"
UNITS: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}
# A baseline above this many metres is taken for a file whose T is in another unit.
MAX_BASELINE_M = 5.0

# Keys of a EuRoC/Kalibr sensor.yaml.
SENSOR_DISTORTIONS = ("radial-tangential", "radtan")
SENSOR_COEFF_KEYS = ("distortion_coefficients", "distortion_coeffs")

# Lengths of a distortion vector that OpenCV accepts (k1 k2 p1 p2 [k3 [k4 k5 k6 [s1..s4 [tx ty]]]]).
DIST_LENGTHS = (4, 5, 8, 12, 14)


@dataclasses.dataclass(frozen=True, eq=False)
class StereoCalibration:
    """Intrinsics and extrinsics of a stereo rig, in OpenCV's convention.

    Members
    -------
    K1, K2 : (3, 3) float64
        Camera matrices of the left and right camera.
    D1, D2 : (n,) float64
        Distortion coefficients (k1, k2, p1, p2[, k3, ...]), n in 4, 5, 8, 12, 14.
    R, T : (3, 3) and (3,) float64
        Pose of the right camera relative to the left: a point X1 in left-camera coordinates is
        ``R @ X1 + T`` in right-camera coordinates. T is in metres.
    image_size : (int, int)
        (width, height) of the images the calibration is for.
    source : str
        Where it was read from; every error message starts with it.

    Arrays are converted to float64 and made read-only; a shape or value that OpenCV could not use
    raises :class:`RigError`. A rotation given as a 3-vector is taken as a Rodrigues vector.
    """

    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray
    T: np.ndarray
    image_size: tuple[int, int]
    source: str = "calibration"

    def __post_init__(self):
        src = self.source
        put = object.__setattr__
        for name in ("K1", "K2"):
            put(self, name, _camera_matrix(getattr(self, name), src, name))
        for name in ("D1", "D2"):
            put(self, name, _distortion(getattr(self, name), src, name))
        put(self, "R", _rotation(self.R, src))
        t = _array(self.T, src, "T").reshape(-1)
        if t.shape != (3,):
            raise RigError(f"{src}: T must hold 3 numbers, got {t.size}")
        if not np.linalg.norm(t) > 0:
            raise RigError(f"{src}: T is zero: the two cameras are at the same place")
        t.flags.writeable = False
        put(self, "T", t)
        put(self, "image_size", _size(self.image_size, src, "image size"))

    @property
    def width(self) -> int:
        return self.image_size[0]

    @property
    def height(self) -> int:
        return self.image_size[1]

    @property
    def baseline_m(self) -> float:
        """Distance between the two optical centres in metres (rectification does not change it)."""
        return float(np.linalg.norm(self.T))

    @property
    def focal_px(self) -> float:
        """Focal length in pixels of the rectified images at the default ``alpha=0`` of the Rectifier."""
        return float(stereo_rectify(self, 0.0)[2][0, 0])


def stereo_rectify(calib: StereoCalibration, alpha: float):
    """``cv2.stereoRectify`` of a calibration with zero disparity at infinity.

    Returns (R1, R2, P1, P2, Q, roi1, roi2) as OpenCV does, at the calibration's own image size.
    """
    return cv2.stereoRectify(
        calib.K1, calib.D1, calib.K2, calib.D2, calib.image_size, calib.R, calib.T.reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY, alpha=float(alpha),
    )


# ----------------------------------------------------------------------------------------------- readers

def load_calibration(source: str | os.PathLike | Sequence[str | os.PathLike]) -> StereoCalibration:
    """Read a stereo calibration, choosing the reader from what is given.

    - one file: an OpenCV stereo calibration (:func:`read_opencv`);
    - one folder holding ``cam0/sensor.yaml`` and ``cam1/sensor.yaml`` (a EuRoC ``mav0`` folder), or
      a folder holding ``mav0/``: the EuRoC/Kalibr pair (:func:`read_sensor_pair`);
    - two paths: the left and right camera's ``sensor.yaml`` (or the folders holding them).
    """
    if isinstance(source, (str, os.PathLike)):
        paths = [Path(source)]
    else:
        paths = [Path(p) for p in source]
    if len(paths) == 1:
        path = paths[0]
        if path.is_dir():
            for base in (path, path / "mav0"):
                cam0, cam1 = base / "cam0" / "sensor.yaml", base / "cam1" / "sensor.yaml"
                if cam0.is_file() and cam1.is_file():
                    return read_sensor_pair(cam0, cam1)
            raise RigError(f"{path}: folder without cam0/sensor.yaml and cam1/sensor.yaml "
                           "(nor mav0/cam0/...)")
        return read_opencv(path)
    if len(paths) == 2:
        left, right = (p / "sensor.yaml" if p.is_dir() else p for p in paths)
        return read_sensor_pair(left, right)
    raise RigError(f"calibration: give one file or folder, or two sensor.yaml files, not {len(paths)} paths")


def read_opencv(path: str | os.PathLike) -> StereoCalibration:
    """Read an OpenCV stereo calibration file (YAML, XML or JSON of ``cv2.FileStorage``).

    Keys (the first name of each is what :func:`save_opencv` writes): K1 (or M1, cameraMatrix1,
    camera_matrix1, CM1), D1 (distCoeffs1, dist_coeffs1, distortion1), the same for K2/D2, R (rotation;
    3x3 or a Rodrigues 3-vector), T (translation), and the image size as ``image_size``/``imageSize``
    ``[width, height]`` or ``width`` + ``height`` (``image_width`` + ``image_height``, ``imageWidth`` +
    ``imageHeight``). T is in metres, or in the unit of an optional ``T_unit: mm`` (m, cm, mm). Other
    keys (R1, R2, P1, P2, Q, errors...) are ignored: rectification is recomputed from the above.
    """
    path = Path(path)
    fs = _read_storage(path)
    keys = set(fs.root().keys())
    if "intrinsics" in keys and "T_BS" in keys:
        raise RigError(f"{path}: one camera's sensor.yaml; give both cameras' (cam0 and cam1) "
                       "or their mav0 folder")
    values = {name: _array(_find(fs, path, names), path, names[0]) for name, names in OPENCV_KEYS.items()}
    unit = "m"
    unit_node = fs.getNode(UNIT_KEY)
    if not unit_node.isNone():
        unit = unit_node.string() if unit_node.isString() else "?"
        if unit not in UNITS:
            raise RigError(f"{path}: {UNIT_KEY} must be one of {', '.join(UNITS)}, not {unit!r}")
    values["T"] = values["T"] * UNITS[unit]
    baseline = float(np.linalg.norm(values["T"]))
    if baseline > MAX_BASELINE_M:
        raise RigError(f"{path}: T gives a {baseline:g} m baseline; "
                       f"if T is in millimetres, add '{UNIT_KEY}: mm'")
    return StereoCalibration(**values, image_size=_read_size(fs, path), source=str(path))


def read_sensor_pair(cam0: str | os.PathLike, cam1: str | os.PathLike) -> StereoCalibration:
    """Read the left (cam0) and right (cam1) camera of a EuRoC/Kalibr rig from their ``sensor.yaml``.

    Each file holds ``intrinsics: [fu, fv, cu, cv]``, ``distortion_model: radial-tangential`` (or
    ``radtan``), ``distortion_coefficients: [k1, k2, p1, p2]``, ``resolution: [w, h]``, an optional
    ``camera_model: pinhole`` and ``T_BS``, the 4x4 body-from-sensor pose (a ``rows``/``cols``/``data``
    map, or a list of 16 numbers). The stereo extrinsics map cam0 coordinates to cam1's:
    ``inv(T_BS1) @ T_BS0``. The body frame's unit (metres in EuRoC) is the unit of the baseline.
    """
    cam0, cam1 = Path(cam0), Path(cam1)
    k1, d1, size1, pose1 = _read_sensor(cam0)
    k2, d2, size2, pose2 = _read_sensor(cam1)
    if size1 != size2:
        raise RigError(f"{cam0} and {cam1}: resolutions differ "
                       f"({size1[0]}x{size1[1]} and {size2[0]}x{size2[1]})")
    t_10 = np.linalg.inv(pose2) @ pose1
    return StereoCalibration(K1=k1, D1=d1, K2=k2, D2=d2, R=t_10[:3, :3], T=t_10[:3, 3], image_size=size1,
                             source=f"{cam0} + {cam1}")


def save_opencv(calib: StereoCalibration, path: str | os.PathLike) -> Path:
    """Write a calibration as an OpenCV stereo calibration file that :func:`read_opencv` reads back.

    The format follows the suffix: ``.yaml``/``.yml``, ``.xml`` or ``.json``. T is written in metres.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".yaml", ".yml", ".xml", ".json"):
        raise RigError(f"{path}: calibration files end in .yaml, .yml, .xml or .json")
    fs = cv2.FileStorage(suffix, cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY)
    if suffix != ".json":
        fs.writeComment(f"stereo calibration from {calib.source}")
    fs.startWriteStruct("image_size", cv2.FileNode_SEQ | cv2.FileNode_FLOW)
    for value in calib.image_size:
        fs.write("", int(value))
    fs.endWriteStruct()
    fs.write("K1", calib.K1)
    fs.write("D1", calib.D1.reshape(1, -1))
    fs.write("K2", calib.K2)
    fs.write("D2", calib.D2.reshape(1, -1))
    fs.write("R", calib.R)
    fs.write("T", calib.T.reshape(3, 1))
    fs.write(UNIT_KEY, "m")
    text = fs.releaseAndGetString()
    try:
        path.write_text(text)
    except OSError as exc:
        raise RigError(f"{path}: cannot write ({exc.strerror})") from None
    return path


def save_sensor_pair(calib: StereoCalibration, cam0: str | os.PathLike, cam1: str | os.PathLike) -> None:
    """Write a calibration as two EuRoC ``sensor.yaml`` files that :func:`read_sensor_pair` reads back.

    cam0 is the body frame (identity ``T_BS``); cam1's ``T_BS`` is the inverse of the stereo pose. The
    format holds no skew and four distortion coefficients: a calibration with either is refused.
    """
    poses = (np.eye(4), np.linalg.inv(np.block([[calib.R, calib.T.reshape(3, 1)], [np.zeros((1, 3)), 1]])))
    texts = []
    for k, d, pose, name in ((calib.K1, calib.D1, poses[0], "cam0"), (calib.K2, calib.D2, poses[1], "cam1")):
        if k[0, 1] != 0:
            raise RigError(f"{calib.source}: a sensor.yaml has no skew, and {name}'s matrix has one")
        if np.any(d[4:] != 0):
            raise RigError(f"{calib.source}: a sensor.yaml holds k1 k2 p1 p2 only, and {name} has more")
        numbers = ", ".join(repr(float(v)) for v in pose.reshape(-1))
        texts.append("\n".join([
            "%YAML:1.0",
            f"# {name} of the stereo calibration {calib.source}",
            "sensor_type: camera",
            "T_BS:",
            "  cols: 4",
            "  rows: 4",
            f"  data: [{numbers}]",
            f"resolution: [{calib.width}, {calib.height}]",
            "camera_model: pinhole",
            f"intrinsics: [{', '.join(repr(float(v)) for v in (k[0, 0], k[1, 1], k[0, 2], k[1, 2]))}]",
            "distortion_model: radial-tangential",
            f"distortion_coefficients: [{', '.join(repr(float(v)) for v in d[:4])}]",
            "",
        ]))
    for path, text in zip((Path(cam0), Path(cam1)), texts):
        try:
            path.write_text(text)
        except OSError as exc:
            raise RigError(f"{path}: cannot write ({exc.strerror})") from None


# ----------------------------------------------------------------------------------------------- helpers

def _read_storage(path: Path) -> cv2.FileStorage:
    """A cv2.FileStorage file parsed from memory, so that errors can be worded here.

    The storage is returned, not its root node: a node outlives its storage only as a dangling pointer.
    """
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise RigError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise RigError(f"{path}: a folder, not a calibration file") from None
    except OSError as exc:
        raise RigError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise RigError(f"{path}: not a text file (an OpenCV YAML/XML calibration is expected)") from None
    if not text.strip():
        raise RigError(f"{path}: empty file")
    try:
        fs = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except (cv2.error, SystemError) as exc:
        raise RigError(f"{path}: not an OpenCV YAML/XML file ({_cv_reason(exc)})") from None
    if not fs.isOpened() or not fs.root().isMap():
        raise RigError(f"{path}: not an OpenCV YAML/XML file (no top-level map of keys)")
    return fs


def _cv_reason(exc: BaseException) -> str:
    """The parser's own words from an OpenCV persistence error, on one line."""
    text = str(exc.__cause__ or exc)
    if "convertToCollection" in text:
        return "a list and a map of keys mixed at one level"
    found = re.search(r"\((\d+)\): ([^']*)'", text)
    if found:
        return f"line {found.group(1)}: {found.group(2).strip()}"
    found = re.search(r"error: \([-\d]+:[^)]*\) (.*)", text)
    return " ".join((found.group(1) if found else text).split())


def _find(parent: cv2.FileStorage | cv2.FileNode, path: Path, names: Sequence[str]) -> cv2.FileNode:
    for name in names:
        node = parent.getNode(name)
        if not node.isNone():
            return node
    others = f" (or {', '.join(names[1:])})" if len(names) > 1 else ""
    raise RigError(f"{path}: missing key {names[0]}{others}")


def _node_array(node: cv2.FileNode, where: str) -> np.ndarray:
    """Numbers of a node: a scalar, a list (flat or of rows), or a matrix map (rows/cols/data, sizes/data)."""
    if node.isInt() or node.isReal():
        return np.array([node.real()])
    if node.isSeq():
        items = [node.at(i) for i in range(node.size())]
        if all(item.isInt() or item.isReal() for item in items):
            return np.array([item.real() for item in items], dtype=np.float64)
        if items and all(item.isSeq() for item in items):
            rows = [_node_array(item, where) for item in items]
            if len({row.shape for row in rows}) != 1:
                raise RigError(f"{where}: rows of different lengths")
            return np.stack(rows)
        raise RigError(f"{where}: a list of numbers is expected")
    if node.isMap():
        keys = set(node.keys())
        if {"rows", "cols", "data"} <= keys:
            rows, cols = node.getNode("rows"), node.getNode("cols")
            if not (rows.isInt() and cols.isInt()):
                raise RigError(f"{where}: rows and cols must be integers")
            data = _node_array(node.getNode("data"), where).reshape(-1)
            shape = (int(rows.real()), int(cols.real()))
            if data.size != shape[0] * shape[1]:
                raise RigError(f"{where}: {data.size} numbers in data for {shape[0]}x{shape[1]}")
            return data.reshape(shape)
        if {"sizes", "data"} <= keys:  # an opencv-nd-matrix, as a 1-D numpy array is written
            shape = tuple(int(v) for v in _node_array(node.getNode("sizes"), where))
            data = _node_array(node.getNode("data"), where).reshape(-1)
            if data.size != int(np.prod(shape)):
                raise RigError(f"{where}: {data.size} numbers in data for sizes {list(shape)}")
            return data.reshape(shape)
        raise RigError(f"{where}: a matrix is expected, not a map of {', '.join(sorted(keys))}")
    kind = "text" if node.isString() else "nothing"
    raise RigError(f"{where}: numbers are expected, got {kind}")


def _array(value, source, name: str) -> np.ndarray:
    """A float64 copy of a node's numbers or of an array-like, with errors naming source and key."""
    if isinstance(value, cv2.FileNode):
        array = _node_array(value, f"{source}: {name}").astype(np.float64)
    else:
        try:
            array = np.array(value, dtype=np.float64)
        except (TypeError, ValueError):
            raise RigError(f"{source}: {name} must be numbers") from None
    if not np.all(np.isfinite(array)):
        raise RigError(f"{source}: {name} holds a non-finite number")
    return array


def _camera_matrix(value, source, name: str) -> np.ndarray:
    k = _array(value, source, name)
    if k.shape != (3, 3):
        raise RigError(f"{source}: {name} must be a 3x3 matrix, got shape {k.shape}")
    if not (k[0, 0] > 0 and k[1, 1] > 0 and np.allclose(k[2], [0, 0, 1])):
        raise RigError(f"{source}: {name} is not a camera matrix [[fx 0 cx] [0 fy cy] [0 0 1]] "
                       "with fx, fy > 0")
    k.flags.writeable = False
    return k


def _distortion(value, source, name: str) -> np.ndarray:
    d = _array(value, source, name).reshape(-1)
    if d.size not in DIST_LENGTHS:
        raise RigError(f"{source}: {name} must hold 4, 5, 8, 12 or 14 coefficients, got {d.size}")
    d.flags.writeable = False
    return d


def _rotation(value, source) -> np.ndarray:
    r = _array(value, source, "R")
    if r.size == 3:
        r = cv2.Rodrigues(r.reshape(3, 1))[0]
    if r.shape != (3, 3):
        raise RigError(f"{source}: R must be a 3x3 matrix or a 3-vector, got shape {r.shape}")
    if not (np.allclose(r @ r.T, np.eye(3), atol=1e-4) and np.linalg.det(r) > 0):
        raise RigError(f"{source}: R is not a rotation matrix")
    r.flags.writeable = False
    return r


def _size(value, source, name: str) -> tuple[int, int]:
    size = _array(value, source, name).reshape(-1)
    if size.size != 2 or not np.all(size == np.round(size)) or not np.all(size > 0):
        raise RigError(f"{source}: {name} must be two positive integers (width, height), got {size.tolist()}")
    return int(size[0]), int(size[1])


def _read_size(fs: cv2.FileStorage, path: Path) -> tuple[int, int]:
    for key in SIZE_KEYS:
        node = fs.getNode(key)
        if not node.isNone():
            return _size(node, path, key)
    for wkey, hkey in SIZE_PAIRS:
        w, h = fs.getNode(wkey), fs.getNode(hkey)
        if not (w.isNone() or h.isNone()):
            both = np.concatenate([_array(w, path, wkey), _array(h, path, hkey)])
            return _size(both, path, f"{wkey}/{hkey}")
    pairs = ", ".join(f"{w} + {h}" for w, h in SIZE_PAIRS)
    raise RigError(f"{path}: missing key image_size (or imageSize, {pairs})")


def _read_sensor(path: Path) -> tuple[np.ndarray, np.ndarray, tuple[int, int], np.ndarray]:
    """(K, D, (w, h), T_BS) of one EuRoC/Kalibr sensor.yaml."""
    fs = _read_storage(path)
    model = fs.getNode("camera_model")
    if not model.isNone() and model.string() != "pinhole":
        raise RigError(f"{path}: camera_model {model.string()!r} is not supported (pinhole)")
    intrinsics = _array(_find(fs, path, ("intrinsics",)), path, "intrinsics").reshape(-1)
    if intrinsics.size != 4:
        raise RigError(f"{path}: intrinsics must be [fu, fv, cu, cv], got {intrinsics.size} numbers")
    fu, fv, cu, cv = intrinsics
    k = np.array([[fu, 0, cu], [0, fv, cv], [0, 0, 1]])
    model = _find(fs, path, ("distortion_model",))
    name = model.string() if model.isString() else "?"
    if name not in SENSOR_DISTORTIONS:
        raise RigError(f"{path}: distortion_model {name!r} is not supported (radial-tangential or radtan)")
    d = _array(_find(fs, path, SENSOR_COEFF_KEYS), path, SENSOR_COEFF_KEYS[0]).reshape(-1)
    if d.size != 4:
        raise RigError(f"{path}: distortion_coefficients must be [k1, k2, p1, p2], got {d.size} numbers")
    size = _size(_find(fs, path, ("resolution",)), path, "resolution")
    pose = _array(_find(fs, path, ("T_BS",)), path, "T_BS")
    if pose.size == 16:
        pose = pose.reshape(4, 4)
    if pose.shape != (4, 4) or not np.allclose(pose[3], [0, 0, 0, 1]):
        raise RigError(f"{path}: T_BS must be a 4x4 pose with last row [0, 0, 0, 1], got shape {pose.shape}")
    return k, d, size, pose
