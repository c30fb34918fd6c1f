"""Helpers every command shares: the configuration options, the line selection, the seed, the input
pair (calibrated, resized on request, padded to whole control-point spacings), the staged output
folder, the progress bar, and the parser of the design commands."""

from __future__ import annotations

import os
import re
import shutil
import sys
import tempfile
from contextlib import contextmanager

from tqdm import tqdm

from accuracy.io import check_pair, demo_pair, load_image, load_truth, pad_pair, resize_pair
from golden.config import MODES, Config
from rig import Rectifier, load_calibration
from rtl.limits import check_hardware

from .configuration import Resolved, resolve
from .errors import UserError

__all__ = ["add_config_arguments", "add_image_arguments", "config_from_args", "parse_size", "parse_lines",
           "check_seed", "output_folder", "tidy_path", "Inputs", "load_inputs", "rectifier_from",
           "ProgressBar", "progress_bar", "stderr_progress", "add_design_command", "hardware_config"]


def add_config_arguments(parser) -> None:
    """``--mode``, ``--config FILE.toml`` and repeatable ``--set KEY=VALUE`` (see
    :mod:`cli.configuration`)."""
    parser.add_argument("--mode", default=None,
                        help=f"matcher mode: {', '.join(MODES)} (default the config file's, else paper)")
    parser.add_argument("--config", metavar="FILE.toml", help="configuration file over the mode's preset")
    parser.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                        help="set one configuration key (repeatable; after --config); "
                             "seeing-eye config lists the keys")


def add_image_arguments(parser) -> None:
    """``--resize WxH`` and ``--calib`` of the commands that read camera images."""
    parser.add_argument("--resize", metavar="WxH", help="resize the images to WxH before matching "
                        "(default: match at their own size)")
    parser.add_argument("--calib", nargs="+", metavar="FILE",
                        help="stereo calibration: an OpenCV YAML/XML file (K1 D1 K2 D2 R T image size), or "
                             "EuRoC/Kalibr cam0 and cam1 sensor.yaml files (or their mav0 folder); the "
                             "images are rectified with it first")


def config_from_args(args) -> Resolved:
    """The configuration a command's ``--mode``/``--config``/``--set`` ask for."""
    return resolve(getattr(args, "mode", None), getattr(args, "config", None),
                   getattr(args, "sets", None) or ())


def parse_size(text: str | None) -> tuple[int, int] | None:
    """``WxH`` -> (W, H), both positive."""
    if text is None:
        return None
    w, x, h = text.lower().partition("x")
    try:
        size = (int(w), int(h)) if x else None
    except ValueError:
        size = None
    if size is None or min(size) < 1 or max(size) > 16384:
        raise UserError(f"--resize {text!r}: expected WIDTHxHEIGHT, e.g. 640x480 (1..16384 each)")
    return size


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


def rectifier_from(calib) -> Rectifier | None:
    """The rectifier of a ``--calib`` (one file, two sensor.yaml files, or a folder), or None."""
    if not calib:
        return None
    if len(calib) > 2:
        raise UserError(f"--calib takes one calibration file or two sensor.yaml files, not {len(calib)}")
    return Rectifier(load_calibration(calib[0] if len(calib) == 1 else tuple(calib)))


class Inputs:
    """A pair ready for the matcher: ``left``, ``right``, ``truth`` at the matcher's size ``cfg``
    (padded to whole spacings), ``image_width`` (the map is cropped to it) and ``info`` for the
    report (the input, and notes on rectification, resizing and padding)."""

    def __init__(self, left, right, truth, cfg: Config, image_width: int, info: dict):
        self.left, self.right, self.truth, self.cfg = left, right, truth, cfg
        self.image_width, self.info = image_width, info


