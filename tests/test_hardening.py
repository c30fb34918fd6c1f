"""Regression tests of issue 18's command-line defects: a closed pipe, Ctrl-C during start-up, SIGTERM
with a staged output, ``--version``, an empty ``--lines``, doubled slashes, FFmpeg's own messages,
``warn --scene`` over an existing ``OUT/frames``, ``warn --fps`` bounds, ground truths without a known
pixel on the selected lines, corrupt and negative ground truths, and the sim work folder (unique, not
beside OUT, removed, OUT with a space and a trailing slash)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

import cli.sim
from accuracy.io import load_truth
from cli import main
from cli.common import output_folder, tidy_path
from cli.errors import UserError
from cli.signals import BROKEN_PIPE, INTERRUPTED, TERMINATED
from sim.hdl import RUNS

EXE = str(Path(sys.executable).parent / "seeing-eye")
QUIET = {**os.environ, "SEEING_EYE_PROGRESS": "0"}


def one_error(err: str, command: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"seeing-eye {command}: error: "), err
    assert "Traceback" not in err
    return lines[0]


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A 640x480 textured pair (no resizing) with a ground truth known only on lines 100 and below."""
    d = tmp_path_factory.mktemp("pair")
    rng = np.random.default_rng(2)
    tex = cv2.GaussianBlur(rng.integers(0, 256, (480, 650)).astype(np.uint8), (3, 3), 0)
    cv2.imwrite(str(d / "left.png"), tex[:, :640])
    cv2.imwrite(str(d / "right.png"), tex[:, 4:644])
    gt = np.full((480, 640), 4.0, np.float32)
    gt[:100] = np.inf
    np.save(d / "gt_lower.npy", gt)
    (d / "corrupt.npz").write_bytes(b"PK\x03\x04 this is no zip archive" * 10)
    return d


# ---- pipes, signals, version ------------------------------------------------------------------
def test_closed_pipe_exits_quietly_with_141():
    r, w = os.pipe()
    os.close(r)  # the reader is gone before the first byte: every write is EPIPE
    try:
        res = subprocess.run([EXE, "match", "--list-modes"], stdout=w, stderr=subprocess.PIPE, text=True,
                             env=QUIET, timeout=120)
    finally:
        os.close(w)
    assert res.returncode == BROKEN_PIPE, res.stderr
    assert res.stderr == ""


def test_head_dash_one_gives_no_traceback(tmp_path):
    res = subprocess.run(f"set -o pipefail; '{EXE}' --help | head -1", shell=True, executable="/bin/bash",
                         capture_output=True, text=True, env=QUIET, timeout=120)
    assert res.stdout.startswith("usage: seeing-eye")
    assert res.returncode in (0, BROKEN_PIPE) and "Error" not in res.stderr, res.stderr


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert out.startswith("seeing-eye ") and out.split()[1][0].isdigit()


def _python_start_up_s() -> float:
    """The interpreter's own start-up here and now (the slowest of three ``python -c pass``): before
    it ends none of our code runs, and on a loaded machine it takes several times its idle 0.1 s."""
    times = []
    for _ in range(3):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-c", "pass"], env=QUIET, check=True)
        times.append(time.perf_counter() - t0)
    return max(times)


def test_ctrl_c_during_start_up_prints_no_traceback():
    """SIGINT at several moments of the start-up, after the interpreter's own (the imports take a
    second or more): never a traceback, exit 130 (0 if the command had already finished)."""
    codes = []
    python = _python_start_up_s()
    for delay in (python + d for d in (0.05, 0.1, 0.2, 0.5, 0.9)):
        p = subprocess.Popen([EXE, "match", "--list-modes"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                             text=True, env=QUIET)
        time.sleep(delay)
        p.send_signal(signal.SIGINT)
        out, err = p.communicate(timeout=120)
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, err
        assert p.returncode in (0, INTERRUPTED), (p.returncode, err)
        if p.returncode == INTERRUPTED:
            assert err.strip().endswith("interrupted"), err
        codes.append(p.returncode)
    assert INTERRUPTED in codes, "no interrupt arrived during start-up; the test proved nothing"


def test_ctrl_c_after_the_command_ended_keeps_its_status():
    """A SIGINT once the command has returned (output written, the interpreter exiting) is ignored:
    the process reports the command's status, not death by the signal (-2) or a traceback."""
    code = ("import os, signal, cli; cli.main = lambda: 0; status = cli.entry(); "
            "os.kill(os.getpid(), signal.SIGINT); raise SystemExit(status)")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=QUIET, timeout=120)
    assert (res.returncode, res.stderr) == (0, "")


def test_sigterm_leaves_no_staging_folder(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "mine.txt").write_text("the user's")
    p = subprocess.Popen([EXE, "match", "--demo", "--mode", "segment", "--out", str(out)],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=QUIET)
    deadline = time.monotonic() + 120
    while not any(n.startswith(".seeing-eye-") for n in os.listdir(out)):
        assert p.poll() is None, p.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.02)
    p.send_signal(signal.SIGTERM)
    _, err = p.communicate(timeout=120)
    assert p.returncode == TERMINATED, err
    assert "Traceback" not in err
    assert sorted(os.listdir(out)) == ["mine.txt"] and (out / "mine.txt").read_text() == "the user's"


# ---- options -----------------------------------------------------------------------------------
def test_empty_lines_refused(tmp_path, capsys):
    assert main(["match", "--lines", "", "--out", str(tmp_path / "o")]) == 2
    assert "--lines '': empty" in one_error(capsys.readouterr().err, "match")
    assert not (tmp_path / "o").exists()


def test_tidy_path():
    assert tidy_path("a//b/") == "a/b" and tidy_path("/") == "/" and tidy_path("x/../y") == "x/../y"


