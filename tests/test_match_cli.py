import json
import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from cli import main
from cli.common import output_folder


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    """A small synthetic pair (other size than 640x480) with a known disparity of 6 px."""
    d = tmp_path_factory.mktemp("pair")
    rng = np.random.default_rng(1)
    tex = cv2.GaussianBlur(rng.integers(0, 256, (240, 340)).astype(np.uint8), (3, 3), 0)
    left, right = tex[:, :320], tex[:, 6:326]  # a scene point at left x is at right x - 6
    cv2.imwrite(str(d / "left.png"), left)
    cv2.imwrite(str(d / "right.png"), right)
    gt = np.full((240, 320), 6.0, np.float32)
    np.save(d / "gt.npy", gt)
    np.savez(d / "gt.npz", disparity=gt)
    cv2.imwrite(str(d / "gt.pfm"), gt)
    cv2.imwrite(str(d / "gt16.png"), (gt * 256).astype(np.uint16))
    cv2.imwrite(str(d / "small.png"), left[:100, :100])
    cv2.imwrite(str(d / "tiny.png"), left[:10, :15])
    cv2.imwrite(str(d / "odd_left.png"), tex[:, :330])  # not a whole number of spacings
    cv2.imwrite(str(d / "odd_right.png"), tex[:, 6:336])
    (d / "notimage.png").write_text("hello")
    return d


def test_demo_subset_writes_outputs(tmp_path, capsys):
    out = tmp_path / "o"
    argv = ["match", "--demo", "--lines", "0:480:120", "--out", str(out), "--seed", "3"]
    code, stdout, err = run(argv, capsys)
    assert code == 0, err
    assert {p.name for p in out.iterdir()} == {"disparity.npy", "disparity.png", "report.json"}
    rep = json.loads((out / "report.json").read_text())
    for key in ("mode", "seed", "width", "height", "lines", "time_s", "metrics"):
        assert key in rep
    assert rep["seed"] == 3 and rep["lines"]["count"] == 4 and rep["mode"] == "paper"
    assert set(rep["metrics"]) >= {"bad1", "bad2", "bad4", "mae", "density"}
    disp = np.load(out / "disparity.npy")
    assert disp.dtype == np.float32 and disp.shape == (480, 640)
    assert np.isfinite(disp[[0, 120, 240, 360]]).all() and np.isnan(disp[1]).all()
    assert "resized" in rep


