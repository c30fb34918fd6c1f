"""warner.ground: the floor plane of every frame from the disparity map, on rendered scenes and on
hand-made maps; and the warning chain on a moving head, given no pose at all.

Rendered scenes here use the renderer's exact disparity with Gaussian noise and outliers added (a
matcher's errors, without the minutes of the golden matcher), at the default 640x480 camera, every
4th line, with scene seeds that were not used to design the estimate (seed 100 was)."""

import dataclasses
import math

import numpy as np
import pytest

from warner.camera import Camera
from warner.evaluate import Sequence, chain_camera, run_chain, score, truth
from warner.ground import GroundEstimator, GroundParams, fit_ground, plane_of, plane_to_pose
from warner.obstacles import DetectorParams
from warner.scenes import head_truth, make_scene, render

CAM = Camera()
ROWS = np.arange(0, 480, 4)


def noisy(disparity, rng, sigma=0.3, outliers=0.05):
    """A matcher's map from the exact one: Gaussian noise, a share of wild values, NaN where nothing."""
    d = np.where(disparity > 0, disparity, np.nan).astype(np.float32)
    d = d + rng.normal(0, sigma, d.shape).astype(np.float32)
    wild = rng.random(d.shape) < outliers
    d[wild] = rng.uniform(0, 40, int(wild.sum()))
    return d


def pose_camera(pitch_deg, roll_deg=0.0, height_m=1.6):
    return dataclasses.replace(CAM, horizon_row=CAM.cy - CAM.focal_px * math.tan(math.radians(pitch_deg)),
                               roll_deg=roll_deg, height_m=height_m)


def floor_map(cam, rows=ROWS):
    d = cam.floor_disparity(rows[:, None], np.arange(cam.width)[None, :]).astype(np.float32)
    d[d <= 0.3] = np.nan
    return d


# ---- geometry ---------------------------------------------------------------------------------
@pytest.mark.parametrize("pitch, roll, height", [(0.0, 0.0, 1.6), (13.4, 0.0, 1.6), (20.0, 4.0, 1.2),
                                                 (-5.0, -3.0, 2.0)])
def test_plane_and_pose_are_inverse(pitch, roll, height):
    a, b, c = plane_of(pitch, roll, height, CAM)
    assert plane_to_pose(a, b, c, CAM) == pytest.approx((pitch, roll, height), abs=1e-9)
    # the camera's own floor is that plane
    cam = pose_camera(pitch, roll, height)
    u, v = np.array([10.0, 320.0, 600.0]), np.array([470.0, 400.0, 300.0])
    assert cam.floor_disparity(v, u) == pytest.approx(a * (u - cam.cx) + b * (v - cam.cy) + c, abs=1e-9)


def test_rolled_camera_sees_the_floor_at_height_zero():
    cam = pose_camera(10.0, 5.0)
    d = floor_map(cam)
    x, fwd, h = cam.points(d, ROWS)
    ok = np.isfinite(d)
    assert ok.sum() > 20000 and np.allclose(h[ok], 0.0, atol=1e-6)
    u, v, dd = cam.project(np.array([0.5, -0.4]), np.array([3.0, 6.0]), np.array([0.0, 0.9]))
    x2, f2, h2 = cam.points(np.diag(dd), v, u)
    assert np.allclose(np.diag(x2), [0.5, -0.4]) and np.allclose(np.diag(h2), [0.0, 0.9])


def test_camera_refuses_a_roll_beyond_30_degrees():
    from warner.camera import CameraError

    with pytest.raises(CameraError, match="roll must be within"):
        Camera(roll_deg=45.0)


