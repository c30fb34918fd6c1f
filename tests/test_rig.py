"""The stereo rig package: calibration files, rectification of real frames, frame sequences, errors.

The EuRoC frames are read in place from ``../shared/data/euroc_micro`` (95 raw 752x480 pairs of the
ASL/ETHZ VI-sensor, radial-tangential distortion, one ``sensor.yaml`` per camera).
"""

import dataclasses
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

import rig
from rig import RigError

EUROC = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "euroc_micro"
CAM0 = EUROC / "mav0" / "cam0" / "sensor.yaml"
CAM1 = EUROC / "mav0" / "cam1" / "sensor.yaml"
K1_KEYS = "K1 (or M1, cameraMatrix1, camera_matrix1, CM1)"


@pytest.fixture(scope="module")
def euroc() -> Path:
    if not (EUROC / "mav0" / "cam0" / "data.csv").is_file():
        pytest.fail(f"the EuRoC frames are missing: looked for {EUROC}/mav0/cam0/data.csv")
    return EUROC


@pytest.fixture(scope="module")
def calib(euroc):
    return rig.load_calibration(euroc)


@pytest.fixture(scope="module")
def rectifier(calib):
    return rig.Rectifier(calib)


@pytest.fixture(scope="module")
def raw_pairs(euroc):
    """Three raw frame pairs spread over the sequence (SIFT on a pair takes about a second)."""
    sequence = rig.read_asl(euroc)
    return [sequence[i].load() for i in (0, 47, 94)]


def toy_calibration(**changes) -> rig.StereoCalibration:
    """A side-by-side rig with distortion and a small rotation, 320x240, 6 cm baseline."""
    values = dict(
        K1=[[300.0, 0, 161.5], [0, 302.0, 118.25], [0, 0, 1]], D1=[-0.21, 0.05, 1e-4, -2e-4, 0.003],
        K2=[[298.5, 0, 158.0], [0, 299.0, 121.0], [0, 0, 1]], D2=[-0.2, 0.04, 0.0, 1e-4, 0.0],
        R=cv2.Rodrigues(np.array([[0.01], [-0.02], [0.005]]))[0], T=[-0.06, 0.001, -0.0005],
        image_size=(320, 240), source="toy",
    )
    values.update(changes)
    return rig.StereoCalibration(**values)


def write_storage(path: Path, **entries) -> Path:
    """A file written by cv2.FileStorage itself, the way a calibration script would."""
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    for key, value in entries.items():
        fs.write(key, np.asarray(value, dtype=np.float64) if not isinstance(value, (str, int)) else value)
    fs.release()
    return path


