"""``seeing-eye warn``: a stereo sequence through the matcher, obstacle detection and the warnings.

Three ways in:

* ``--left DIR_OR_VIDEO --right DIR_OR_VIDEO``: a recorded sequence (a folder of frames read in
  name order, or a video file OpenCV can read);
* ``--scene NAME``: render one of the generated scenes (:mod:`warner.scenes`) into ``OUT/frames``
  first, then run on those files, and score the warnings against the scene's ground truth;
* ``--evaluate``: every scene at 10 and 30 fps with each matcher; writes and prints the table.

The ground (pitch, roll, camera height) is estimated in every frame from the disparity map
(:mod:`warner.ground`); ``--horizon-row`` and ``--camera-height-m`` are only priors that start the
estimate (``--ground fixed`` takes them, or the defaults, as the truth instead).

Outputs in ``OUT``: ``warnings.json`` (per frame: the ground estimate; obstacles with bearing,
distance, time to impact, kind and why each is warned or not; the two channels' tap rate and
intensity), ``annotated.mp4`` (left image and disparity with the
obstacle boxes, distance and time to impact, the two channels as bars; ``annotated.gif`` where no MP4
encoder is available), ``strip.png`` (four annotated frames side by side) and ``warnings.wav`` (the
same warnings as stereo taps). Nothing is left in ``OUT`` when the input is refused.

Here: the options, reading and checking the frames, and the output folder; the chain over the frames
and the pictures are :mod:`warner.run`, the evaluation :mod:`warner.evaluate`.
"""

from __future__ import annotations

import dataclasses
import itertools
import json
import math
import os
import sys

import cv2
import numpy as np

from accuracy.io import load_image, to_grey
from rig import read_asl
from warner.camera import Camera, CameraError
from warner.evaluate import MATCHERS, Sequence, detail_table, evaluate, score, summary_table, tag
from warner.run import process
from warner.scenes import HEAD_MOTIONS, SCENES, head_truth, make_scene, write_sequence

from .common import output_folder, progress_bar, rectifier_from
from .configuration import resolve
from .errors import UserError
from .native import native_stderr_captured
from .validate import check_fps

__all__ = ["add_parser", "run", "read_sequence"]

IMAGE_EXT = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff", ".ppm", ".pgm", ".pnm", ".webp")
MATCHER_CHOICES = ("paper", "segment", "bm", "sgbm")


def add_parser(sub):
    w = sub.add_parser("warn", help="obstacle warnings for a stereo sequence (or --scene, --evaluate)")
    src = w.add_argument_group("input (one of)")
    src.add_argument("--left", help="left camera: a folder of frames (name order) or a video file")
    src.add_argument("--right", help="right camera: the same")
    src.add_argument("--asl", help="an ASL/EuRoC folder (mav0/cam0 and mav0/cam1 with data.csv; the folder "
                     "holding mav0, or mav0), frames paired by timestamp, the frame rate from them")
    src.add_argument("--scene", help="render a generated scene first: bin, wall, branch, step, corridor")
    src.add_argument("--evaluate", action="store_true",
                     help="run every scene at 10 and 30 fps, print the table")
    w.add_argument("--matcher", default=None,
                   help="paper | segment (the golden GA modes), bm | sgbm (OpenCV); default segment; "
                        "with --evaluate a comma-separated list (default there: paper,segment)")
    w.add_argument("--config", metavar="FILE.toml", help="configuration of the golden matcher over the "
                   "--matcher's preset (and the OpenCV matchers' range)")
    w.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="set one configuration key (repeatable; seeing-eye config lists them)")
    w.add_argument("--calib", nargs="+", metavar="FILE",
                   help="stereo calibration (OpenCV YAML/XML, or cam0 and cam1 sensor.yaml, or a mav0 "
                        "folder): the frames are rectified first, and the focal length and baseline come "
                        "from it unless given")
    w.add_argument("--detector", default="robust", choices=("robust", "paper", "percentile"),
                   help="obstacle rule (default robust; paper: the top-20 %% rule as printed)")
    cam = w.add_argument_group("camera (defaults: a 640x480 glasses camera, scaled to the frame size)")
    cam.add_argument("--focal-px", type=float, help="focal length in pixels of the frames (default 500)")
    cam.add_argument("--baseline-m", type=float, help="distance between the cameras in m (default 0.06)")
    cam.add_argument("--camera-height-m", type=float,
                     help="camera height above the floor in m: a prior for the ground estimate (default 1.6)")
    cam.add_argument("--horizon-row", type=float,
                     help="image row of the horizon: a prior for the ground estimate (default 120 of 480, "
                          "looking 13.4 degrees down)")
    cam.add_argument("--ground", default="estimate", choices=("estimate", "fixed"),
                     help="estimate: the ground (pitch, roll, height) from every frame's map (default); "
                          "fixed: the horizon row and camera height as given")
    w.add_argument("--head", help="with --scene: the head's motion, one of level, pitched, bobbing, rolled "
                                  "(default: the camera's own pitch and a light gait)")
    w.add_argument("--fps", type=float, help="frame rate (default: the video's, else 10)")
    w.add_argument("--line-step", type=int, default=4,
                   help="match every N-th line (default 4: full disparity resolution, a quarter of the "
                        "golden model's time)")
    w.add_argument("--seed", type=int, default=0, help="seed of the scene (--scene) or of the evaluation")
    w.add_argument("--size", help="WxH of a rendered scene (default 640x480)")
    w.add_argument("--max-frames", type=int, help="stop after N frames")
    w.add_argument("--eval-scenes", help="with --evaluate: comma-separated scenes (default all)")
    w.add_argument("--eval-fps", default="10,30", help="with --evaluate: comma-separated frame rates")
    w.add_argument("--eval-heads", default="level,pitched,bobbing,rolled",
                   help="with --evaluate: comma-separated head motions ('none': the camera's own pose)")
    w.add_argument("--cache", default="build/warn-cache",
                   help="with --evaluate: folder for rendered frames and disparity maps ('' for none)")
    w.add_argument("--out", required=True, help="output folder")
    w.set_defaults(func=run)


