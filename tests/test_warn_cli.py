"""``seeing-eye warn``: outputs on small rendered scenes, and refusals of bad input (exit 2, one line,
no output left behind)."""

import argparse
import json
import os
import shutil
import wave

import cv2
import numpy as np
import pytest

from cli import main
from cli.common import rectifier_from
from cli.warn import _camera
from warner.camera import Camera
from warner.scenes import make_scene, write_sequence

SMALL = Camera().scaled(160, 120)


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """Eight 160x120 frames of the bin scene, as a user would have them on disk."""
    d = tmp_path_factory.mktemp("seq")
    sc = make_scene("bin", seed=4, fps=10, camera=SMALL, duration_s=0.7)
    write_sequence(sc, str(d))
    return d


@pytest.fixture(autouse=True)
def quiet(monkeypatch):
    monkeypatch.setenv("SEEING_EYE_PROGRESS", "0")


def check_outputs(out: os.PathLike, n: int):
    names = {p.name for p in out.iterdir()}
    assert {"warnings.json", "warnings.wav", "strip.png"} <= names
    assert names & {"annotated.mp4", "annotated.gif"}
    doc = json.loads((out / "warnings.json").read_text())
    assert len(doc["frames"]) == n and doc["camera"]["focal_px"] == pytest.approx(125.0)
    for fr in doc["frames"]:
        assert set(fr["channels"]) == {"left", "right"}
        assert {"rate_hz", "intensity", "taps", "kind"} <= set(fr["channels"]["left"])
        for ob in fr["obstacles"]:
            assert {"bearing_deg", "side", "distance_m", "tti_s", "kind", "in_path", "warned"} <= set(ob)
            assert ob["kind"] in ("obstacle", "overhang", "drop-off")
    with wave.open(str(out / "warnings.wav")) as w:
        assert w.getnchannels() == 2 and w.getnframes() == pytest.approx(16000 * n / doc["fps"], abs=2)
    return doc


def test_folders_with_the_golden_matcher(frames, tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, err = run(["warn", "--left", str(frames / "left"), "--right", str(frames / "right"),
                             "--matcher", "segment", "--line-step", "8", "--out", str(out)], capsys)
    assert code == 0, err
    doc = check_outputs(out, 8)
    assert doc["matcher"] == "segment" and doc["line_step"] == 8
    assert json.loads(stdout.splitlines()[0])["frames"] == 8


def test_video_input_and_camera_options(frames, tmp_path, capsys):
    vids = {}
    for side in ("left", "right"):
        path = tmp_path / f"{side}.avi"
        w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10, (160, 120))
        for f in sorted((frames / side).iterdir()):
            w.write(cv2.imread(str(f)))
        w.release()
        vids[side] = path
    out = tmp_path / "o"
    code, _, err = run(["warn", "--left", str(vids["left"]), "--right", str(vids["right"]), "--matcher", "bm",
                        "--focal-px", "125", "--baseline-m", "0.06", "--camera-height-m", "1.6", "--out",
                        str(out)], capsys)
    assert code == 0, err
    doc = check_outputs(out, 8)
    assert doc["fps"] == pytest.approx(10.0)


def test_scene_with_truth(tmp_path, capsys):
    out = tmp_path / "o"
    code, stdout, err = run(["warn", "--scene", "step", "--size", "160x120", "--max-frames", "6", "--matcher",
                             "bm", "--out", str(out)], capsys)
    assert code == 0, err
    doc = check_outputs(out, 6)
    assert doc["evaluation"]["summary"]["hazards"][0]["name"] == "stair down"
    assert (out / "frames" / "left" / "0005.png").exists() and (out / "frames" / "truth.json").exists()


def test_evaluate_small(tmp_path, capsys):
    out = tmp_path / "e"
    code, stdout, err = run(["warn", "--evaluate", "--matcher", "truth", "--eval-scenes", "bin",
                             "--eval-fps", "10", "--max-frames", "5", "--line-step", "16", "--cache", "",
                             "--out", str(out)], capsys)
    assert code == 0, err
    assert "| truth | robust | 10 |" in stdout and "| truth | paper | 10 |" in stdout
    rows = json.loads((out / "evaluation.json").read_text())
    assert {r["rule"] for r in rows} == {"robust", "paper", "percentile"}
    assert "in-path warned >= 2 s" in (out / "evaluation.md").read_text()