def assert_same(a: rig.StereoCalibration, b: rig.StereoCalibration):
    for name in ("K1", "D1", "K2", "D2", "R", "T"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.image_size == b.image_size


def message(excinfo) -> str:
    text = str(excinfo.value)
    assert "\n" not in text, text
    return text


# ---------------------------------------------------------------------------------------- EuRoC geometry

def test_euroc_calibration_is_the_published_rig(calib):
    """Right camera 11.0 cm to the right of the left one, nearly parallel, at 752x480."""
    assert calib.image_size == (752, 480)
    assert calib.baseline_m == pytest.approx(0.1101, abs=5e-4)
    assert calib.T[0] == pytest.approx(-calib.baseline_m, abs=1e-3)
    angle = np.degrees(np.linalg.norm(cv2.Rodrigues(calib.R)[0]))
    assert 0.1 < angle < 2.0
    np.testing.assert_allclose(calib.K1[[0, 1, 0, 1], [0, 1, 2, 2]], [458.654, 457.296, 367.215, 248.375])
    np.testing.assert_allclose(calib.D2, [-0.28368365, 0.07451284, -0.00010473, -3.55590700e-05])


def test_the_three_ways_to_name_the_euroc_calibration_agree(euroc, calib):
    assert_same(rig.load_calibration(euroc / "mav0"), calib)
    assert_same(rig.load_calibration([CAM0, CAM1]), calib)
    assert_same(rig.load_calibration([CAM0.parent, CAM1.parent]), calib)


def test_rectifier_geometry(rectifier, calib):
    assert rectifier.size == (752, 480)
    assert rectifier.baseline_m == pytest.approx(calib.baseline_m, rel=1e-9)
    assert rectifier.focal_px == pytest.approx(calib.focal_px)
    assert rectifier.P1[1, 1] == rectifier.focal_px and rectifier.P2[0, 0] == rectifier.focal_px
    # CALIB_ZERO_DISPARITY: both principal points coincide, the right camera is shifted along x only
    np.testing.assert_array_equal(rectifier.P1[:, 2], rectifier.P2[:, 2])
    assert rectifier.P2[1, 3] == 0 and rectifier.P2[0, 3] < 0
    # alpha=0 keeps only valid pixels, so the focal length grows with alpha=1 shrinking the view
    assert rig.Rectifier(calib, alpha=1).focal_px < rectifier.focal_px


def test_rectification_puts_matched_features_on_one_row(rectifier, raw_pairs):
    rectified = [rectifier.rectify(left, right) for left, right in raw_pairs]
    for (left, right), (rl, rr) in zip(raw_pairs, rectified):
        assert rl.dtype == np.uint8 and rr.dtype == np.uint8
        assert rl.shape == left.shape == (480, 752) and rr.shape == right.shape
    raw = rig.vertical_offset(raw_pairs[:2])  # the contrast; SIFT is the test's cost
    after = rig.vertical_offset(rectified)
    print(f"vertical offset, median over matched SIFT features: raw {raw.median_px:.2f} px "
          f"({raw.matches} matches), rectified {after.median_px:.3f} px ({after.matches} matches)")
    assert after.matches >= 600 and raw.matches >= 400
    assert after.median_px < 0.5
    assert raw.median_px > 5.0
    assert raw.median_px > 20 * after.median_px


def test_a_slightly_wrong_calibration_fails_the_check(calib, raw_pairs):
    """The check can fail: with R off by 0.3 degrees about the x axis, rows no longer align."""
    tilt = cv2.Rodrigues(np.array([[np.radians(0.3)], [0.0], [0.0]]))[0]
    wrong = rig.Rectifier(dataclasses.replace(calib, R=tilt @ calib.R))
    offset = rig.vertical_offset([wrong.rectify(*raw_pairs[0])])
    print(f"vertical offset with R tilted by 0.3 degrees: {offset.median_px:.2f} px "
          f"({offset.matches} matches)")
    assert offset.matches >= 100
    assert offset.median_px > 1.5


def test_vertical_offset_sees_a_known_shift():
    """The measure can fail: a pair whose right image is 2.5 px lower measures 2.5 px."""
    rng = np.random.default_rng(14)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (240, 320)).astype(np.uint8), (0, 0), 1.5)
    texture = cv2.equalizeHist(texture)
    shifted = cv2.warpAffine(texture, np.float32([[1, 0, -7], [0, 1, 2.5]]), (320, 240),
                             flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
    offset = rig.vertical_offset([(texture, shifted)])
    assert offset.matches > 100
    assert offset.median_px == pytest.approx(2.5, abs=0.1)


def test_rectify_keeps_colour_and_dtype():
    rectifier = rig.Rectifier(toy_calibration())
    colour = np.full((240, 320, 3), 200, np.uint8)
    left, right = rectifier.rectify(colour, colour)
    assert left.shape == (240, 320, 3) and left.dtype == np.uint8
    assert left[120, 160].tolist() == [200, 200, 200]
    grey16 = np.full((240, 320), 4000, np.uint16)
    assert rectifier.rectify(grey16, grey16)[1].dtype == np.uint16


# ---------------------------------------------------------------------------------------- files

@pytest.mark.parametrize("suffix", [".yaml", ".yml", ".xml", ".json"])
def test_save_then_load_gives_the_same_matrices(tmp_path, calib, suffix):
    path = rig.save_opencv(calib, tmp_path / f"stereo{suffix}")
    again = rig.load_calibration(path)
    assert_same(again, calib)
    assert again.source == str(path)
    assert again.focal_px == calib.focal_px


def test_xml_is_an_opencv_storage(tmp_path):
    path = rig.save_opencv(toy_calibration(), tmp_path / "stereo.xml")
    assert path.read_text().startswith('<?xml version="1.0"?>\n<opencv_storage>')
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("K2").mat(), toy_calibration().K2)
    fs.release()