# ---- inputs ------------------------------------------------------------------------------------
class _Frames:
    """Frames of one camera: a folder of images (name order) or a video file; grey uint8."""

    def __init__(self, path: str, what: str):
        self.path, self.what = path, what
        if not os.path.exists(path):
            raise UserError(f"{what} {path}: no such file or folder")
        self.files = None
        self.fps = None
        if os.path.isdir(path):
            names = sorted(n for n in os.listdir(path) if n.lower().endswith(IMAGE_EXT))
            if not names:
                raise UserError(f"{what} {path}: no image files ({', '.join(IMAGE_EXT)})")
            self.files = [os.path.join(path, n) for n in names]
            self.count = len(self.files)
        else:
            if not os.access(path, os.R_OK):
                raise UserError(f"{what} {path}: not readable (permission denied)")
            with native_stderr_captured():  # FFmpeg's own complaints: our one line says it
                cap = cv2.VideoCapture(path)
            if not cap.isOpened():
                raise UserError(f"{what} {path}: neither a folder nor a video OpenCV can read")
            fps = cap.get(cv2.CAP_PROP_FPS)
            self.fps = float(fps) if fps and math.isfinite(fps) and fps > 0 else None
            self.count = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0) or None
            cap.release()

    def __iter__(self):
        if self.files is not None:
            for f in self.files:
                yield load_image(f, f"{self.what} frame")
            return
        with native_stderr_captured():
            cap = cv2.VideoCapture(self.path)
        k = 0
        while True:
            with native_stderr_captured():
                ok, img = cap.read()
            if not ok:
                break
            yield to_grey(img, f"{self.what} {self.path} frame {k}")
            k += 1
        cap.release()
        if k == 0:
            raise UserError(f"{self.what} {self.path}: no frame could be decoded")


def read_sequence(left: str, right: str, max_frames: int | None = None):
    """Pairs of grey frames of one size, checked as they are read; (frames left, frames right, iterator)."""
    fl, fr = _Frames(left, "left"), _Frames(right, "right")
    if fl.count is not None and fr.count is not None and fl.count != fr.count:
        raise UserError(f"left has {fl.count} frames but right has {fr.count}: a stereo sequence "
                         "needs one right frame per left frame")

    def pairs():
        shape = None
        it_l, it_r = iter(fl), iter(fr)
        k = 0
        while max_frames is None or k < max_frames:
            a = next(it_l, None)
            b = next(it_r, None)
            if a is None and b is None:
                break
            if a is None or b is None:
                raise UserError(f"left and right end at different frames ({k} frames in "
                                 f"{'left' if a is None else 'right'})")
            if a.shape != b.shape:
                raise UserError(f"frame {k}: left is {a.shape[1]}x{a.shape[0]} but right is "
                                 f"{b.shape[1]}x{b.shape[0]}")
            if shape is None:
                shape = a.shape
            elif a.shape != shape:
                raise UserError(f"frame {k} is {a.shape[1]}x{a.shape[0]}, the first was "
                                 f"{shape[1]}x{shape[0]}")
            yield k, a, b
            k += 1

    return fl, fr, pairs()


