"""warner.scenes: the textures are there offline, the ground truth is exact, the tracks are right."""

import json
import math

import numpy as np
import pytest

from warner.camera import Camera
from warner.obstacles import match_confidence
from warner.scenes import (
    HEAD_MOTIONS,
    SCENES,
    TEXTURES,
    head_truth,
    make_scene,
    render,
    texture,
    truth,
    write_sequence,
)

SMALL = Camera().scaled(160, 120)


@pytest.mark.parametrize("name", TEXTURES)
def test_textures_ship_with_scikit_image(name):
    pyr = texture(name)
    assert pyr[0].shape == (512, 512) and pyr[0].dtype == np.float32
    assert float(pyr[0].std()) > 0.04 and len(pyr) >= 6


def steady(name, **kw):
    """A scene without head motion, so the nominal camera model is exact."""
    return make_scene(name, seed=3, camera=SMALL, bob_m=0.0, pitch_jitter_deg=0.0, yaw_jitter_deg=0.0, **kw)


def test_floor_disparity_is_exact():
    sc = steady("corridor")
    fr = render(sc, 0)
    floor = fr.ids == 0
    rows = np.nonzero(floor)[0]
    assert floor.sum() > 1000
    assert np.allclose(fr.disparity[floor], SMALL.floor_disparity(rows), atol=1e-3)


def test_images_agree_at_the_true_disparity():
    """Shifting the right image by the exact disparity reproduces the left one (up to the noise,
    the brightness difference and occlusions)."""
    sc = steady("bin")
    fr = render(sc, 10)
    ncc = match_confidence(fr.left, fr.right, np.where(fr.disparity > 0, fr.disparity, np.nan))
    ncc_wrong = match_confidence(fr.left, fr.right, np.where(fr.disparity > 0, fr.disparity + 3, np.nan))
    assert np.median(ncc[fr.disparity > 0]) > 0.8
    assert np.median(ncc_wrong[fr.disparity > 0]) < 0.5
    # the cameras differ in brightness: the right one has the scene's gain
    assert sc.gain_right < 0.96 and sc.offset_right > 3
    assert float(fr.right.std()) / float(fr.left.std()) == pytest.approx(sc.gain_right, abs=0.08)


def test_render_is_deterministic_and_rows_agree():
    sc = make_scene("branch", seed=5, camera=SMALL)
    a, b = render(sc, 4), render(sc, 4, rows=np.arange(0, 120, 4))
    assert np.array_equal(a.disparity[::4], b.disparity) and np.array_equal(a.ids[::4], b.ids)
    c = render(make_scene("branch", seed=5, camera=SMALL), 4)
    assert np.array_equal(a.left, c.left) and np.array_equal(a.right, c.right)


@pytest.mark.parametrize("name", sorted(SCENES))
def test_hazard_tracks(name):
    sc = make_scene(name, seed=7, fps=10, camera=SMALL)
    first, last = truth(sc, 0), truth(sc, sc.n_frames - 1)
    inpath = [k for k, h in enumerate(first) if h["in_path"]]
    if name == "corridor":
        assert inpath == [] and sc.duration_s == 20.0
        return
    if name == "doorway":  # passed through: nothing in the path, the walk ends beyond the door
        assert inpath == [] and sc.duration_s > 6.0 / 1.2
        return
    (k,) = inpath
    assert first[k]["tti_s"] > 4.5 and last[k]["tti_s"] == pytest.approx(0.5, abs=0.11)
    d0, d1 = first[k]["distance_m"], truth(sc, 10)[k]["distance_m"]
    assert d0 - d1 == pytest.approx(1.2, abs=1e-6)  # 1.2 m/s for 1 s
    assert first[k]["kind"] == {"bin": "obstacle", "wall": "obstacle", "branch": "overhang",
                                "step": "drop-off", "person": "obstacle"}[name]


def test_hazard_is_seen_where_the_ids_say():
    sc = make_scene("bin", seed=2, camera=SMALL)
    fr = render(sc, sc.n_frames // 2)
    (bin_,) = [h for h in truth(sc, sc.n_frames // 2, fr.ids) if h["name"] == "bin"]
    assert bin_["visible_px"] > 50
    # the bin's pixels are nearer than the floor behind it
    assert fr.disparity[fr.ids == 10].mean() > SMALL.floor_disparity(np.nonzero(fr.ids == 10)[0].max())


def test_thirty_fps_is_the_same_walk():
    a, b = make_scene("step", seed=1, fps=10, camera=SMALL), make_scene("step", seed=1, fps=30, camera=SMALL)
    assert b.n_frames >= 3 * (a.n_frames - 1)
    assert truth(a, 5)[-1]["distance_m"] == pytest.approx(truth(b, 15)[-1]["distance_m"])


def test_write_sequence(tmp_path):
    sc = make_scene("wall", seed=1, camera=SMALL, duration_s=0.3)
    meta = write_sequence(sc, str(tmp_path))
    names = sorted(p.name for p in (tmp_path / "left").iterdir())
    assert names == ["0000.png", "0001.png", "0002.png", "0003.png"]
    doc = json.loads((tmp_path / "truth.json").read_text())
    assert doc["scene"]["name"] == "wall" and len(doc["frames"]) == 4 == len(meta["frames"])
    with np.load(tmp_path / "truth" / "0002.npz") as z:
        assert z["disparity"].shape == (120, 160) and z["ids"].dtype == np.int32


def test_bad_scene_refused():
    with pytest.raises(ValueError, match="unknown scene 'moon'"):
        make_scene("moon")
    with pytest.raises(ValueError, match="fps must be positive"):
        make_scene("bin", fps=0)
    assert math.isfinite(make_scene("bin").duration_s)


@pytest.mark.parametrize("head", sorted(HEAD_MOTIONS))
def test_head_motions_move_the_floor_as_the_camera_model_says(head):
    """With any head motion the rendered floor is exactly the floor plane of the camera at the
    frame's true pose (head_truth): pitch, roll and height."""
    import dataclasses

    sc = make_scene("corridor", seed=4, camera=SMALL, head=head)
    for k in (0, 3):
        fr = render(sc, k, images=False)
        ht = head_truth(sc, k)
        cam = dataclasses.replace(SMALL, horizon_row=ht["horizon_row"], roll_deg=ht["roll_deg"],
                                  height_m=ht["height_m"])
        rr, cc = np.nonzero(fr.ids == 0)
        assert len(rr) > 1000
        assert np.allclose(fr.disparity[rr, cc], cam.floor_disparity(rr, cc), atol=1e-3)
    lo, hi = {"level": (-1, 1), "pitched": (2, 21), "bobbing": (5, 15), "rolled": (4, 16)}[head]
    pitches = [head_truth(sc, k)["pitch_deg"] for k in range(10)]
    assert lo <= min(pitches) and max(pitches) <= hi
    if head == "rolled":
        assert 1.0 <= abs(head_truth(sc, 0)["roll_deg"]) <= 6.0
    if head == "bobbing":
        assert max(pitches) - min(pitches) > 5.0 and sc.bob_m == 0.03


def test_new_scenes_keep_the_old_ones():
    """Adding scenes does not change the others: each draws from its own stream."""
    sc = make_scene("wall", seed=3)
    assert sc.description.startswith("wall on the")
    assert make_scene("wall", seed=3).description == sc.description
    with pytest.raises(ValueError, match="unknown head motion 'nod'"):
        make_scene("bin", head="nod")
