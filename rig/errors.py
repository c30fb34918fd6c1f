"""The one error class of the rig package."""


class RigError(ValueError):
    """A user mistake in a calibration, an image or a frame sequence.

    The message is one line that names the file (or the image) and the problem, ready to follow
    ``seeing-eye <cmd>: error: ``. Nothing from OpenCV or the file system escapes as another exception.
    """
