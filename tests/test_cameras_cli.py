"""The command line on a real camera's raw frames: --calib on match, and seeing-eye rectify.

The EuRoC frames are read in place from ``../shared/data/euroc_micro`` (ASL layout, 752x480 raw,
with each camera's sensor.yaml); a missing folder fails the test and says where it looked.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from cli import main
from rig import load_calibration, read_asl, vertical_offset

EUROC = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "euroc_micro"


@pytest.fixture(scope="module")
def euroc() -> Path:
    if not (EUROC / "mav0" / "cam0" / "data.csv").is_file():
        pytest.fail(f"the EuRoC frames are missing: looked for {EUROC}/mav0/cam0/data.csv")
    return EUROC


def run(argv, capsys):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_match_with_calibration_at_native_size(euroc, tmp_path, capsys):
    frame = read_asl(euroc)[10]
    out = tmp_path / "o"
    code, stdout, err = run(["match", str(frame.left), str(frame.right), "--calib", str(euroc / "mav0"),
                             "--mode", "segment", "--lines", "200:280:20", "--out", str(out)], capsys)
    assert code == 0, err
    rep = json.loads((out / "report.json").read_text())
    assert (rep["width"], rep["height"]) == (752, 480) and rep["matcher_width"] == 760
    assert rep["calibration"]["baseline_m"] == pytest.approx(0.110, abs=0.002)
    assert "rectified with" in stdout and "padded from 752 to 760" in stdout
    disp = np.load(out / "disparity.npy")
    assert disp.shape == (480, 752) and np.isfinite(disp[200]).all()


def test_rectify_command_writes_a_rectified_sequence(euroc, tmp_path, capsys):
    out = tmp_path / "rect"
    code, stdout, err = run(["rectify", str(euroc), "--calib", str(euroc / "mav0" / "cam0" / "sensor.yaml"),
                             str(euroc / "mav0" / "cam1" / "sensor.yaml"), "--out", str(out)], capsys)
    assert code == 0, err
    assert "95 pairs" in stdout or "95" in stdout
    seq = read_asl(out)
    assert len(seq) == 95
    calib = load_calibration(str(out / "calibration.yaml"))
    assert calib.baseline_m == pytest.approx(0.110, abs=0.002)
    off = vertical_offset([f.load() for f in list(seq)[::30]])
    assert off.median_px < 0.5, off
    # a second run into the same folder is refused, with --force replaced
    code, _, err = run(["rectify", str(euroc), "--calib", str(euroc / "mav0"), "--out", str(out)], capsys)
    assert code == 2 and "not empty" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(["rectify", str(euroc), "--calib", str(euroc / "mav0"), "--out", str(out), "--force"],
                       capsys)
    assert code == 0, err


@pytest.mark.parametrize("args,needle", [
    (["rectify", "{e}", "--calib", "{t}/none.yaml", "--out", "{t}/o"], "none.yaml"),
    (["rectify", "{t}", "--calib", "{e}/mav0", "--out", "{t}/o"], "mav0"),
    (["match", "{e}/mav0/cam0/sensor.yaml", "{e}/mav0/cam1/sensor.yaml", "--out", "{t}/o"], "not an image"),
])
def test_camera_errors_are_one_line(euroc, tmp_path, capsys, args, needle):
    argv = [a.format(e=euroc, t=tmp_path) for a in args]
    code, _, err = run(argv, capsys)
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err and not (tmp_path / "o").exists()