def test_opencv_file_with_other_key_names_and_millimetres(tmp_path):
    toy = toy_calibration()
    path = write_storage(tmp_path / "calib.yml", M1=toy.K1, distCoeffs1=toy.D1.reshape(1, -1), M2=toy.K2,
                         distCoeffs2=toy.D2.reshape(1, -1), R=cv2.Rodrigues(toy.R)[0], T=toy.T * 1000,
                         T_unit="mm", image_width=320, image_height=240, Q=np.eye(4))
    read = rig.load_calibration(path)
    np.testing.assert_allclose(read.T, toy.T, rtol=1e-12)
    np.testing.assert_allclose(read.R, toy.R, atol=1e-12)
    np.testing.assert_array_equal(read.K1, toy.K1)
    assert read.image_size == (320, 240)


def test_opencv_xml_with_image_size_matrix(tmp_path):
    toy = toy_calibration()
    path = write_storage(tmp_path / "calib.xml", K1=toy.K1, D1=toy.D1, K2=toy.K2, D2=toy.D2, R=toy.R,
                         T=toy.T, imageSize=np.array([[320], [240]]))
    assert_same(rig.load_calibration(path), toy)


# ---------------------------------------------------------------------------------------- errors

def test_missing_file(tmp_path):
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(tmp_path / "nope.yaml")
    assert message(excinfo) == f"{tmp_path / 'nope.yaml'}: no such file"


def test_yaml_without_k1(tmp_path):
    toy = toy_calibration()
    path = write_storage(tmp_path / "calib.yaml", D1=toy.D1, K2=toy.K2, D2=toy.D2, R=toy.R, T=toy.T,
                         image_size=np.array([320, 240]))
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(path)
    assert message(excinfo) == f"{path}: missing key {K1_KEYS}"


def test_sensor_yaml_with_another_distortion_model(tmp_path, euroc):
    for cam in ("cam0", "cam1"):
        (tmp_path / cam).mkdir()
        shutil.copy(EUROC / "mav0" / cam / "sensor.yaml", tmp_path / cam)
    cam1 = tmp_path / "cam1" / "sensor.yaml"
    cam1.write_text(cam1.read_text().replace("radial-tangential", "equidistant"))
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(tmp_path)
    assert message(excinfo) == (f"{cam1}: distortion_model 'equidistant' is not supported "
                                "(radial-tangential or radtan)")


def test_image_of_the_wrong_size(rectifier, calib):
    good = np.zeros((480, 752), np.uint8)
    with pytest.raises(RigError) as excinfo:
        rectifier.rectify(np.zeros((480, 640), np.uint8), good, left_name="left/0001.png")
    assert message(excinfo) == (f"left/0001.png: 640x480 pixels, but the calibration {calib.source} "
                                "is for 752x480")
    with pytest.raises(RigError, match=r"^right image: 752x479 pixels"):
        rectifier.rectify(good, good[:-1])


@pytest.mark.parametrize("text, expected", [
    ("%YAML:1.0\nK1: [1, 2\n  foo: : :\n",
     "not an OpenCV YAML/XML file (line 3: Missing , between the elements)"),
    ("", "empty file"),
    ("just words", "not an OpenCV YAML/XML file (line 1: Only collections as YAML streams are supported"),
    ("- 1\n- 2\n", "not an OpenCV YAML/XML file (no top-level map of keys)"),
    ("K1: hello\n", "K1: numbers are expected, got text"),
])
def test_unreadable_or_malformed_files(tmp_path, text, expected):
    path = tmp_path / "calib.yaml"
    path.write_text(text)
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(path)
    assert message(excinfo).startswith(f"{path}: {expected}")


def test_binary_file(tmp_path):
    path = tmp_path / "calib.yaml"
    path.write_bytes(b"\x89PNG\r\n\x1a\n\xff\xfe")
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(path)
    assert message(excinfo) == f"{path}: not a text file (an OpenCV YAML/XML calibration is expected)"