def load_inputs(left: str | None, right: str | None, gt: str | None, resolved, resize=None,
                calib=None) -> Inputs:
    """Read, check, rectify (``calib``), resize (``resize`` = (W, H)) and pad a pair for the
    configuration ``resolved`` (a :class:`Resolved`, or a plain Config whose size is kept); the demo
    pair when ``left`` and ``right`` are None. Every refusal happens here, before any long work."""
    if isinstance(resolved, Config):
        resolved = Resolved(resolved, frozenset({"width", "height"}), "config")
    cfg = resolved.cfg
    info = {}
    if left is None and right is None:
        if gt is not None:
            raise UserError("--gt needs LEFT and RIGHT (the demo pair has its own ground truth)")
        if calib:
            raise UserError("--calib needs LEFT and RIGHT camera images (the demo pair is rectified)")
        # the demo pair is shown at the configured size (the paper's 640x480 by default)
        l_img, r_img, truth, note = demo_pair(cfg, size=resize or (cfg.width, cfg.height))
        info["input"] = "demo: Middlebury 2014 motorcycle (scikit-image stereo_motorcycle)"
        resolved = Resolved(cfg, resolved.explicit - {"width", "height"}, resolved.source)
    elif left is None or right is None:
        raise UserError("give both LEFT and RIGHT images, or neither for the demo pair")
    else:
        names = (f"left image {left}", f"right image {right}", f"ground truth {gt}")
        l_img = load_image(left, "left image")
        r_img = load_image(right, "right image")
        truth = load_truth(gt) if gt else None
        check_pair(l_img, r_img, truth, names)
        info["input"] = {"left": left, "right": right, "gt": gt}
        rect = rectifier_from(calib)
        if rect is not None:
            if truth is not None:
                raise UserError("--gt with --calib: a ground truth must be on the rectified grid; "
                                "rectify first (seeing-eye rectify), then match with --gt")
            l_img, r_img = rect.rectify(l_img, r_img, left_name=names[0], right_name=names[1])
            info["rectified"] = (f"rectified with {', '.join(calib)} (focal {rect.focal_px:.1f} px, "
                                 f"baseline {rect.baseline_m * 100:.2f} cm)")
            info["calibration"] = {"files": list(calib), "focal_px": rect.focal_px,
                                   "baseline_m": rect.baseline_m}
        note = None
        if resize is not None:
            l_img, r_img, truth, note = resize_pair(l_img, r_img, truth, resize)
    if note:
        info["resized"] = note
    h, w = l_img.shape
    if w < 2 * cfg.spacing:
        raise UserError(f"the images are {w}x{h}: too narrow for two control points at spacing "
                        f"{cfg.spacing} (need at least {2 * cfg.spacing} pixels across; --resize or "
                        f"--set spacing=...)")
    if "width" in resolved.explicit and resolved.cfg.width != w and not (
            w < resolved.cfg.width < w + cfg.spacing):
        raise UserError(f"--set width={resolved.cfg.width} but the images are {w} pixels wide; "
                        f"leave width unset or pass --resize {resolved.cfg.width}x{h}")
    if "height" in resolved.explicit and resolved.cfg.height != h:
        raise UserError(f"--set height={resolved.cfg.height} but the images are {h} lines high; "
                        f"leave height unset or pass --resize {w}x{resolved.cfg.height}")
    fitted = resolved.fit_width(w, h)
    if fitted.width != w:
        l_img, r_img, truth = pad_pair(l_img, r_img, truth, fitted.width)
        info["padded"] = (f"padded from {w} to {fitted.width} pixels (whole spacings of {cfg.spacing}); "
                          f"the map is cropped back to {w}")
    info["image_size"] = [w, h]
    return Inputs(l_img, r_img, truth, fitted, w, info)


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
    """A subcommand that elaborates the design of one configuration into an output folder
    (``verilog``, ``ise``, ``synth``): its parser, with the configuration options and ``--out``."""
    s = sub.add_parser(name, help=help)
    add_config_arguments(s)
    s.add_argument("--out", default=out, help=f"output folder (default {out})")
    s.set_defaults(func=run)
    return s


def hardware_config(args) -> Config:
    """The configuration of a command that builds the RTL, checked against the hardware's limits."""
    cfg = config_from_args(args).cfg
    check_hardware(cfg)
    return cfg