def test_width_padded_and_map_cropped(pair, tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, err = run(["match", str(pair / "odd_left.png"), str(pair / "odd_right.png"), "--lines",
                             "100:140:20", "--mode", "segment", "--out", str(out)], capsys)
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert (rep["width"], rep["matcher_width"]) == (330, 340)
    assert rep["config"]["width"] == 340 and "padded from 330 to 340" in rep["padded"]
    assert "padded from 330 to 340" in stdout
    disp = np.load(out / "disparity.npy")
    assert disp.shape == (240, 330)
    assert np.nanmedian(np.abs(disp[100, :300] - 6)) < 1


def test_config_and_set_reach_the_matcher(tmp_path, capsys):
    conf = tmp_path / "wide.toml"
    code, text, err = run(["config", "--mode", "segment", "--set", "disp_max=127"], capsys)
    assert code == 0, err
    conf.write_text(text)
    out = tmp_path / "o"
    code, _, err = run(["match", "--config", str(conf), "--set", "sweep_step=2", "--lines", "0:2",
                        "--out", str(out)], capsys)
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert rep["config"]["disp_max"] == 127 and rep["config"]["sweep_step"] == 2
    assert rep["config"]["algorithm"] == "segment" and "wide.toml" in rep["config_source"]


def test_range_note_when_the_map_piles_up(pair, tmp_path, capsys):
    # the pair's 6 px shift with a range of 0..5: the map lies at the top of the range
    code, stdout, err = run(["match", str(pair / "left.png"), str(pair / "right.png"), "--mode", "segment",
                             "--set", "disp_max=5", "--lines", "100:140:20", "--out", str(tmp_path / "o")],
                            capsys)
    assert code == 0, err
    assert "lies at the top of the range (disp_max 5)" in stdout and "--set disp_max=" in stdout


@pytest.mark.parametrize("gt", ["gt.npy", "gt.npz", "gt.pfm", "gt16.png"])
def test_ground_truth_formats_at_native_size(pair, gt, tmp_path, capsys):
    out = tmp_path / "o"
    code, _, err = run(["match", str(pair / "left.png"), str(pair / "right.png"), "--gt", str(pair / gt),
                        "--lines", "100:140:20", "--mode", "segment", "--out", str(out)], capsys)
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert "resized" not in rep and (rep["width"], rep["height"]) == (320, 240)
    assert np.load(out / "disparity.npy").shape == (240, 320)
    assert rep["metrics"]["bad2"] < 30


def test_resize_on_request(pair, tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, err = run(["match", str(pair / "left.png"), str(pair / "right.png"), "--gt",
                             str(pair / "gt.npy"), "--resize", "640x480", "--lines", "200:280:40", "--mode",
                             "segment", "--out", str(out)], capsys)
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert rep["resized"].startswith("resized from 320x240 to 640x480")
    assert "resized from 320x240 to 640x480" in stdout  # the summary says so
    # the 6 px shift becomes 12 px at 640 wide; the segment GA finds it on most pixels
    assert rep["metrics"]["bad2"] < 30


def test_list_modes(capsys):
    code, out, _ = run(["match", "--list-modes"], capsys)
    assert code == 0 and out.split() == ["paper", "segment"]


@pytest.mark.parametrize("args,needle", [
    (["match", "nofile.png", "right.png"], "left image nofile.png: no such file"),
    (["match", "{d}/notimage.png", "{d}/right.png"], "not an image"),
    (["match", "{d}/left.png", "{d}/small.png"], "a stereo pair must have one size"),
    (["match", "{d}/left.png", "{d}/right.png", "--gt", "{d}/small.png"], "ground truth"),
    (["match", "--mode", "fast"], "unknown mode 'fast'"),
    (["match", "--lines", "10:5"], "--lines '10:5'"),
    (["match", "--lines", "a:b"], "must be integers"),
    (["match", "--lines", "0:480:0"], "STEP must be at least 1"),
    (["match", "{d}/left.png"], "give both LEFT and RIGHT"),
    (["match", "--seed", "-1"], "--seed -1"),
    (["match", "--set", "disp_mx=3"], "unknown configuration key 'disp_mx' (did you mean disp_max?)"),
    (["match", "--set", "disp_max=200"], "disparity limit 0..200 must lie in the signed 8-bit gene range"),
    (["match", "--set", "lanes=7"], "lanes 7 must divide the spacing 20"),
    (["match", "--set", "init_sweep=perhaps"], "init_sweep = 'perhaps': expected true or false"),
    (["match", "--config", "{d}/none.toml"], "configuration file"),
    (["match", "{d}/left.png", "{d}/right.png", "--set", "height=100"], "--set height=100 but the images"),
    (["match", "{d}/tiny.png", "{d}/tiny.png"], "too narrow for two control points"),
    (["match", "{d}/left.png", "{d}/right.png", "--resize", "0x5"], "--resize '0x5'"),
    (["match", "{d}/left.png", "{d}/right.png", "--calib", "{d}/none.yaml"], "none.yaml"),
])
def test_bad_input_one_line_exit_2(pair, args, needle, tmp_path, capsys):
    out = tmp_path / "never"
    argv = [a.format(d=pair) for a in args] + ["--out", str(out)]
    code, stdout, err = run(argv, capsys)
    assert code == 2
    assert needle in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    assert not out.exists()


def test_unwritable_output_folder(pair, tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code, _, err = run(["match", "--lines", "0:1", "--out", str(blocker / "sub")], capsys)
    assert code == 2 and "output folder" in err and "not a folder" in err
    assert blocker.read_text() == "x"


def test_existing_output_folder_keeps_other_files(tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "mine.txt").write_text("keep")
    code, _, err = run(["match", "--lines", "0:2", "--out", str(out)], capsys)
    assert code == 0, err
    assert (out / "mine.txt").read_text() == "keep"
    assert not [p for p in out.iterdir() if p.name.startswith(".seeing-eye-")]


def test_console_script_installed():
    exe = os.path.join(os.path.dirname(sys.executable), "seeing-eye")
    res = subprocess.run([exe, "match", "--list-modes"], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.split()[:2] == ["paper", "segment"]


def test_output_folder_replaces_its_own_subfolders(tmp_path):
    out = tmp_path / "o"
    for text in ("first", "second"):
        with output_folder(str(out)) as stage:
            os.makedirs(os.path.join(stage, "work"))
            with open(os.path.join(stage, "work", "f.txt"), "w") as f:
                f.write(text)
    assert (out / "work" / "f.txt").read_text() == "second"
