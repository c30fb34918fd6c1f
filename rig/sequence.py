"""Sequences of stereo frames: the ASL/EuRoC dataset layout, or two plain folders of images.

ASL/EuRoC layout (:func:`read_asl`)::

    <dataset>/mav0/cam0/data.csv     "#timestamp [ns],filename" then one "ts,name.png" a line
    <dataset>/mav0/cam0/data/<name>.png
    <dataset>/mav0/cam1/...          the same for the right camera

cam0 is the left camera, cam1 the right one. Frames are paired by timestamp: a left and a right frame
whose timestamps differ by at most the tolerance make a pair; the others are counted as unmatched.

Two folders (:func:`read_folders`): the images of each folder (png, jpg, pgm, ppm, bmp, tif) are paired
by file name when the folders share names, otherwise by position in name order (digits compared as
numbers), which then needs the same count on both sides.

Every file a pair refers to is checked when the sequence is read, so a missing image is reported
before any work starts; images are decoded only by :meth:`StereoFrame.load`.

:func:`write_rectified` writes a rectified copy of a sequence, in the same layout, with its calibration.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import tempfile
from pathlib import Path

import cv2
import numpy as np

from .calibration import save_opencv, save_sensor_pair
from .errors import RigError
from .rectify import Rectifier

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".pgm", ".ppm", ".bmp", ".tif", ".tiff")
# Default tolerance of the timestamp pairing: 1 ms, a fiftieth of a frame at 20 Hz (EuRoC's rate);
# hardware-synchronised cameras have identical timestamps.
TOLERANCE_NS = 1_000_000
# What write_rectified puts in its output folder.
OUTPUT_ENTRIES = ("mav0", "left", "right", "calibration.yaml")


@dataclasses.dataclass(frozen=True)
class StereoFrame:
    """One stereo pair of a sequence: where its two images are, and when it was taken.

    Members
    -------
    index : int
        Position in the sequence.
    left, right : Path
        The two image files.
    timestamp_ns : int or None
        The left frame's timestamp (ASL layout), None for plain folders.
    name : str
        A name for outputs: the timestamp, or the left file's stem.
    """

    index: int
    left: Path
    right: Path
    timestamp_ns: int | None = None
    name: str = ""

    def load(self, *, grey: bool = True) -> tuple[np.ndarray, np.ndarray]:
        """The (left, right) images, grey uint8 (h, w) by default, else as stored (BGR for colour)."""
        return load_image(self.left, grey=grey), load_image(self.right, grey=grey)


@dataclasses.dataclass(frozen=True)
class StereoSequence:
    """Stereo frames in time order, with what could not be paired.

    Members
    -------
    frames : tuple of StereoFrame
    unmatched_left, unmatched_right : int
        Frames of one side without a partner on the other.
    source : str
        The folder(s) it was read from.
    """

    frames: tuple[StereoFrame, ...]
    unmatched_left: int = 0
    unmatched_right: int = 0
    source: str = ""

    def __len__(self) -> int:
        return len(self.frames)

    def __iter__(self):
        return iter(self.frames)

    def __getitem__(self, index: int) -> StereoFrame:
        return self.frames[index]

    @property
    def unmatched(self) -> int:
        return self.unmatched_left + self.unmatched_right

    def summary(self) -> str:
        """One line: how many pairs, and how many frames were left without a partner."""
        text = f"{self.source}: {len(self)} stereo pairs"
        if self.unmatched:
            text += f", {self.unmatched_left} left and {self.unmatched_right} right frames unmatched"
        return text


def load_image(path: str | os.PathLike, *, grey: bool = True) -> np.ndarray:
    """One image file as a numpy array (grey uint8 by default), or a RigError naming the file."""
    path = Path(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise RigError(f"{path}: no such image") from None
    except OSError as exc:
        raise RigError(f"{path}: cannot read ({exc.strerror})") from None
    image = cv2.imdecode(data, cv2.IMREAD_GRAYSCALE if grey else cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise RigError(f"{path}: not an image OpenCV can decode")
    return image


def read_asl(path: str | os.PathLike, *, tolerance_ns: int = TOLERANCE_NS) -> StereoSequence:
    """The stereo frames of an ASL/EuRoC dataset: its root folder (holding ``mav0``) or ``mav0`` itself."""
    path = Path(path)
    if not path.is_dir():
        raise RigError(f"{path}: no such folder")
    mav0 = path / "mav0" if (path / "mav0").is_dir() else path
    if not (mav0 / "cam0").is_dir() or not (mav0 / "cam1").is_dir():
        raise RigError(f"{path}: not an ASL/EuRoC dataset (no mav0/cam0 and mav0/cam1 folders)")
    if tolerance_ns < 0:
        raise RigError(f"{path}: the timestamp tolerance must be >= 0 ns, not {tolerance_ns}")
    left = _read_csv(mav0 / "cam0")
    right = _read_csv(mav0 / "cam1")
    pairs, unmatched_left, unmatched_right = _pair_by_time(left, right, tolerance_ns)
    frames = tuple(StereoFrame(i, lpath, rpath, ts, str(ts)) for i, (ts, lpath, rpath) in enumerate(pairs))
    if not frames:
        raise RigError(f"{path}: no cam0 and cam1 frames within {tolerance_ns} ns of each other")
    _check_exist(frames)
    return StereoSequence(frames, unmatched_left, unmatched_right, str(path))


def read_folders(left: str | os.PathLike, right: str | os.PathLike) -> StereoSequence:
    """The stereo frames of a folder of left images and a folder of right images."""
    left, right = Path(left), Path(right)
    lfiles, rfiles = _images(left), _images(right)
    lnames, rnames = {p.name: p for p in lfiles}, {p.name: p for p in rfiles}
    shared = sorted(lnames.keys() & rnames.keys(), key=_natural)
    source = f"{left} + {right}"
    if shared:
        frames = tuple(StereoFrame(i, lnames[n], rnames[n], None, Path(n).stem) for i, n in enumerate(shared))
        return StereoSequence(frames, len(lfiles) - len(shared), len(rfiles) - len(shared), source)
    if len(lfiles) != len(rfiles):
        raise RigError(f"{source}: {len(lfiles)} left and {len(rfiles)} right images, and no file name in "
                       "common to pair them by")
    frames = tuple(StereoFrame(i, lp, rp, None, lp.stem) for i, (lp, rp) in enumerate(zip(lfiles, rfiles)))
    return StereoSequence(frames, 0, 0, source)


def load_sequence(source: str | os.PathLike | tuple | list, *,
                  tolerance_ns: int = TOLERANCE_NS) -> StereoSequence:
    """One folder: an ASL/EuRoC dataset (:func:`read_asl`); two folders: left and right images."""
    if isinstance(source, (str, os.PathLike)):
        return read_asl(source, tolerance_ns=tolerance_ns)
    paths = list(source)
    if len(paths) == 1:
        return read_asl(paths[0], tolerance_ns=tolerance_ns)
    if len(paths) == 2:
        return read_folders(*paths)
    raise RigError(f"frames: give an ASL/EuRoC folder or two folders of images, not {len(paths)} paths")


def write_rectified(sequence: StereoSequence, rectifier: Rectifier, out: str | os.PathLike, *,
                    overwrite: bool = False, progress=None) -> Path:
    """Rectify every pair of a sequence into the folder ``out``, for other tools and for this package.

    A sequence with timestamps is written in the ASL/EuRoC layout (``mav0/cam0/data/<ts>.png``,
    ``data.csv`` and a ``sensor.yaml`` of the rectified rig per camera), so :func:`read_asl` and
    :func:`rig.load_calibration` read the result; a sequence of two folders as ``left/`` and
    ``right/``. Both get ``calibration.yaml``, the rectified calibration as an OpenCV file.

    Nothing is left half-written: the frames go into a temporary folder beside ``out``, which takes
    its place once every pair is done. An existing ``out`` must be empty, or, with ``overwrite``, an
    earlier output of this function. ``progress`` is called with the number of pairs done.
    """
    out = Path(out)
    if out.exists():
        if not out.is_dir():
            raise RigError(f"{out}: exists and is not a folder")
        entries = {p.name for p in out.iterdir()}
        if entries and not (overwrite and entries <= set(OUTPUT_ENTRIES)):
            what = "holds files this did not write" if overwrite else "exists and is not empty"
            raise RigError(f"{out}: {what}; choose another output folder")
    asl = all(frame.timestamp_ns is not None for frame in sequence)
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        work = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=out.parent))
    except OSError as exc:
        raise RigError(f"{out}: cannot create ({exc.strerror})") from None
    try:
        calib = rectifier.rectified_calibration()
        if asl:
            folders = [work / "mav0" / cam / "data" for cam in ("cam0", "cam1")]
        else:
            folders = [work / "left", work / "right"]
        for folder in folders:
            folder.mkdir(parents=True)
        for done, frame in enumerate(sequence, start=1):
            images = rectifier.rectify(*frame.load(), left_name=str(frame.left), right_name=str(frame.right))
            for folder, image in zip(folders, images):
                if not cv2.imwrite(str(folder / f"{frame.name}.png"), image):
                    raise RigError(f"{folder / frame.name}.png: cannot write")
            if progress is not None:
                progress(done)
        if asl:
            rows = "".join(f"{frame.timestamp_ns},{frame.name}.png\n" for frame in sequence)
            for folder in folders:
                (folder.parent / "data.csv").write_text("#timestamp [ns],filename\n" + rows)
            save_sensor_pair(calib, folders[0].parent / "sensor.yaml", folders[1].parent / "sensor.yaml")
        save_opencv(calib, work / "calibration.yaml")
        if out.exists():
            shutil.rmtree(out)
        work.rename(out)
    except OSError as exc:
        shutil.rmtree(work, ignore_errors=True)
        raise RigError(f"{out}: cannot write ({exc.strerror})") from None
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise
    return out


def _natural(name: str):
    """Sort key of a file name with its digit runs compared as numbers (frame2 before frame10)."""
    return [(0, int(part), "") if part.isdigit() else (1, 0, part) for part in re.split(r"(\d+)", name)]


def _images(folder: Path) -> list[Path]:
    if not folder.is_dir():
        raise RigError(f"{folder}: no such folder")
    files = sorted((p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES),
                   key=lambda p: _natural(p.name))
    if not files:
        raise RigError(f"{folder}: no images ({', '.join(IMAGE_SUFFIXES)})")
    return files


def _read_csv(cam: Path) -> list[tuple[int, Path]]:
    """(timestamp, image path) of one camera's data.csv, in time order."""
    csv = cam / "data.csv"
    try:
        text = csv.read_text()
    except FileNotFoundError:
        raise RigError(f"{csv}: no such file") from None
    except UnicodeDecodeError:
        raise RigError(f"{csv}: not a text file") from None
    except OSError as exc:
        raise RigError(f"{csv}: cannot read ({exc.strerror})") from None
    rows: list[tuple[int, Path]] = []
    seen: dict[int, int] = {}
    for number, line in enumerate(text.splitlines(), start=1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        fields = [field.strip() for field in line.split(",")]
        if len(fields) != 2 or not fields[0].isdigit() or not fields[1]:
            raise RigError(f"{csv} line {number}: expected 'timestamp [ns],filename', got {line[:60]!r}")
        stamp = int(fields[0])
        if stamp in seen:
            raise RigError(f"{csv} line {number}: timestamp {stamp} already on line {seen[stamp]}")
        seen[stamp] = number
        rows.append((stamp, cam / "data" / fields[1]))
    if not rows:
        raise RigError(f"{csv}: no frames listed")
    return sorted(rows)


def _pair_by_time(left, right, tolerance_ns: int):
    """Greedy pairing of two time-ordered lists: ([(ts, left, right)], unmatched left, unmatched right)."""
    pairs = []
    i = j = 0
    while i < len(left) and j < len(right):
        gap = left[i][0] - right[j][0]
        if abs(gap) <= tolerance_ns:
            pairs.append((left[i][0], left[i][1], right[j][1]))
            i += 1
            j += 1
        elif gap < 0:
            i += 1
        else:
            j += 1
    return pairs, len(left) - len(pairs), len(right) - len(pairs)


def _check_exist(frames) -> None:
    missing = [(path, cam) for frame in frames for path, cam in ((frame.left, "cam0"), (frame.right, "cam1"))
               if not path.is_file()]
    if missing:
        more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
        raise RigError(f"{missing[0][0]}: listed in {missing[0][1]}/data.csv but missing{more}")