def test_evaluate_runs_only_the_named_matcher(tmp_path, capsys):
    """``--matcher segment`` with --evaluate means segment alone, not the default pair."""
    out = tmp_path / "e"
    code, stdout, err = run(["warn", "--evaluate", "--matcher", "segment", "--eval-scenes", "bin",
                             "--eval-fps", "10", "--max-frames", "2", "--line-step", "48", "--cache", "",
                             "--out", str(out)], capsys)
    assert code == 0, err
    rows = json.loads((out / "evaluation.json").read_text())
    assert {r["matcher"] for r in rows} == {"segment"}, stdout


def test_two_runs_fill_one_cache_without_sharing_a_file(tmp_path):
    """Two evaluations writing the same cache file at once (two ``warn --evaluate`` runs with one
    ``--cache``): each writes a temporary file of its own, so neither fails and the file is whole.
    With one temporary name for both, one run's rename found the file gone."""
    import threading

    from warner.evaluate import _save_npz

    path = str(tmp_path / "disp-x.npz")
    errors = []

    def write(k):
        try:
            for _ in range(40):
                _save_npz(path, disparity=np.full((50, 64), k, np.float16), seconds=float(k))
        except Exception as exc:  # pragma: no cover - the failure this test is for
            errors.append(exc)

    threads = [threading.Thread(target=write, args=(k,)) for k in (1, 2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    with np.load(path) as z:
        assert z["disparity"].shape == (50, 64) and float(z["seconds"]) in (1.0, 2.0)
        assert (z["disparity"] == z["seconds"]).all()   # one writer's file, whole
    assert os.listdir(tmp_path) == ["disp-x.npz"]       # no temporary file left


def test_maps_are_the_same_computed_or_read_from_the_cache(tmp_path):
    """The run that fills ``--cache`` and a later one that reads it score the same maps (the cache
    keeps float16; the first run had used its float32 maps, so the two could warn differently)."""
    from warner.evaluate import disparity_maps, load_sequence

    seq = load_sequence("bin", 1, 10.0, 48, None, max_frames=2)
    fresh, _ = disparity_maps(seq, "segment", str(tmp_path))
    cached, _ = disparity_maps(seq, "segment", str(tmp_path))
    uncached, _ = disparity_maps(seq, "segment", None)
    assert np.isfinite(fresh).any()
    np.testing.assert_array_equal(fresh, cached)
    np.testing.assert_array_equal(fresh, uncached)


def refused(argv, capsys, out, fragment):
    code, _, err = run(argv + ["--out", str(out)], capsys)
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("seeing-eye warn: error: ") and fragment in lines[0], err
    assert not out.exists()


def test_mismatched_frame_counts(frames, tmp_path, capsys):
    short = tmp_path / "short"
    shutil.copytree(frames / "right", short)
    (short / "0007.png").unlink()
    refused(["warn", "--left", str(frames / "left"), "--right", str(short)], capsys, tmp_path / "o",
            "left has 8 frames but right has 7")


def test_missing_and_unreadable_frames(frames, tmp_path, capsys):
    refused(["warn", "--left", str(tmp_path / "nope"), "--right", str(frames / "right")], capsys,
            tmp_path / "o", "no such file or folder")
    bad = tmp_path / "bad"
    shutil.copytree(frames / "left", bad)
    (bad / "0003.png").write_text("not a picture")
    refused(["warn", "--left", str(bad), "--right", str(frames / "right"), "--matcher", "bm"], capsys,
            tmp_path / "o", "0003.png: not an image OpenCV can read")
    empty = tmp_path / "empty"
    empty.mkdir()
    refused(["warn", "--left", str(empty), "--right", str(frames / "right")], capsys, tmp_path / "o",
            "no image files")


@pytest.mark.parametrize("opts, fragment", [
    (["--focal-px", "-500"], "--focal-px -500.0: must be a positive number"),
    (["--baseline-m", "0"], "--baseline-m 0.0: must be a positive number"),
    (["--camera-height-m", "nan"], "--camera-height-m nan: must be a positive number"),
    (["--horizon-row", "-5000"], "camera: horizon row -5000.0 implies a pitch of"),
    (["--fps", "0"], "--fps 0.0: must be 1 .. 240 frames per second"),
    (["--matcher", "magic"], "--matcher 'magic': choose one of"),
])
def test_impossible_parameters(frames, tmp_path, capsys, opts, fragment):
    refused(["warn", "--left", str(frames / "left"), "--right", str(frames / "right")] + opts, capsys,
            tmp_path / "o", fragment)


def test_input_modes_are_exclusive(frames, tmp_path, capsys):
    refused(["warn", "--scene", "bin", "--left", str(frames / "left")], capsys, tmp_path / "o",
            "give --left and --right, or --asl FOLDER, or --scene NAME, or --evaluate")
    refused(["warn", "--scene", "garden"], capsys, tmp_path / "o", "--scene 'garden': choose one of")
    refused(["warn", "--scene", "bin", "--size", "150x100"], capsys, tmp_path / "o", "multiple of 20")


def test_different_sizes_refused(frames, tmp_path, capsys):
    big = tmp_path / "big"
    shutil.copytree(frames / "right", big)
    img = cv2.imread(str(big / "0002.png"))
    cv2.imwrite(str(big / "0002.png"), cv2.resize(img, (200, 120)))
    refused(["warn", "--left", str(frames / "left"), "--right", str(big), "--matcher", "bm"], capsys,
            tmp_path / "o", "frame 2: left is 160x120 but right is 200x120")


def test_too_narrow_for_the_matcher(tmp_path, capsys):
    for side in ("l", "r"):
        (tmp_path / side).mkdir()
        cv2.imwrite(str(tmp_path / side / "0.png"), np.full((30, 30), 128, np.uint8))
    refused(["warn", "--left", str(tmp_path / "l"), "--right", str(tmp_path / "r")], capsys, tmp_path / "o",
            "frames are 30 pixels wide")


def test_nothing_left_in_an_existing_folder(frames, tmp_path, capsys):
    out = tmp_path / "o"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    bad = tmp_path / "bad"
    shutil.copytree(frames / "left", bad)
    (bad / "0006.png").write_bytes(b"\x89PNG broken")
    code, _, err = run(["warn", "--left", str(bad), "--right", str(frames / "right"), "--matcher", "bm",
                        "--out", str(out)], capsys)
    assert code == 2 and "0006.png" in err
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_configuration_reaches_the_warner_and_the_range_note(tmp_path, capsys):
    """--set reaches the golden matcher of warn (recorded in warnings.json), and a range too small for
    the scene is named in one line with a wider suggestion."""
    out = tmp_path / "o"
    code, stdout, err = run(["warn", "--scene", "bin", "--size", "320x240", "--max-frames", "3",
                             "--line-step", "8", "--set", "disp_max=3", "--out", str(out)], capsys)
    assert code == 0, err
    doc = json.loads((out / "warnings.json").read_text())
    assert doc["config"]["disp_max"] == 3 and "--set disp_max=3" in doc["config_source"]
    assert "lies at the top of the range (disp_max 3)" in stdout and doc["notes"]


EUROC = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "..", "shared", "data",
                     "euroc_micro")


def test_rectified_principal_point_reaches_the_warners_camera(tmp_path, capsys):
    """--calib: the rectified principal point (EuRoC: 11 px right of and 17 px below the centre) is
    the warner's, moved by the columns the golden matcher crops (one source: the rectifier)."""
    args = argparse.Namespace(focal_px=None, baseline_m=None, camera_height_m=None, horizon_row=None,
                              principal=(364.44, 256.95))
    cam = _camera(args, 740, 480, 6)
    assert (cam.cx, cam.cy) == (pytest.approx(358.44), pytest.approx(256.95))
    args.principal = None
    assert _camera(args, 740, 480, 6).cx == pytest.approx(369.5)
    if not os.path.isdir(EUROC):
        pytest.fail(f"the EuRoC frames are missing: {EUROC}")
    out = tmp_path / "w"
    code, _, err = run(["warn", "--asl", EUROC, "--calib", os.path.join(EUROC, "mav0"), "--matcher", "bm",
                        "--max-frames", "3", "--out", str(out)], capsys)
    assert code == 0, err
    doc = json.loads((out / "warnings.json").read_text())
    px, py = rectifier_from([os.path.join(EUROC, "mav0")]).principal_point
    assert (doc["camera"]["cx_px"], doc["camera"]["cy_px"]) == (pytest.approx(px, abs=1e-3),
                                                                pytest.approx(py, abs=1e-3))
    assert doc["input"]["calibration"]["principal_point_px"] == [pytest.approx(px, abs=1e-3),
                                                                 pytest.approx(py, abs=1e-3)]
    assert all("ground" in fr for fr in doc["frames"])