def test_wrong_shapes_and_values(tmp_path):
    toy = toy_calibration()
    base = dict(K1=toy.K1, D1=toy.D1, K2=toy.K2, D2=toy.D2, R=toy.R, T=toy.T, image_size=np.array([320, 240]))
    cases = [
        (dict(K1=np.ones((2, 3))), "K1 must be a 3x3 matrix, got shape (2, 3)"),
        (dict(K2=np.diag([300.0, -300.0, 1.0])), "K2 is not a camera matrix [[fx 0 cx] [0 fy cy] [0 0 1]] "
                                                 "with fx, fy > 0"),
        (dict(D2=np.zeros(3)), "D2 must hold 4, 5, 8, 12 or 14 coefficients, got 3"),
        (dict(R=toy.R * 2), "R is not a rotation matrix"),
        (dict(T=np.zeros(3)), "T is zero: the two cameras are at the same place"),
        (dict(T=toy.T * 1000), "T gives a 60.0104 m baseline; if T is in millimetres, add 'T_unit: mm'"),
        (dict(image_size=np.array([320, 0])), "image_size must be two positive integers (width, height), "
                                              "got [320.0, 0.0]"),
        (dict(image_size=None), "missing key image_size (or imageSize, width + height, "
                                "image_width + image_height, imageWidth + imageHeight)"),
        (dict(T_unit="inch"), "T_unit must be one of m, cm, mm, not 'inch'"),
    ]
    for change, expected in cases:
        entries = {k: v for k, v in {**base, **change}.items() if v is not None}
        path = write_storage(tmp_path / "calib.yaml", **entries)
        with pytest.raises(RigError) as excinfo:
            rig.load_calibration(path)
        assert message(excinfo) == f"{path}: {expected}"


def test_sensor_files_given_wrongly(tmp_path, euroc):
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(CAM0)
    assert message(excinfo).startswith(f"{CAM0}: one camera's sensor.yaml; give both")
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration(tmp_path)
    assert message(excinfo).startswith(f"{tmp_path}: folder without cam0/sensor.yaml")
    with pytest.raises(RigError, match="give one file or folder, or two sensor.yaml files, not 3 paths"):
        rig.load_calibration([CAM0, CAM1, CAM0])
    bad = tmp_path / "sensor.yaml"
    bad.write_text(CAM1.read_text().replace("resolution: [752, 480]", "resolution: [640, 480]"))
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration([CAM0, bad])
    assert message(excinfo) == f"{CAM0} and {bad}: resolutions differ (752x480 and 640x480)"
    bad.write_text(CAM1.read_text().replace("intrinsics: [457.587, ", "intrinsics: ["))
    with pytest.raises(RigError) as excinfo:
        rig.load_calibration([CAM0, bad])
    assert message(excinfo) == f"{bad}: intrinsics must be [fu, fv, cu, cv], got 3 numbers"


def test_swapped_cameras_are_refused(euroc):
    """Left and right exchanged: the second camera is on the left, disparities would be negative."""
    with pytest.raises(RigError) as excinfo:
        rig.Rectifier(rig.load_calibration([CAM1, CAM0]))
    assert message(excinfo) == f"{CAM1} + {CAM0}: the second camera is left of the first; swap left and right"


def test_vertical_rig_is_refused():
    with pytest.raises(RigError, match="^toy: the cameras are one above the other"):
        rig.Rectifier(toy_calibration(T=[0.0, -0.06, 0.0]))
    with pytest.raises(RigError, match=r"^toy: alpha must be -1 or between 0 and 1, not 2"):
        rig.Rectifier(toy_calibration(), alpha=2)


# ---------------------------------------------------------------------------------------- sequences

def test_euroc_sequence_pairs_frames_by_timestamp(euroc):
    sequence = rig.load_sequence(euroc)
    assert len(sequence) == 95
    # cam1/data.csv lists 4 frames after cam0's last one
    assert (sequence.unmatched_left, sequence.unmatched_right) == (0, 4)
    assert sequence.summary() == f"{euroc}: 95 stereo pairs, 0 left and 4 right frames unmatched"
    stamps = [frame.timestamp_ns for frame in sequence]
    assert stamps == sorted(set(stamps))
    for frame in sequence:
        assert frame.left.name == frame.right.name == f"{frame.timestamp_ns}.png"
        assert frame.left.parent.parent.name == "cam0" and frame.right.parent.parent.name == "cam1"
    assert np.all(np.diff(stamps) == pytest.approx(50e6, abs=1e3))
    assert len(rig.read_asl(euroc / "mav0")) == 95


