"""Property-based fuzz test (Hypothesis) of the commands' argument and file validation.

Random argument lists and files (tiny valid images, images of other sizes, empty files, garbage bytes,
text, folders, missing paths; ``--lines``, ``--seed``, ``--mode``, ``--gt``, ``--fps``, ...) go through
:func:`cli.main` in-process. Whatever the input, the outcome is either success or exit status 2 with
exactly one stderr line ``seeing-eye <cmd>: error: ...``; never a traceback, and nothing is left in
OUT (nor a staging folder anywhere) after a refusal.

Only the validation is under test, so the long work behind it is replaced by a stand-in that writes
one file into the staged output (the golden matcher's ``match_pair``, the co-simulation's
``simulate_pair``, the warning chain's ``process``, which still reads and checks every frame). A
valid ``--lines`` is narrowed to at most two lines all the same. About 20 s in all.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cli.match
import cli.sim
import cli.warn
from cli import main
from cli.common import parse_lines
from cli.errors import USER_ERRORS

FILES = ["good_l.png", "good_r.png", "other_size.png", "empty.png", "garbage.png", "text.npy", "garbage.npz",
         "truth.npy", "truth3d.npy", "nan_truth.npy", "neg_truth.npy", "folder", "missing.png", "video.mp4",
         "frames_l", "frames_r", "frames_odd"]


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("fuzzfiles")
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (30, 40), dtype=np.uint8)
    cv2.imwrite(str(d / "good_l.png"), img)
    cv2.imwrite(str(d / "good_r.png"), np.roll(img, 2, axis=1))
    cv2.imwrite(str(d / "other_size.png"), img[:20, :25])
    (d / "empty.png").write_bytes(b"")
    (d / "garbage.png").write_bytes(rng.integers(0, 256, 300, dtype=np.uint8).tobytes())
    (d / "text.npy").write_text("not an array")
    (d / "garbage.npz").write_bytes(b"PK\x03\x04" + rng.integers(0, 256, 100, dtype=np.uint8).tobytes())
    np.save(d / "truth.npy", np.full((30, 40), 2.0, np.float32))
    np.save(d / "truth3d.npy", np.zeros((3, 30, 40), np.float32))
    np.save(d / "nan_truth.npy", np.full((30, 40), np.nan, np.float32))
    np.save(d / "neg_truth.npy", np.full((30, 40), -1.0, np.float32))
    (d / "folder").mkdir()
    (d / "video.mp4").write_bytes(b"\0\0\0\x18ftypisom" + bytes(64))
    for name, shape in (("frames_l", (60, 80)), ("frames_r", (60, 80)), ("frames_odd", (60, 80))):
        (d / name).mkdir()
        for k in range(2):
            frame = rng.integers(0, 256, shape, dtype=np.uint8)
            if name == "frames_odd" and k == 1:
                frame = frame[:40]  # a frame of another size, found only while reading
            cv2.imwrite(str(d / name / f"{k:03d}.png"), frame)
    return d


# ---- the stand-ins for the long work -------------------------------------------------------------
def fake_match_pair(l_img, r_img, truth, cfg, seed, sel, stage, selection, info, compare=False,
                    progress=None, image_width=None):
    assert l_img.shape == (cfg.height, cfg.width) and len(sel) <= 2
    Path(stage, "report.json").write_text("{}\n")
    return {"mode": cfg.mode, "seed": seed, "time_s": 0.0, "lines": {"count": len(sel)}}


def fake_simulate_pair(l_img, r_img, truth, info, cfg, sel, seed, stage, work, selection, *args, **kw):
    Path(stage, "report.json").write_text("{}\n")
    return {"cycles_per_line": {"min": 1, "median": 1, "max": 1}, "fps": 1.0, "fps_estimate": 1.0,
            "simulator": "verilator", "mode": cfg.mode, "width": cfg.width, "height": cfg.height,
            "lines_checked": len(sel), "lines_mismatched": 0, "cycles_total": 1, "clock_hz": 1e8,
            "wall_s": 0, "build_s": 0, "golden_s": 0, "frame_latency_ms": 0.0, "frame_cycle_bound": None,
            "cycles_per_line_worst": 1, "notes": [], "config": cfg.describe()}


def fake_process(pairs, total, cam, fps, matcher, line_step, detector, stage, tagger=None, crop=0,
                 progress=None, **kw):
    n = sum(1 for _ in pairs)  # every frame read and checked, as the real chain does
    Path(stage, "annotated.gif").write_bytes(b"")
    return {"frames": [{"warnings": []}] * n, "video": "annotated.gif", "policy": {},
            "wav": {"left_taps": 0, "right_taps": 0}, "outs": []}


# ---- strategies ----------------------------------------------------------------------------------
def lines_text():
    junk = st.text(alphabet="0123456789:-+ xe.", max_size=9)
    near = st.sampled_from(["", " ", ":", "::", "0", "479", "480", "-1", "0:0", "5:3", "0:480:0", "1:2:3:4",
                            "0:2", "a:b", "1e3", "0x10", "٣"])
    return st.one_of(junk, near)


def narrow(text: str) -> str:
    """A valid selection of more than two lines becomes two of them (the stand-ins check <= 2)."""
    try:
        sel = parse_lines(text, 480)
    except USER_ERRORS:
        return text
    return text if len(sel) <= 2 else f"{sel.start}:{sel.start + 2}"


def path_of(d: Path):
    return st.sampled_from(FILES).map(lambda n: str(d / n))


def options(d: Path, command: str):
    common = {
        "--lines": lines_text().map(narrow),
        "--seed": st.one_of(st.integers(-5, 2**33).map(str), st.sampled_from(["", "x", "1.5", "4294967296"])),
        "--mode": st.sampled_from(["paper", "segment", "", "fast", "PAPER", "segment "]),
        "--gt": path_of(d),
    }
    if command == "sim":
        common.update({"--left": path_of(d), "--right": path_of(d),
                       "--simulator": st.sampled_from(["verilator", "icarus", "modelsim", ""]),
                       "--clock-mhz": st.sampled_from(["100", "0", "-1", "nan", "inf", "x", "1e-9"])})
    if command == "warn":
        common = {"--left": path_of(d), "--right": path_of(d),
                  "--fps": st.sampled_from(["10", "0", "1e-6", "0.001", "241", "nan", "x", "30"]),
                  "--line-step": st.sampled_from(["4", "0", "65", "-1", "x"]),
                  "--max-frames": st.sampled_from(["1", "0", "-2", "x"]),
                  "--matcher": st.sampled_from(["segment", "bm", "nope", ""]),
                  "--focal-px": st.sampled_from(["500", "0", "-1", "nan"])}
    return common


@st.composite
def argv_for(draw, d: Path, command: str):
    opts = options(d, command)
    chosen = draw(st.lists(st.sampled_from(sorted(opts)), unique=True, max_size=len(opts)))
    argv = [command]
    if command == "match":
        positional = draw(st.lists(path_of(d), max_size=3))
        argv += positional
        if draw(st.booleans()) and not positional:
            argv.append("--demo")
    for opt in chosen:
        argv += [opt, draw(opts[opt])]
    if command in ("match", "sim") and "--lines" not in chosen:
        argv += ["--lines", "0"]  # the demo pair or an image pair: never every line
    return argv


def check_outcome(argv, capsys, base: Path):
    out = base / "out"
    code = main(argv + ["--out", str(out)])
    stdout, err = capsys.readouterr()
    assert "Traceback" not in err
    if code == 0:
        assert out.is_dir() and os.listdir(out)
    else:
        lines = err.strip().splitlines()
        assert code == 2, (argv, code, err)
        assert len(lines) == 1 and lines[0].startswith(f"seeing-eye {argv[0]}: error: "), (argv, err)
        assert not out.exists(), (argv, os.listdir(out))
    leftovers = [p for p in base.rglob(".seeing-eye-*")]
    assert not leftovers, (argv, leftovers)


def fuzz(command, files, capsys, argv):
    with pytest.MonkeyPatch.context() as mp, tempfile.TemporaryDirectory() as base:
        mp.setattr(cli.match, "match_pair", fake_match_pair)
        mp.setattr(cli.sim, "simulate_pair", fake_simulate_pair)
        mp.setattr(cli.warn, "process", fake_process)
        mp.setenv("SEEING_EYE_PROGRESS", "0")
        try:
            check_outcome(argv, capsys, Path(base))
        except SystemExit as exc:  # argparse: its one-line error, status 2
            _, err = capsys.readouterr()
            assert exc.code == 2, (argv, exc.code, err)
            lines = err.strip().splitlines()
            assert len(lines) == 1 and lines[0].startswith(f"seeing-eye {command}: error: "), (argv, err)
            assert not (Path(base) / "out").exists()


FUZZ = settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                                        HealthCheck.too_slow])


@pytest.mark.parametrize("command", ["match", "sim", "warn"])
def test_fuzz_validation(command, files, capsys):
    @FUZZ
    @given(argv=argv_for(files, command))
    def prop(argv):
        fuzz(command, files, capsys, argv)

    prop()