def test_summary_paths_have_one_slash(tmp_path, capsys):
    out = f"{tmp_path}//o/"
    assert main(["match", "--demo", "--mode", "segment", "--lines", "0", "--out", out]) == 0
    stdout = capsys.readouterr().out
    assert f"wrote {tmp_path}/o/disparity.npy" in stdout and "//" not in stdout


def test_ffmpeg_lines_do_not_reach_stderr(tmp_path, capfd):
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"\0\0\0\x18ftypisom" + bytes(200))  # an MP4 header with no moov atom
    assert main(["warn", "--left", str(bad), "--right", str(bad), "--out", str(tmp_path / "o")]) == 2
    line = one_error(capfd.readouterr().err, "warn")
    assert "bad.mp4" in line and "moov" not in line
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("fps", ["1e-6", "0.001", "0.5", "1000", "inf", "nan", "-3"])
def test_warn_fps_bounded(fps, tmp_path, capsys):
    assert main(["warn", "--scene", "bin", "--fps", fps, "--out", str(tmp_path / "o")]) == 2
    assert f"--fps {float(fps)}: must be 1 .. 240" in one_error(capsys.readouterr().err, "warn")
    assert not (tmp_path / "o").exists()


def test_warn_eval_fps_bounded(tmp_path, capsys):
    assert main(["warn", "--evaluate", "--eval-fps", "10,0.001", "--out", str(tmp_path / "o")]) == 2
    assert "must be 1 .. 240" in one_error(capsys.readouterr().err, "warn")


def test_output_folder_merges_and_keeps_user_files(tmp_path):
    out = tmp_path / "o"
    (out / "frames" / "left").mkdir(parents=True)
    (out / "frames" / "notes.txt").write_text("mine")
    (out / "frames" / "left" / "0000.png").write_text("old")
    (out / "keep.txt").write_text("mine too")
    with output_folder(str(out)) as stage:
        os.makedirs(os.path.join(stage, "frames", "left"))
        Path(stage, "frames", "left", "0000.png").write_text("new")
        Path(stage, "report.json").write_text("{}")
    assert (out / "frames" / "notes.txt").read_text() == "mine"
    assert (out / "keep.txt").read_text() == "mine too"
    assert (out / "frames" / "left" / "0000.png").read_text() == "new"
    assert (out / "report.json").exists()
    assert not [n for n in os.listdir(out) if n.startswith(".seeing-eye-")]


def test_warn_scene_keeps_existing_frames_folder(tmp_path, capsys):
    out = tmp_path / "o"
    (out / "frames").mkdir(parents=True)
    (out / "frames" / "my notes.txt").write_text("mine")
    argv = ["warn", "--scene", "bin", "--size", "160x120", "--max-frames", "2", "--line-step", "8",
            "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    assert (out / "frames" / "my notes.txt").read_text() == "mine"
    assert len(os.listdir(out / "frames" / "left")) == 2


# ---- ground truth ------------------------------------------------------------------------------
def test_truth_without_known_pixel_on_lines_refused(pair, tmp_path, capsys):
    argv = ["match", str(pair / "left.png"), str(pair / "right.png"), "--gt", str(pair / "gt_lower.npy"),
            "--lines", "0:100:10", "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "no known disparity on the selected lines" in one_error(capsys.readouterr().err, "match")
    assert not (tmp_path / "o").exists()


def test_sim_refuses_truth_before_the_build(pair, tmp_path, monkeypatch):
    def never(*a, **k):
        raise AssertionError("the simulation started before the ground truth was checked")

    monkeypatch.setattr(cli.sim, "simulate_pair", never)
    with pytest.raises(UserError, match="no known disparity"):
        cli.sim.simulate(str(pair / "left.png"), str(pair / "right.png"), str(pair / "gt_lower.npy"),
                         mode="segment", lines="0:50", out=str(tmp_path / "o"), quiet=True)
    assert not (tmp_path / "o").exists()


def test_corrupt_npz_is_one_line(pair, tmp_path, capsys):
    argv = ["match", str(pair / "left.png"), str(pair / "right.png"), "--gt", str(pair / "corrupt.npz"),
            "--out", str(tmp_path / "o")]
    assert main(argv) == 2
    assert "corrupt.npz: cannot read" in one_error(capsys.readouterr().err, "match")


def test_negative_truth_is_unknown(tmp_path):
    d = np.array([[-1.0, 0.0, 3.5], [np.inf, -0.25, 7.0]], np.float32)
    np.save(tmp_path / "gt.npy", d)
    t = load_truth(str(tmp_path / "gt.npy"))
    assert np.isnan(t[0, :2]).all() and np.isnan(t[1, :2]).all() and t[0, 2] == 3.5 and t[1, 2] == 7.0


# ---- the sim work folder -----------------------------------------------------------------------
def test_sim_out_with_space_and_trailing_slash(tmp_path, capsys):
    """OUT holds a space and ends in a slash: the run works, its work folder is under build/runs (not
    named after OUT, not beside it) and is gone afterwards; the model comes from the cache."""
    parent = tmp_path / "with space"
    out = f"{parent}/out/"
    code = main(["sim", "--mode", "segment", "--lines", "0:2", "--out", out])
    stdout, err = capsys.readouterr()
    assert code == 0, err
    rep = json.loads(Path(out, "report.json").read_text())
    assert rep["lines_mismatched"] == 0 and rep["lines_checked"] == 2
    work = Path(rep["build_folder"])
    assert work.parent == RUNS and " " not in str(work) and "out" not in work.name
    assert not work.exists(), "the work folder was not removed after a successful run"
    assert sorted(os.listdir(parent)) == ["out"]  # nothing beside OUT
    assert f"wrote {parent}/out/report.json" in stdout