def make_asl(root: Path, left_stamps, right_stamps) -> Path:
    for cam, stamps in (("cam0", left_stamps), ("cam1", right_stamps)):
        (root / "mav0" / cam / "data").mkdir(parents=True)
        lines = ["#timestamp [ns],filename"] + [f"{t},{t}.png" for t in stamps]
        (root / "mav0" / cam / "data.csv").write_text("\n".join(lines) + "\n")
        for t in stamps:
            cv2.imwrite(str(root / "mav0" / cam / "data" / f"{t}.png"), np.full((4, 6), t % 256, np.uint8))
    return root


def test_timestamp_tolerance(tmp_path):
    left = [1_000_000_000 + 50_000_000 * i for i in range(6)]
    right = [t + 300_000 for t in left[1:]] + [left[-1] + 25_000_000]
    root = make_asl(tmp_path, left, right)
    sequence = rig.read_asl(root)
    assert [f.timestamp_ns for f in sequence] == left[1:]
    assert [f.right.name for f in sequence] == [f"{t}.png" for t in right[:-1]]
    assert (sequence.unmatched_left, sequence.unmatched_right) == (1, 1)
    left_image, right_image = sequence[0].load()
    assert left_image.shape == (4, 6)
    assert left_image[0, 0] == left[1] % 256 and right_image[0, 0] == right[0] % 256
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(root, tolerance_ns=100_000)
    assert message(excinfo) == f"{root}: no cam0 and cam1 frames within 100000 ns of each other"


def test_asl_errors(tmp_path):
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(tmp_path / "none")
    assert message(excinfo) == f"{tmp_path / 'none'}: no such folder"
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(tmp_path)
    assert message(excinfo) == f"{tmp_path}: not an ASL/EuRoC dataset (no mav0/cam0 and mav0/cam1 folders)"
    root = make_asl(tmp_path / "a", [10, 20, 30], [10, 20, 30])
    csv = root / "mav0" / "cam1" / "data.csv"
    missing = root / "mav0" / "cam1" / "data" / "20.png"
    missing.unlink()
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(root)
    assert message(excinfo) == f"{missing}: listed in cam1/data.csv but missing"
    csv.write_text("#timestamp [ns],filename\n10,10.png\n20;20.png\n")
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(root)
    assert message(excinfo) == f"{csv} line 3: expected 'timestamp [ns],filename', got '20;20.png'"
    csv.write_text("#timestamp [ns],filename\n10,10.png\n10,30.png\n")
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(root)
    assert message(excinfo) == f"{csv} line 3: timestamp 10 already on line 2"
    csv.unlink()
    with pytest.raises(RigError) as excinfo:
        rig.read_asl(root)
    assert message(excinfo) == f"{csv}: no such file"


def test_two_folders(tmp_path):
    left, right = tmp_path / "left", tmp_path / "right"
    left.mkdir()
    right.mkdir()
    for i in (1, 2, 10):
        cv2.imwrite(str(left / f"frame{i}.png"), np.zeros((4, 4), np.uint8))
        cv2.imwrite(str(right / f"right_{i:03d}.png"), np.zeros((4, 4), np.uint8))
    (left / "notes.txt").write_text("not an image")
    sequence = rig.load_sequence([left, right])
    assert [(f.left.name, f.right.name) for f in sequence] == [
        ("frame1.png", "right_001.png"), ("frame2.png", "right_002.png"), ("frame10.png", "right_010.png")]
    assert sequence[0].timestamp_ns is None and sequence[2].name == "frame10"
    # shared names pair by name; the rest is counted
    for i in (1, 2):
        cv2.imwrite(str(right / f"frame{i}.png"), np.zeros((4, 4), np.uint8))
    sequence = rig.read_folders(left, right)
    assert [f.right.name for f in sequence] == ["frame1.png", "frame2.png"]
    assert (sequence.unmatched_left, sequence.unmatched_right) == (1, 3)
    (right / "right_010.png").unlink()
    for i in (1, 2):
        (right / f"frame{i}.png").unlink()
    with pytest.raises(RigError) as excinfo:
        rig.read_folders(left, right)
    assert message(excinfo) == (f"{left} + {right}: 3 left and 2 right images, and no file name in common "
                                "to pair them by")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(RigError, match=r"empty: no images \(\.png"):
        rig.read_folders(left, empty)


