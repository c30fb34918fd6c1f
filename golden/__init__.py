"""Golden model of the spline-GA stereo matcher: the executable specification the RTL meets bit for bit.

Pure Python and numpy on integers; no simulator imports. See :mod:`golden.config` for the parameters,
:func:`golden.ga.match_lines` for one or more scan lines and :func:`golden.frame.match_frame` for a
whole stereo pair.
"""

from .config import MODES, Config, ConfigError, preset

__all__ = ["Config", "ConfigError", "MODES", "preset"]