def _camera(args, width: int, height: int, left_crop: int = 0):
    """The warner's camera for frames of ``width`` x ``height`` (after ``left_crop`` columns were cut
    from the left): the defaults scaled to the size, the user's values, and the principal point of the
    rectification (``args.principal``, set by ``--calib``) moved by the crop."""
    base = Camera().scaled(width, height)
    fields = {}
    principal = getattr(args, "principal", None)
    if principal is not None:
        fields["cx_px"], fields["cy_px"] = float(principal[0]) - left_crop, float(principal[1])
    for opt, name in (("focal_px", "focal_px"), ("baseline_m", "baseline_m"), ("camera_height_m", "height_m"),
                      ("horizon_row", "horizon_row")):
        v = getattr(args, opt)
        if v is not None:
            fields[name] = float(v)
    try:
        return dataclasses.replace(base, **fields)
    except CameraError as exc:
        raise UserError(f"camera: {exc}") from None


def _check_args(args):
    check_fps(args.fps, "--fps")
    if not 1 <= args.line_step <= 64:
        raise UserError(f"--line-step {args.line_step}: must be 1 .. 64")
    if args.max_frames is not None and args.max_frames < 1:
        raise UserError(f"--max-frames {args.max_frames}: must be at least 1")
    # impossible camera parameters are refused before anything is read
    for opt, label in (("focal_px", "--focal-px"), ("baseline_m", "--baseline-m"),
                       ("camera_height_m", "--camera-height-m")):
        v = getattr(args, opt)
        if v is not None and not (math.isfinite(v) and v > 0):
            raise UserError(f"{label} {v}: must be a positive number")


def run(args) -> int:
    _check_args(args)
    given = [bool(args.left or args.right), bool(args.asl), bool(args.scene), bool(args.evaluate)]
    if sum(given) != 1:
        raise UserError("give --left and --right, or --asl FOLDER, or --scene NAME, or --evaluate")
    if args.calib and (args.scene or args.evaluate):
        raise UserError("--calib rectifies recorded frames (--left/--right or --asl), not rendered scenes")
    if args.evaluate:
        return _run_evaluate(args)
    matcher = args.matcher = args.matcher or "segment"
    if matcher not in MATCHER_CHOICES:
        raise UserError(f"--matcher {matcher!r}: choose one of {', '.join(MATCHER_CHOICES)}")
    args.resolved = resolve(matcher if matcher in ("paper", "segment") else "segment", args.config, args.sets)
    if args.scene:
        return _run_scene(args)
    rect = rectifier_from(args.calib)
    if args.asl:
        count, fps_seq, pairs, source = _asl_sequence(args.asl, args.max_frames)
    else:
        if not (args.left and args.right):
            raise UserError("give both --left and --right")
        fl, fr, pairs = read_sequence(args.left, args.right, args.max_frames)
        count, fps_seq, source = fl.count, fl.fps or fr.fps, {"left": args.left, "right": args.right}
    fps = args.fps or fps_seq or 10.0
    if rect is not None:
        pairs = ((k, *rect.rectify(a, b, left_name=f"left frame {k}", right_name=f"right frame {k}"))
                 for k, a, b in pairs)
        source["calibration"] = {"files": list(args.calib), "focal_px": rect.focal_px,
                                 "baseline_m": rect.baseline_m,
                                 "principal_point_px": [round(v, 3) for v in rect.principal_point]}
        args.principal = rect.principal_point
        args.focal_px = args.focal_px or rect.focal_px
        args.baseline_m = args.baseline_m or rect.baseline_m
    first = next(pairs, None)
    if first is None:
        raise UserError("the sequence has no frames")
    with output_folder(args.out) as stage:
        summary = _run_pairs(args, first, pairs, count, fps, matcher, stage, source)
    print(json.dumps(summary))
    print(f"wrote {args.out}/warnings.json, {summary['video']}, strip.png, warnings.wav")
    return 0


