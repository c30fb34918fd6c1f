"""The one error type of a user mistake, and the one place library errors of user input are named.

Every command raises :class:`UserError` for a mistake in what the user typed or gave (an option out
of range, a missing file, an impossible combination). The libraries keep their own error types
(:class:`golden.config.ConfigError` for a configuration, :class:`accuracy.io.InputError` for an
unreadable image or ground truth, :class:`sim.hdl.SimulatorMissing` for a simulator that is not
installed, :class:`rig.RigError` for a calibration or a camera sequence);
:data:`USER_ERRORS` lists them all, and :func:`cli.main` turns any of them into one line
``seeing-eye <command>: error: ...`` and exit status 2. (A camera the user describes impossibly,
:class:`warner.camera.CameraError`, is reported by ``seeing-eye warn`` as ``camera: ...``.)
"""

from __future__ import annotations

from accuracy.io import InputError
from golden.config import ConfigError
from rig import RigError
from sim.hdl import SimulatorMissing

__all__ = ["UserError", "USER_ERRORS"]


class UserError(Exception):
    """A user mistake on the command line. The message is one line."""


#: Every exception that reports a user mistake (exit status 2, no traceback).
USER_ERRORS = (UserError, ConfigError, InputError, RigError, SimulatorMissing)
