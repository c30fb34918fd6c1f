"""Native libraries' own stderr: FFmpeg (inside OpenCV's video reader) prints its complaints, e.g.
``[mov,mp4,...] moov atom not found``, straight to file descriptor 2. :func:`native_stderr_captured`
holds that descriptor while a native call runs and hands the lines back, so a refused video gives
only the command's one-line error."""

from __future__ import annotations

import os
import sys
import tempfile
from contextlib import contextmanager

__all__ = ["native_stderr_captured"]


@contextmanager
def native_stderr_captured():
    """While inside, what native code writes to file descriptor 2 goes to a temporary file; yields a
    list that holds those lines (decoded) after the block. Python's own ``sys.stderr`` is flushed
    first; keep the block to the native call (a progress bar drawn inside would vanish too)."""
    lines: list = []
    try:
        sys.stderr.flush()
    except (OSError, ValueError):
        pass
    saved = os.dup(2)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        try:
            yield lines
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            tmp.seek(0)
            lines.extend(tmp.read().decode(errors="replace").splitlines())
