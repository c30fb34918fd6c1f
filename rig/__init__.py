"""The stereo rig: calibration files, rectification and frame sequences of a two-camera head.

Pure functions and classes for the commands to call; every user mistake raises :class:`RigError`
(a ``ValueError``) with one line naming the file and the problem.
"""

from .calibration import (
    StereoCalibration,
    load_calibration,
    read_opencv,
    read_sensor_pair,
    save_opencv,
    save_sensor_pair,
    stereo_rectify,
)
from .errors import RigError
from .rectify import Rectifier, VerticalOffset, match_features, vertical_offset
from .sequence import (
    StereoFrame,
    StereoSequence,
    load_image,
    load_sequence,
    read_asl,
    read_folders,
    write_rectified,
)

__all__ = [
    "RigError",
    "Rectifier",
    "StereoCalibration",
    "StereoFrame",
    "StereoSequence",
    "VerticalOffset",
    "load_calibration",
    "load_image",
    "load_sequence",
    "match_features",
    "read_asl",
    "read_folders",
    "read_opencv",
    "read_sensor_pair",
    "save_opencv",
    "save_sensor_pair",
    "stereo_rectify",
    "vertical_offset",
    "write_rectified",
]
