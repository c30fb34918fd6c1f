"""Helpers every command shares: the line selection, the mode, the seed, the input pair, the staged
output folder, the progress bar, and the parser of the design commands."""

from __future__ import annotations

import os
import re
import shutil
import sys
import tempfile
from contextlib import contextmanager

from tqdm import tqdm

from accuracy.io import demo_pair, fit_pair, load_image, load_truth
from golden.config import Config, preset

from .errors import UserError

__all__ = ["parse_lines", "parse_mode", "check_seed", "output_folder", "tidy_path", "load_inputs",
           "ProgressBar", "progress_bar", "stderr_progress", "add_design_command"]


def parse_lines(text: str | None, height: int) -> range:
    """``START:STOP:STEP`` (Python slice rules, each part optional) -> the selected line indices."""
    if text is None:
        return range(height)
    if not text.strip():
        raise UserError(f"--lines {text!r}: empty (give START:STOP:STEP, or no --lines for every line)")
    parts = text.split(":")
    if len(parts) > 3:
        raise UserError(f"--lines {text!r}: expected START:STOP:STEP")
    try:
        nums = [int(p) if p.strip() else None for p in parts]
    except ValueError:
        raise UserError(f"--lines {text!r}: START, STOP and STEP must be integers") from None
    start, stop, stp = (nums + [None, None, None])[:3]
    if len(parts) == 1:
        stop = start + 1 if start is not None else None
    start = 0 if start is None else start
    stop = height if stop is None else stop
    stp = 1 if stp is None else stp
    if stp < 1:
        raise UserError(f"--lines {text!r}: STEP must be at least 1")
    if not (0 <= start < height) or not (start < stop <= height):
        raise UserError(f"--lines {text!r}: need 0 <= START < STOP <= {height} (the image height)")
    return range(start, stop, stp)


def parse_mode(mode: str, **overrides) -> Config:
    """The configuration of a ``--mode``; an unknown mode raises :class:`golden.config.ConfigError`,
    which the command line reports as a user mistake."""
    return preset(mode, **overrides)


def check_seed(seed) -> int:
    """A ``--seed`` as an int, refused unless it is 0 .. 2**32 - 1."""
    if not 0 <= int(seed) < 2**32:
        raise UserError(f"--seed {seed}: must be 0 .. 2**32 - 1")
    return int(seed)


@contextmanager
def output_folder(path: str):
    """Yield a staging folder; on success move its files into ``path``, on failure leave nothing.

    The folder is created (with its parents) if needed; if it cannot be written, UserError. On
    success the staged tree is merged into ``path``: a file the command wrote replaces the file of
    that name, and files already in ``path`` (or in its sub-folders, e.g. ``OUT/frames/``) that the
    command did not write are kept. On failure, interruption or SIGTERM (see :mod:`cli.signals`)
    the staging folder and any folder this call created are removed.
    """
    created = []
    probe = os.path.abspath(path)
    while not os.path.exists(probe):
        created.append(probe)
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe):
        raise UserError(f"output folder {path}: {probe} is not a folder")
    try:
        os.makedirs(path, exist_ok=True)
        stage = tempfile.mkdtemp(prefix=".seeing-eye-", dir=path)
    except OSError as exc:
        for c in created:
            shutil.rmtree(c, ignore_errors=True)
        raise UserError(f"output folder {path}: cannot write ({exc.strerror or exc})") from None
    ok = False
    try:
        yield stage
        ok = True
    finally:
        if ok:
            _merge(stage, path)
        shutil.rmtree(stage, ignore_errors=True)
        if not ok:
            for c in created:
                shutil.rmtree(c, ignore_errors=True)


def _merge(src: str, dst: str) -> None:
    """Move the tree ``src`` into the folder ``dst``: files replace files of the same name, folders
    merge into existing folders; nothing else in ``dst`` is touched."""
    for name in sorted(os.listdir(src)):
        s, d = os.path.join(src, name), os.path.join(dst, name)
        if os.path.isdir(s) and not os.path.islink(s):
            if os.path.isdir(d) and not os.path.islink(d):
                _merge(s, d)
                continue
            if os.path.lexists(d):
                os.remove(d)  # a file where the command writes a folder
        elif os.path.isdir(d) and not os.path.islink(d):
            shutil.rmtree(d)  # a folder where the command writes a file
        os.replace(s, d)


def tidy_path(path: str) -> str:
    """``path`` without doubled or trailing slashes (``out//x/`` -> ``out/x``), so summary lines that
    append ``/name`` show one slash. ``..`` and symbolic links are left alone (unlike ``normpath``)."""
    tidy = re.sub(r"/{2,}", "/", path)
    return tidy.rstrip("/") or tidy[:1]


def load_inputs(left: str | None, right: str | None, gt: str | None, cfg: Config):
    """(left, right, truth, info) at the configured size; the demo pair when left is None."""
    if left is None and right is None:
        if gt is not None:
            raise UserError("--gt needs LEFT and RIGHT (the demo pair has its own ground truth)")
        l_img, r_img, truth, note = demo_pair(cfg)
        info = {"input": "demo: Middlebury 2014 motorcycle (scikit-image stereo_motorcycle)"}
    elif left is None or right is None:
        raise UserError("give both LEFT and RIGHT images, or neither for the demo pair")
    else:
        l_img = load_image(left, "left image")
        r_img = load_image(right, "right image")
        truth = load_truth(gt) if gt else None
        l_img, r_img, truth, note = fit_pair(l_img, r_img, truth, cfg,
                                             (f"left image {left}", f"right image {right}",
                                              f"ground truth {gt}"))
        info = {"input": {"left": left, "right": right, "gt": gt}}
    if note:
        info["resized"] = note
    return l_img, r_img, truth, info


class ProgressBar:
    """A tqdm bar on stderr (hidden with ``SEEING_EYE_PROGRESS=0``), the one progress bar of every
    command: ``update(n)`` and ``close()``, or called as a callback ``bar(done, total)``, the form the
    golden model and the co-simulation report progress in (it closes itself when done)."""

    def __init__(self, total: int | None, desc: str, unit: str = "line"):
        self.total = total
        self.done = 0
        self.bar = tqdm(total=total, desc=desc, unit=unit, file=sys.stderr, leave=False,
                        disable=os.environ.get("SEEING_EYE_PROGRESS", "1") == "0")

    def update(self, n: int = 1) -> None:
        self.bar.update(n)
        self.done += n

    def close(self) -> None:
        self.bar.close()

    def __call__(self, done: int, total: int | None = None) -> None:
        self.update(done - self.done)
        if self.total is not None and done >= self.total:
            self.close()


def progress_bar(total: int | None, desc: str, unit: str = "line") -> ProgressBar:
    """A :class:`ProgressBar` of ``total`` steps named ``desc``."""
    return ProgressBar(total, desc, unit)


def stderr_progress(prefix: str):
    """A ``progress(message)`` that prints ``prefix: message`` lines on stderr (the design commands'
    steps, each a minute or so, where a bar would not move)."""
    def progress(message: str) -> None:
        print(f"{prefix}: {message}", file=sys.stderr, flush=True)
    return progress


def add_design_command(sub, name: str, help: str, run, out: str):
    """A subcommand that elaborates the design of one matcher mode into an output folder (``verilog``,
    ``ise``, ``synth``): its parser, with ``--mode`` and ``--out``."""
    s = sub.add_parser(name, help=help)
    s.add_argument("--mode", default="paper", help="matcher mode (seeing-eye match --list-modes)")
    s.add_argument("--out", default=out, help=f"output folder (default {out})")
    s.set_defaults(func=run)
    return s