def test_unreadable_image(tmp_path):
    path = tmp_path / "broken.png"
    path.write_bytes(b"\x89PNG\r\n\x1a\n truncated")
    with pytest.raises(RigError) as excinfo:
        rig.load_image(path)
    assert message(excinfo) == f"{path}: not an image OpenCV can decode"
    with pytest.raises(RigError) as excinfo:
        rig.load_image(tmp_path / "gone.png")
    assert message(excinfo) == f"{tmp_path / 'gone.png'}: no such image"


# ---------------------------------------------------------------------------------------- rectified output

def test_rectified_calibration_needs_no_more_rectification(rectifier, raw_pairs):
    again = rig.Rectifier(rectifier.rectified_calibration())
    assert again.focal_px == pytest.approx(rectifier.focal_px, rel=1e-6)
    assert again.baseline_m == pytest.approx(rectifier.baseline_m, rel=1e-12)
    assert again.principal_point == pytest.approx(rectifier.principal_point, abs=1e-4)
    left, right = rectifier.rectify(*raw_pairs[1])
    twice = again.rectify(left, right)
    assert np.abs(twice[0].astype(int) - left).max() <= 1 and np.abs(twice[1].astype(int) - right).max() <= 1


def test_sensor_pair_round_trip(tmp_path, calib):
    rig.save_sensor_pair(calib, tmp_path / "cam0.yaml", tmp_path / "cam1.yaml")
    again = rig.load_calibration([tmp_path / "cam0.yaml", tmp_path / "cam1.yaml"])
    for name in ("K1", "D1", "K2", "D2", "T"):
        np.testing.assert_allclose(getattr(again, name), getattr(calib, name), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(again.R, calib.R, atol=1e-14)
    with pytest.raises(RigError, match="^toy: a sensor.yaml holds k1 k2 p1 p2 only, and cam0 has more$"):
        rig.save_sensor_pair(toy_calibration(), tmp_path / "a.yaml", tmp_path / "b.yaml")


def test_write_rectified_asl(tmp_path, euroc, rectifier):
    full = rig.read_asl(euroc)
    short = rig.StereoSequence(full.frames[:3], source="first three")
    out = rig.write_rectified(short, rectifier, tmp_path / "rectified")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rectified"]
    again = rig.read_asl(out)
    assert [f.timestamp_ns for f in again] == [f.timestamp_ns for f in short]
    left, right = again[2].load()
    expected = rectifier.rectify(*short[2].load())
    np.testing.assert_array_equal(left, expected[0])
    np.testing.assert_array_equal(right, expected[1])
    for calib in (rig.load_calibration(out), rig.load_calibration(out / "calibration.yaml")):
        assert calib.focal_px == pytest.approx(rectifier.focal_px, rel=1e-6)
        assert calib.baseline_m == pytest.approx(rectifier.baseline_m, rel=1e-12)
        assert np.all(calib.D1 == 0) and np.all(calib.R == np.eye(3))
    with pytest.raises(RigError) as excinfo:
        rig.write_rectified(short, rectifier, out)
    assert message(excinfo) == f"{out}: exists and is not empty; choose another output folder"
    rig.write_rectified(rig.StereoSequence(full.frames[3:4]), rectifier, out, overwrite=True)
    assert len(rig.read_asl(out)) == 1
    (out / "notes.txt").write_text("mine")
    with pytest.raises(RigError, match="holds files this did not write"):
        rig.write_rectified(short, rectifier, out, overwrite=True)


def test_write_rectified_leaves_nothing_on_a_bad_frame(tmp_path, rectifier, raw_pairs):
    left, right = tmp_path / "l", tmp_path / "r"
    left.mkdir()
    right.mkdir()
    for i, (a, b) in enumerate(raw_pairs):
        cv2.imwrite(str(left / f"{i}.png"), a)
        cv2.imwrite(str(right / f"{i}.png"), b if i < 2 else b[:, :640])
    with pytest.raises(RigError) as excinfo:
        rig.write_rectified(rig.read_folders(left, right), rectifier, tmp_path / "out")
    assert message(excinfo).startswith(f"{right / '2.png'}: 640x480 pixels, but the calibration")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["l", "r"]
    cv2.imwrite(str(right / "2.png"), raw_pairs[2][1])
    out = rig.write_rectified(rig.read_folders(left, right), rectifier, tmp_path / "out")
    assert sorted(p.name for p in out.iterdir()) == ["calibration.yaml", "left", "right"]
    assert len(rig.read_folders(out / "left", out / "right")) == 3