# ---- one frame --------------------------------------------------------------------------------
@pytest.mark.parametrize("pitch, roll", [(0.0, 0.0), (10.0, 0.0), (20.0, 0.0), (8.0, 4.0), (12.0, -3.0)])
def test_ground_of_rendered_frames(pitch, roll, rng):
    """Pitch 0, 10 and 20 degrees down and rolled heads, in three stretches of five frames of a
    hallway with a bin ahead (the walker's gait moves the head from frame to frame): pitch and roll
    within 0.6 degrees and the height within 4 cm in the median frame; pitch within 1.5 degrees,
    roll within 2 and the height within 8 cm in every frame once settled (the first two of a
    stretch, with little history, within 2.5 degrees and 15 cm). The worst frames are the level
    camera's: it sees the floor only in the lower half of the image, at disparities below 9 px,
    where pitch and height are hard to tell apart."""
    sc = make_scene("bin", seed=7, camera=pose_camera(pitch, roll))
    errs = []
    for start in (0, sc.n_frames // 2, sc.n_frames - 7):
        est = GroundEstimator(CAM, sc.fps)
        for k in range(start, start + 5):
            fr = render(sc, k, ROWS, supersample=1, images=False)
            d = noisy(fr.disparity, rng)
            g = est.update(d, ROWS, k / sc.fps)
            want = head_truth(sc, k)
            assert g.source == "measured", g.reason
            e = (abs(g.pitch_deg - want["pitch_deg"]), abs(g.roll_deg - want["roll_deg"]),
                 abs(g.height_m - want["height_m"]))
            limit = (2.5, 2.5, 0.15) if k < start + 2 else (1.5, 2.0, 0.08)
            assert np.all(np.array(e) <= limit), (k, e)
            errs.append(e)
        fit = fit_ground(d, ROWS, CAM, seed=k)
        assert fit.ok and 0 < fit.sigma[0] < 0.5 and fit.support > 0.05
    assert np.all(np.median(errs, axis=0) <= (0.6, 0.6, 0.04)), np.median(errs, axis=0)


def test_a_wall_is_not_a_ground():
    """A wall filling the view (a plane 1.2 m ahead) is refused: its normal is no floor's."""
    d = np.full((len(ROWS), 640), CAM.fb / 1.2, np.float32)
    fit = fit_ground(d + np.float32(0.01) * np.arange(640, dtype=np.float32)[None, :] / 640, ROWS, CAM)
    assert not fit.ok and fit.why
    assert not fit_ground(np.full((len(ROWS), 640), np.nan, np.float32), ROWS, CAM).ok


# ---- over frames: smoothing, fallback, gate ---------------------------------------------------
def test_wall_fills_the_view_falls_back_to_the_last_good_estimate(rng):
    est = GroundEstimator(CAM, 10.0)
    wall = np.full((len(ROWS), 640), CAM.fb / 0.8, np.float32)
    g = est.update(wall, ROWS, 0.0)
    assert g.source == "prior" and g.pitch_deg == pytest.approx(CAM.pitch_deg) and g.confidence == 0
    floor = pose_camera(9.0, 2.0, 1.7)
    for k in range(1, 5):
        d = floor_map(floor) + rng.normal(0, 0.2, (len(ROWS), 640)).astype(np.float32)
        g = est.update(d, ROWS, k / 10)
        assert g.source == "measured" and g.confidence > 0.5
    good = (g.pitch_deg, g.roll_deg, g.height_m)
    assert good == pytest.approx((9.0, 2.0, 1.7), abs=0.3)
    for k in range(5, 30):   # 2.5 s of wall: the last good estimate, and the record says so
        g = est.update(wall, ROWS, k / 10)
        assert g.source == "fallback" and g.confidence == 0 and g.reason
        assert (g.pitch_deg, g.roll_deg, g.height_m) == pytest.approx(good)
    rec = g.as_dict()
    assert rec["source"] == "fallback" and rec["age_s"] == pytest.approx(2.5) and "reason" in rec
    g = est.update(floor_map(floor), ROWS, 3.0)
    assert g.source == "measured"


def test_a_lower_floor_beyond_an_edge_is_refused_not_taken():
    """Beyond a stair's edge the floor is 0.6 m lower: a parallel plane, refused by the gate for as
    long as it lasts (a drop-off, not a new ground); a changed pitch is taken after relock_s."""
    est = GroundEstimator(CAM, 10.0, GroundParams())
    near = pose_camera(12.0)
    for k in range(5):
        assert est.update(floor_map(near), ROWS, k / 10).source == "measured"
    lower = floor_map(dataclasses.replace(near, height_m=2.2))
    for k in range(5, 40):
        g = est.update(lower, ROWS, k / 10)
        assert g.source == "fallback" and g.height_m == pytest.approx(1.6, abs=0.01)
    assert "height" in g.reason
    # the stair's treads, 0.15 m apart, are no ground either
    for k in range(40, 60):
        tread = floor_map(dataclasses.replace(near, height_m=1.6 + 0.15 * (1 + (k - 40) // 7)))
        assert est.update(tread, ROWS, k / 10).source == "fallback"
    # a steep plane (a ramp's, a stair's) is not a nod even after seconds without a ground
    assert est.update(floor_map(pose_camera(30.0)), ROWS, 6.0).source == "fallback"
    assert est.update(floor_map(near), ROWS, 6.1).source == "measured"


def test_an_unconfirmed_first_estimate_does_not_refuse_the_ground_for_ever(rng):
    """The first frame's plane is wrong (pitch 20.75 degrees, eye 2.85 m up: a doorway walk's first
    frame fitted the wall and the lintel) and every later frame shows the floor, noisily. The wrong
    estimate, never confirmed, is replaced by the first measurement that disagrees with it, and the
    floor is followed from there (``replace_unconfirmed``, on by default since 2026-12-24). Off,
    it refuses every later frame (the height lock) and holds for the whole walk."""
    est = GroundEstimator(CAM, 10.0)
    assert est.update(noisy(floor_map(pose_camera(20.75, 0.0, 2.85)), rng), ROWS, 0.0).source == "measured"
    floor = pose_camera(0.5, 0.0, 1.6)
    got = [est.update(noisy(floor_map(floor), rng), ROWS, k / 10) for k in range(1, 20)]
    assert got[0].source == "measured" and "unconfirmed" in got[0].reason
    assert got[0].height_m == pytest.approx(1.6, abs=0.1)
    assert sum(g.source == "measured" for g in got) >= 15
    assert got[-1].pitch_deg == pytest.approx(0.5, abs=0.5)
    assert got[-1].height_m == pytest.approx(1.6, abs=0.03)
    off = GroundEstimator(CAM, 10.0, GroundParams(replace_unconfirmed=False))
    off.update(noisy(floor_map(pose_camera(20.75, 0.0, 2.85)), rng), ROWS, 0.0)
    held = [off.update(noisy(floor_map(floor), rng), ROWS, k / 10) for k in range(1, 20)]
    assert sum(g.source == "fallback" for g in held) >= 15 and held[-1].height_m > 2.5


def test_a_sudden_change_of_pitch_is_taken_once_it_lasts():
    est = GroundEstimator(CAM, 10.0)
    for k in range(5):
        assert est.update(floor_map(pose_camera(12.0)), ROWS, k / 10).source == "measured"
    # the glasses pushed down by 18 degrees between two frames: refused at first (no head turns
    # that fast), then taken once it has lasted relock_s
    tilted = floor_map(pose_camera(30.0))
    sources = [est.update(tilted, ROWS, 0.5 + k / 10).source for k in range(20)]
    assert sources[0] == "fallback" and sources[-1] == "measured"
    assert est.x[0] == pytest.approx(30.0, abs=0.2)


def test_an_unmeasured_ground_returns_to_the_heads_posture(rng):
    """A bobbing head (pitch 10 +- 4 degrees at 1.8 Hz) followed for 2 s, last measured at the top
    of a bob; then no ground for 1.5 s. The fallback starts from the last estimate and returns to
    the median of the last 3 s of measurements (``revert_s`` = 1 s): after 1.5 s it is within a
    degree of the posture, 10 degrees. With ``revert_s=0`` (the estimate held) it stays at the
    bob's top."""
    def walk(params):
        est = GroundEstimator(CAM, 10.0, params)
        times = np.arange(0, 21) / 10
        phase = math.pi / 2 - 2 * math.pi * 1.8 * times[-1]   # the last measured frame: a bob's top
        for t in times:
            pitch = 10 + 4 * math.sin(2 * math.pi * 1.8 * t + phase)
            g = est.update(noisy(floor_map(pose_camera(pitch)), rng, outliers=0.0), ROWS, float(t))
            assert g.source == "measured"
        last = g.pitch_deg
        empty = np.full((len(ROWS), CAM.width), np.nan, np.float32)
        for k in range(1, 16):
            g = est.update(empty, ROWS, float(times[-1] + k / 10))
            assert g.source == "fallback"
        return last, g.pitch_deg

    last, held = walk(GroundParams(revert_s=0.0))
    assert last > 12.5 and held == pytest.approx(last, abs=1e-9)
    last, back = walk(GroundParams())
    assert last > 12.5 and back == pytest.approx(10.0, abs=1.0)


def test_a_bobbing_head_is_followed_not_smoothed_away(rng):
    """Pitch 10 +- 4 degrees at 1.8 Hz seen at 10 fps: the filtered pitch stays within 0.5 degrees."""
    est = GroundEstimator(CAM, 10.0)
    errs = []
    for k in range(30):
        t = k / 10
        pitch = 10 + 4 * math.sin(2 * math.pi * 1.8 * t)
        d = floor_map(pose_camera(pitch, 0.0, 1.6 + 0.03 * math.sin(2 * math.pi * 1.8 * t)))
        g = est.update(d + rng.normal(0, 0.3, d.shape).astype(np.float32), ROWS, t)
        errs.append(abs(g.pitch_deg - pitch))
    assert max(errs[1:]) < 0.5


# ---- the chain on a moving head, told nothing of the pose ---------------------------------------
def sequence(name, head, seed, duration_s=None):
    sc = make_scene(name, seed=seed, fps=10.0, head=head, duration_s=duration_s)
    rng = np.random.default_rng(seed)
    frames = [render(sc, k, ROWS, supersample=1, images=False) for k in range(sc.n_frames)]
    seq = Sequence(sc, ROWS, None, None, None, np.stack([f.ids for f in frames]),
                   [truth(sc, k, f.ids) for k, f in enumerate(frames)],
                   [head_truth(sc, k) for k in range(sc.n_frames)])
    return seq, np.stack([noisy(f.disparity, rng, 0.25, 0.03) for f in frames])


@pytest.mark.parametrize("head", ["level", "pitched", "bobbing"])
def test_no_warning_on_the_clear_corridor(head):
    seq, maps = sequence("corridor", head, 21, duration_s=4.0)
    assert chain_camera(seq.scene).horizon_row == 120.0   # the chain is told no pose
    outs = run_chain(seq, maps, DetectorParams())
    res = score(seq, outs)
    assert res["false_warnings"] == 0 and not any(o.warning.warnings for o in outs)
    assert res["ground"]["measured"] > 0.9 and float(np.median(res["ground"]["pitch_err_deg"])) < 1.0


@pytest.mark.parametrize("name, head", [("bin", "bobbing"), ("person", "level")])
def test_in_path_obstacle_warned_in_time(name, head):
    """Warned at least 2 s before impact (the goal is 3 s; the policy starts at 4 s) and until the
    end, with a median time-to-impact error of at most 15 %."""
    seq, maps = sequence(name, head, 23)
    outs = run_chain(seq, maps, DetectorParams())
    res = score(seq, outs)
    (hz,) = res["hazards"]
    assert hz["warned_2s"] and hz["lead_s"] >= 3.0, hz["lead_s"]
    assert float(np.median(hz["tti_errors"])) <= 0.15
    assert res["false_warnings"] == 0
    # every warned frame of the record says why
    rec = outs[-1].as_dict(len(outs) - 1)
    assert rec["ground"]["source"] in ("measured", "fallback")
    assert any(o["warned"] and o["reason"].startswith("warned") for o in rec["obstacles"])


def test_doorway_is_passed_without_a_warning():
    seq, maps = sequence("doorway", "rolled", 25)
    res = score(seq, run_chain(seq, maps, DetectorParams()))
    assert res["hazards"] == [] and res["false_warnings"] == 0


def test_a_map_of_every_second_column_gives_the_same_ground(rng):
    """The warner's trusted map holds every 2nd column (warner.obstacles.trusted): the ground is fit
    to the same pixels (every 16th column) as on the full map."""
    d = floor_map(pose_camera(12.0, 2.0, 1.5))
    d = d + rng.normal(0, 0.3, d.shape).astype(np.float32)
    full = fit_ground(d, ROWS, CAM, seed=3)
    half = fit_ground(d[:, ::2], ROWS, CAM, seed=3, map_col_step=2)
    assert full.ok and half.ok
    assert (half.pitch_deg, half.roll_deg, half.height_m) == (full.pitch_deg, full.roll_deg, full.height_m)
    assert half.pitch_deg == pytest.approx(12.0, abs=0.3) and half.height_m == pytest.approx(1.5, abs=0.03)


def test_ransac_seed_offsets_every_frames_draw(rng, monkeypatch):
    """``GroundParams.ransac_seed`` = s seeds frame k's RANSAC with s + k (the default, 0, is the
    warner as it always ran): another draw of the same frames, for scripts/eval_ground_draws.py."""
    import warner.ground as ground

    d = floor_map(pose_camera(12.0, 2.0, 1.5))
    maps = [d + rng.normal(0, 0.3, d.shape).astype(np.float32) for _ in range(3)]
    first = GroundEstimator(CAM, 10.0, GroundParams(ransac_seed=7)).update(maps[0], ROWS, 0.0).measured
    assert first.ok and first == fit_ground(maps[0], ROWS, CAM, seed=7)  # frame 0: no prediction yet
    seeds, fit = [], ground.fit_ground
    monkeypatch.setattr(ground, "fit_ground",
                        lambda *a, seed, **kw: seeds.append(seed) or fit(*a, seed=seed, **kw))
    for s in (0, 7):
        est = GroundEstimator(CAM, 10.0, GroundParams(ransac_seed=s))
        for k, m in enumerate(maps):
            est.update(m, ROWS, k / 10.0)
    assert seeds == [0, 1, 2, 7, 8, 9]
    for bad in (-1, 1.5, "0"):
        with pytest.raises(ValueError, match="ransac_seed"):
            GroundParams(ransac_seed=bad)


def test_height_band_refit_takes_the_near_floor_not_a_compromise_with_the_lower_floor():
    """A level camera 1.6 m up, its floor ending 6 m ahead and a floor 0.5 m lower beyond (a stair
    seen from its top, hand-made, 0.3 px noise): far away, near the horizon, the lower floor passes
    the tolerance of a plane tilted towards it, and the refits on every pixel settle on that
    compromise (pitch and height both low). GroundParams.height_band_m (off by default) refits on
    the pixels that resolve the floor's height to 0.1 m and takes that plane. On a plain floor the
    option changes nothing."""
    cam = pose_camera(0.0)
    near = floor_map(cam)
    lower = floor_map(dataclasses.replace(cam, height_m=2.1))
    z = CAM.baseline_m * CAM.focal_px / near
    stair = np.where(z <= 6.0, near, lower)
    err = {0.0: [], 0.1: []}
    rng = np.random.default_rng(1)
    for k in range(6):
        d = stair + rng.normal(0, 0.3, stair.shape).astype(np.float32)
        for band in err:
            f = fit_ground(d, ROWS, CAM, GroundParams(height_band_m=band), seed=k)
            assert f.ok
            err[band].append(abs(f.height_m - 1.6))
    assert np.median(err[0.0]) > 0.08          # the compromise: 8 cm or more low
    assert np.median(err[0.1]) < 0.03
    # a plain floor: the near floor's plane and the whole floor's agree, the fit is the default's
    for k in range(3):
        d = near + rng.normal(0, 0.3, near.shape).astype(np.float32)
        a = fit_ground(d, ROWS, CAM, GroundParams(), seed=k)
        b = fit_ground(d, ROWS, CAM, GroundParams(height_band_m=0.1), seed=k)
        assert (a.pitch_deg, a.roll_deg, a.height_m) == (b.pitch_deg, b.roll_deg, b.height_m)


def test_the_floor_beyond_a_drop_off_ahead_can_be_left_out_of_the_plane():
    """A camera 18 degrees down, 1.6 m up, its floor ending 2.5 m ahead and a floor 0.17 m lower
    beyond (a stair's edge near the bottom of the view, hand-made, 0.3 px noise): the plane through
    every pixel is a compromise of the two floors, more than a degree low. Told where the
    drop-off's edge is (``max_forward_m``), the fit keeps the rows nearer than it and finds the
    walker's floor, and the lower floor's pixels stay off it. On a floor that goes on beyond that
    distance (a patch, not an edge) the far pixels join the near floor's plane in one refit: nearly
    every floor pixel supports it, within 0.6 degrees of the truth (the whole floor's own fit: 0.3)."""
    cam = pose_camera(18.0)
    near = floor_map(cam)
    lower = floor_map(dataclasses.replace(cam, height_m=1.6 + 0.17))
    stair = np.where(cam.points(near, ROWS)[1] <= 2.5, near, lower)
    predicted = (18.0, 0.0, 1.6, 1.0, 0.5, 0.03)
    rng = np.random.default_rng(3)
    for k in range(4):
        d = stair + rng.normal(0, 0.3, stair.shape).astype(np.float32)
        whole = fit_ground(d, ROWS, CAM, seed=k, predicted=predicted)
        told = fit_ground(d, ROWS, CAM, seed=k, predicted=predicted, max_forward_m=2.5)
        assert whole.ok and told.ok
        assert 18.0 - whole.pitch_deg > 1.0
        assert told.pitch_deg == pytest.approx(18.0, abs=0.8)
        assert told.height_m == pytest.approx(1.6, abs=0.03)
        plain = near + rng.normal(0, 0.3, near.shape).astype(np.float32)
        a = fit_ground(plain, ROWS, CAM, seed=k, predicted=predicted)
        b = fit_ground(plain, ROWS, CAM, seed=k, predicted=predicted, max_forward_m=2.5)
        assert a.pitch_deg == pytest.approx(18.0, abs=0.3) and a.height_m == pytest.approx(1.6, abs=0.01)
        assert b.pitch_deg == pytest.approx(18.0, abs=0.6) and b.height_m == pytest.approx(1.6, abs=0.015)
        assert b.inliers >= 0.95 * a.inliers
    # an edge at the bottom of the view leaves nothing to measure: the ground is not measured
    f = fit_ground(stair, ROWS, CAM, predicted=predicted, max_forward_m=1.0)
    assert not f.ok and "nearer than the drop-off at 1.00 m" in f.why


def test_the_warning_chain_tells_the_ground_of_a_confirmed_drop_off_only_when_asked(monkeypatch):
    """GroundParams.fit_before_drop_off (off by default): the chain passes the tracker's nearest
    confirmed in-path drop-off to the ground estimate; by default it passes nothing."""
    from warner import warning as ww
    from warner.tracking import Track

    seen = []
    orig = GroundEstimator.update

    def spy(self, d, rows, t_s, mcs=1, drop_off_m=None):
        seen.append(drop_off_m)
        return orig(self, d, rows, t_s, mcs, drop_off_m=drop_off_m)

    monkeypatch.setattr(GroundEstimator, "update", spy)
    m = floor_map(pose_camera(13.4))
    for on in (False, True):
        chain = ww.WarningChain(CAM, 10.0, DetectorParams(), ground=GroundParams(fit_before_drop_off=on))
        tr = Track(1, "drop-off", history=[(0.0, 3.0, 0.0, 0.0, True, False)], seen=[0.0], confirmed=True)
        tr.slope, tr.intercept_t = -1.2, 3.0
        chain._tracker.tracks = [tr]
        seen.clear()
        chain.step(m, ROWS, 0.5)
        assert seen == ([pytest.approx(3.0 - 1.2 * 0.5)] if on else [None])