def _asl_sequence(folder: str, max_frames: int | None):
    """(count, fps from the timestamps, (k, left, right) pairs, source) of an ASL/EuRoC folder."""
    seq = read_asl(folder)
    if len(seq) == 0:
        raise UserError(f"--asl {folder}: no stereo pairs")
    stamps = np.array([f.timestamp_ns for f in seq], dtype=np.float64)
    fps = float(1e9 / np.median(np.diff(stamps))) if len(stamps) > 1 else None
    frames = list(seq)[:max_frames] if max_frames else list(seq)

    def pairs():
        shape = None
        for k, frame in enumerate(frames):
            a, b = frame.load()
            if shape is not None and a.shape != shape:
                raise UserError(f"--asl {folder}: frame {frame.name} is {a.shape[1]}x{a.shape[0]}, the first "
                                f"was {shape[1]}x{shape[0]}")
            shape = a.shape
            yield k, a, b

    return len(frames), fps, pairs(), {"asl": folder, "pairs": seq.summary()}


def _run_pairs(args, first, pairs, count, fps, matcher, stage, source, tagger=None, extra=None) -> dict:
    h, w = first[1].shape
    cfg = args.resolved.cfg
    spacing = cfg.spacing
    crop = 0
    if matcher in ("paper", "segment") and w % spacing:
        crop = w % spacing  # the matcher needs a multiple of the control-point spacing
    if matcher in ("paper", "segment") and w - crop < 2 * spacing:
        raise UserError(f"frames are {w} pixels wide: the golden matcher needs at least {2 * spacing} (two "
                        f"control points {spacing} pixels apart)")
    cam = _camera(args, w - crop, h, crop // 2)
    if args.horizon_row is None and cam.horizon_row >= cam.height:
        raise UserError("camera: the horizon row lies below the image")
    total = min(x for x in (count, args.max_frames) if x) if (count or args.max_frames) else None
    prior = args.horizon_row is not None or args.camera_height_m is not None
    res = process(itertools.chain([first], pairs), total, cam, fps, matcher, args.line_step, args.detector,
                  stage, tagger, crop, progress=progress_bar, ground=args.ground, prior_given=prior,
                  config=cfg)
    doc = {"input": source, "matcher": matcher, "config": cfg.describe(),
           "config_source": args.resolved.source, "detector": args.detector, "fps": fps,
           "line_step": args.line_step, "camera": cam.describe(),
           "ground": {"mode": args.ground, "prior": "given" if prior else "default"}, "policy": res["policy"],
           "cropped_columns": crop, "frames": res["frames"]}
    if extra:
        doc.update(extra(res))
    if res.get("range_note"):
        doc["notes"] = [res["range_note"]]
        print(f"seeing-eye warn: {res['range_note']}")
    with open(os.path.join(stage, "warnings.json"), "w") as f:
        json.dump(doc, f, indent=1)
        f.write("\n")
    n = len(res["frames"])
    warned = sum(1 for fr in res["frames"] if fr["warnings"])
    out = {"frames": n, "fps": fps, "matcher": matcher, "warned_frames": warned, "video": res["video"],
           "wav_taps": [res["wav"]["left_taps"], res["wav"]["right_taps"]]}
    grounds = [fr["ground"] for fr in res["frames"] if "ground" in fr]
    if grounds:
        out["ground"] = {"measured_frames": sum(g["source"] == "measured" for g in grounds),
                         "median_pitch_deg": round(float(np.median([g["pitch_deg"] for g in grounds])), 2),
                         "median_roll_deg": round(float(np.median([g["roll_deg"] for g in grounds])), 2),
                         "median_height_m": round(float(np.median([g["height_m"] for g in grounds])), 3)}
    if extra and "evaluation" in doc:
        out["evaluation"] = doc["evaluation"]["summary"]
    return out


def _parse_size(text, spacing: int):
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except (ValueError, AttributeError):
        raise UserError(f"--size {text!r}: expected WxH, e.g. 320x240") from None
    if w < 2 * spacing or h < 30 or w % spacing:
        raise UserError(f"--size {text}: width must be a multiple of {spacing} (at least {2 * spacing}), "
                        "height at least 30")
    return w, h


def _run_scene(args) -> int:
    if args.scene not in SCENES:
        raise UserError(f"--scene {args.scene!r}: choose one of {', '.join(SCENES)}")
    if args.head is not None and args.head not in HEAD_MOTIONS:
        raise UserError(f"--head {args.head!r}: choose one of {', '.join(HEAD_MOTIONS)}")
    if args.left or args.right:
        raise UserError("--scene renders its own frames: no --left/--right")
    w, h = _parse_size(args.size, args.resolved.cfg.spacing) if args.size else (640, 480)
    cam = _camera(args, w, h)
    fps = args.fps or 10.0
    scene = make_scene(args.scene, args.seed, fps, camera=cam, head=args.head)
    if args.max_frames:
        scene = dataclasses.replace(scene, duration_s=min(scene.duration_s, (args.max_frames - 1) / fps))
    with output_folder(args.out) as stage:
        fdir = os.path.join(stage, "frames")
        bar = progress_bar(scene.n_frames, f"render {args.scene}", unit="frame")
        meta = write_sequence(scene, fdir, progress=lambda done, total: bar.update(1))
        bar.close()
        rows = np.arange(0, cam.height, args.line_step)
        ids = []
        for k in range(scene.n_frames):
            with np.load(os.path.join(fdir, "truth", f"{k:04d}.npz")) as z:
                ids.append(z["ids"][rows])
        seq = Sequence(scene, rows, None, None, None, np.stack(ids),
                       [fr["hazards"] for fr in meta["frames"]],
                       [head_truth(scene, k) for k in range(scene.n_frames)])

        def tagger(k, fd):
            tag(seq, k, fd)

        fl, fr, pairs = read_sequence(os.path.join(fdir, "left"), os.path.join(fdir, "right"))
        first = next(pairs)

        def extra(res):
            sc = score(seq, res["outs"])
            summ = {"false_warnings": sc["false_warnings"], "hazards": [
                {k: h_[k] for k in ("name", "kind", "lead_s", "warned_2s", "kind_ok", "warned_frames")}
                for h_ in sc["hazards"]]}
            if sc.get("ground"):
                g = sc["ground"]
                summ["ground"] = {"median_pitch_err_deg": round(float(np.median(g["pitch_err_deg"])), 3),
                                  "median_height_err_cm": round(float(np.median(g["height_err_cm"])), 2),
                                  "measured": round(g["measured"], 3)}
            return {"evaluation": {"summary": summ, "detail": sc}, "scene": scene.describe()}

        summary = _run_pairs(args, first, pairs, fl.count, fps, args.matcher, stage,
                             {"scene": args.scene, "seed": args.seed, "frames": "frames/"}, tagger, extra)
    print(json.dumps(summary))
    print(f"wrote {args.out}/frames/, warnings.json, {summary['video']}, strip.png, warnings.wav")
    return 0


def _run_evaluate(args) -> int:
    matchers = tuple(m.strip() for m in (args.matcher or "paper,segment").split(",") if m.strip())
    bad = [m for m in matchers if m not in MATCHERS]
    if bad:
        raise UserError(f"--matcher {bad[0]!r}: choose from {', '.join(MATCHERS)}")
    scenes = tuple(s.strip() for s in (args.eval_scenes or ",".join(SCENES)).split(",") if s.strip())
    bad = [s for s in scenes if s not in SCENES]
    if bad:
        raise UserError(f"--eval-scenes: unknown scene {bad[0]!r}; scenes are {', '.join(SCENES)}")
    try:
        fps_list = tuple(float(f) for f in args.eval_fps.split(","))
    except ValueError:
        raise UserError(f"--eval-fps {args.eval_fps!r}: comma-separated numbers") from None
    for f in fps_list:
        check_fps(f, f"--eval-fps {args.eval_fps!r}:")
    heads = tuple(h.strip() for h in args.eval_heads.split(",") if h.strip())
    bad = [h for h in heads if h != "none" and h not in HEAD_MOTIONS]
    if bad or not heads:
        raise UserError(f"--eval-heads {args.eval_heads!r}: head motions are {', '.join(HEAD_MOTIONS)} "
                         "(or none)")
    heads = tuple(None if h == "none" else h for h in heads)
    cam = None
    if any(getattr(args, o) is not None for o in ("focal_px", "baseline_m", "camera_height_m",
                                                  "horizon_row")):
        cam = _camera(args, 640, 480)
    with output_folder(args.out) as stage:
        rows = evaluate(matchers=matchers, rules=("robust", "paper", "percentile"), scenes=scenes,
                        fps_list=fps_list, seed=args.seed, line_step=args.line_step,
                        cache=args.cache or None, camera=cam, max_frames=args.max_frames,
                        log=lambda s: print(s, file=sys.stderr), progress=progress_bar, heads=heads,
                        ground=args.ground)
        table = summary_table(rows)
        with open(os.path.join(stage, "evaluation.md"), "w") as f:
            f.write(table + "\n" + detail_table(rows))
        with open(os.path.join(stage, "evaluation.json"), "w") as f:
            json.dump(rows, f, indent=1)
            f.write("\n")
    print(table, end="")
    print(f"wrote {args.out}/evaluation.md, evaluation.json")
    return 0
