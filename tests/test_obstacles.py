"""warner.camera, .obstacles, .tracking and .warning on hand-made disparity maps and tracks."""

import dataclasses
import math
import wave

import numpy as np
import pytest

from accuracy.anchors import run_anchor
from accuracy.io import demo_pair
from golden import preset
from warner.camera import Camera, CameraError
from warner.obstacles import Detection, DetectorParams, _median, detect, paper_mask
from warner.tracking import Tracker, TrackerParams, TrackState
from warner.warning import TAPS, Policy, WarningPolicy, render_wav

CAM = Camera()


# ---- camera -------------------------------------------------------------------------------------
def test_camera_defaults_and_floor():
    assert CAM.fb == pytest.approx(30.0)
    assert CAM.pitch_deg == pytest.approx(math.degrees(math.atan(119.5 / 500)), abs=1e-9)
    assert CAM.floor_disparity(CAM.horizon_row) == pytest.approx(0.0)
    # the floor's disparity is a straight line in the row, and its points are at height 0
    rows = np.arange(200, 480)
    d = CAM.floor_disparity(rows)
    assert np.allclose(np.diff(d), d[1] - d[0])
    x, fwd, h = CAM.points(np.repeat(d[:, None], 640, axis=1), rows)
    assert np.allclose(h, 0.0, atol=1e-9)
    assert np.allclose(fwd[:, 0], CAM.floor_distance(rows))
    assert CAM.floor_distance(479) == pytest.approx(1.97, abs=0.01)


def test_camera_round_trip():
    u, v, d = CAM.project(np.array([0.4, -0.2]), np.array([3.0, 5.0]), np.array([0.8, 1.7]))
    x, fwd, h = CAM.points(np.diag(d), v, u)
    assert np.allclose(np.diag(x), [0.4, -0.2]) and np.allclose(np.diag(fwd), [3.0, 5.0])
    assert np.allclose(np.diag(h), [0.8, 1.7])


def test_camera_scaled_keeps_the_geometry():
    small = CAM.scaled(320, 240)
    assert small.focal_px == 250 and small.pitch_deg == pytest.approx(CAM.pitch_deg, abs=0.2)
    assert small.floor_distance(239) == pytest.approx(CAM.floor_distance(479), rel=0.01)


@pytest.mark.parametrize("kw, msg", [
    ({"focal_px": -500.0}, "focal length must be positive, not -500.0 px"),
    ({"baseline_m": 0.0}, "baseline must be positive, not 0.0 m"),
    ({"height_m": -1.6}, "camera height must be 0..10 m, not -1.6 m"),
    ({"horizon_row": float("nan")}, "horizon_row must be a finite number, not nan"),
    ({"horizon_row": -2000.0}, "implies a pitch of 77 degrees"),
    ({"width": 0}, "image width must be a positive integer, not 0"),
])
def test_camera_refuses_impossible_parameters(kw, msg):
    with pytest.raises(CameraError, match=msg):
        Camera(**kw)


# ---- hand-made scenes ---------------------------------------------------------------------------
def floor_map(cam=CAM, rows=None):
    rows = np.arange(cam.height) if rows is None else rows
    d = np.repeat(cam.floor_disparity(rows)[:, None], cam.width, axis=1).astype(np.float32)
    d[d <= 0.3] = np.nan  # above the horizon: nothing (the sky)
    return d, rows


def paint_box(d, rows, cam, x0, x1, h0, h1, dist):
    """A frontal box from x0..x1 (m), heights h0..h1, ``dist`` m ahead, painted into the map."""
    u0, v0, _ = cam.project(x0, dist, h1)
    u1, v1, _ = cam.project(x1, dist, h0)
    sel_r = np.flatnonzero((rows >= v0) & (rows <= v1))
    ry = (rows[sel_r] - cam.cy) / cam.focal_px
    depth = dist / (math.cos(cam.pitch) - ry * math.sin(cam.pitch))  # optical depth of the box's face
    cols = np.arange(int(np.ceil(u0)), int(np.floor(u1)) + 1)
    d[np.ix_(sel_r, cols)] = (cam.fb / depth)[:, None]
    return d


def test_plain_floor_gives_nothing():
    d, rows = floor_map()
    assert detect(d, CAM, rows).detections == []


@pytest.mark.parametrize("step", [1, 4])
def test_box_on_the_floor_is_an_obstacle_in_the_path(step):
    d, rows = floor_map(rows=np.arange(0, 480, step))
    d = paint_box(d, rows, CAM, -0.3, 0.1, 0.0, 0.8, 3.0)
    dets = detect(d, CAM, rows).detections
    assert len(dets) == 1
    ob = dets[0]
    assert ob.kind == "obstacle" and ob.in_path
    assert ob.distance_m == pytest.approx(3.0, rel=0.03)
    assert ob.bearing_deg == pytest.approx(math.degrees(math.atan2(-0.1, 3.0)), abs=1.5)
    assert ob.side == "centre"


def test_box_beside_the_path_is_not_in_it():
    d, rows = floor_map()
    d = paint_box(d, rows, CAM, 0.6, 1.0, 0.0, 1.0, 3.0)
    (ob,) = detect(d, CAM, rows).detections
    assert not ob.in_path and ob.side == "right"


def test_head_height_branch_is_an_overhang():
    d, rows = floor_map()
    d = paint_box(d, rows, CAM, -0.8, 0.5, 1.45, 1.6, 3.0)
    (ob,) = detect(d, CAM, rows).detections
    assert ob.kind == "overhang" and ob.in_path
    assert ob.height_lo_m == pytest.approx(1.45, abs=0.05)


@pytest.mark.parametrize("along_rows", [True, False])
def test_a_box_textured_only_down_the_columns_is_not_trusted_for_obstacles(along_rows):
    """A head-height region whose image varies only from row to row (a lintel's horizontal edges:
    nothing for a matcher to match along the epipolar line) gives no obstacle when the texture is
    measured along the rows (the default), one when it is measured in 9x9 windows; the same region
    with texture along its rows is an obstacle either way."""
    from warner.obstacles import texture_mask

    rows = np.arange(0, 480, 4)
    d, rows = floor_map(rows=rows)
    d = paint_box(d, rows, CAM, -0.8, 0.8, 1.5, 1.75, 1.5)
    rng = np.random.default_rng(7)
    left = rng.integers(0, 256, (len(rows), CAM.width)).astype(np.float32)
    box = np.isfinite(d) & (d > CAM.fb / 1.6) & (rows[:, None] < CAM.cy)
    down = np.repeat(rng.integers(0, 256, len(rows)).astype(np.float32)[:, None], CAM.width, axis=1)
    on = np.flatnonzero(box.any(axis=1))  # the box's rows and two more each side, across the image
    band = ((np.arange(len(rows)) >= on[0] - 2) & (np.arange(len(rows)) <= on[-1] + 2))[:, None] & \
        np.ones_like(box)
    left_rows = np.where(band, down, left)
    params = DetectorParams(texture_along_rows=along_rows, min_confidence=-1)
    inner = box & np.roll(box, 6, axis=1) & np.roll(box, -6, axis=1)  # windows inside it
    inner &= np.roll(inner, 2, axis=0) & np.roll(inner, -2, axis=0)
    mask = texture_mask(left_rows, params.texture_min, 4, along_rows=True)
    assert inner.sum() > 500 and not mask[inner].any() and mask[~band].mean() > 0.9
    assert texture_mask(left_rows, params.texture_min, 4)[inner].all()
    dets = detect(d, CAM, rows, params, left=left_rows).detections
    assert any(ob.in_path and ob.kind == "overhang" for ob in dets) is (not along_rows)
    dets = detect(d, CAM, rows, params, left=left).detections
    assert any(ob.in_path and ob.kind == "overhang" for ob in dets)


def test_something_above_the_head_is_ignored():
    d, rows = floor_map()
    d = paint_box(d, rows, CAM, -0.8, 0.8, 2.1, 2.3, 3.0)
    assert detect(d, CAM, rows).detections == []


def test_drop_off_where_the_floor_is_lower():
    d, rows = floor_map()
    edge = 3.0
    far = CAM.floor_distance(rows) > edge
    # beyond the edge the floor is 0.5 m lower: the same rays meet it farther away
    lower = dataclasses.replace(CAM, height_m=CAM.height_m + 0.5)
    d[far] = np.repeat(lower.floor_disparity(rows)[:, None], 640, axis=1)[far]
    d[d <= 0.3] = np.nan
    (dr,) = detect(d, CAM, rows).detections
    assert dr.kind == "drop-off" and dr.in_path
    assert dr.distance_m == pytest.approx(edge, rel=0.05)


def stair_map(cam, edge, drop, rows):
    """The floor of ``cam`` up to ``edge`` m ahead, a floor ``drop`` m lower beyond it."""
    d, rows = floor_map(cam, rows)
    far = cam.floor_distance(rows) > edge
    lower = dataclasses.replace(cam, height_m=cam.height_m + drop)
    d[far] = np.repeat(lower.floor_disparity(rows)[:, None], cam.width, axis=1)[far]
    d[d <= 0.3] = np.nan
    return d


@pytest.mark.parametrize("pitch_error_deg", [-1.0, 0.0, 1.0])
def test_drop_off_edge_from_the_floors_disparity_not_the_ground_estimate(pitch_error_deg):
    """The edge's distance is the disparity of the floor just before it: a ground estimate a degree
    off (as a level head's is beyond a stair's edge) moves the floor distance of the edge's row by
    4-5 %, the edge's own distance by 2.5 % at most."""
    rows = np.arange(0, 480, 4)
    d = stair_map(CAM, 3.5, 0.6, rows)
    off = dataclasses.replace(CAM, horizon_row=CAM.cy - CAM.focal_px * math.tan(
        CAM.pitch + math.radians(pitch_error_deg)))
    (dr,) = [x for x in detect(d, off, rows).detections if x.kind == "drop-off"]
    assert dr.in_path and not dr.bounded
    assert dr.distance_m == pytest.approx(3.5, rel=0.025)
    if pitch_error_deg:   # what the rim's row gave (the old rule)
        assert abs(off.floor_distance(CAM.project(0.0, 3.5, 0.0)[1]) - 3.5) > 0.04 * 3.5


@pytest.mark.parametrize("height_error", [0.0, -0.08, 0.08])
def test_drop_off_edge_when_the_rim_row_reads_the_lower_surface(height_error):
    """A matcher that blurs the edge gives the floor row just before it a farther disparity (the
    golden segment matcher gives it the next, lower disparity level; 8 % farther still passes as
    floor). The edge is not read from that row alone: the floor rows further below calibrate the
    ground's row distances, and the rim's floor pixel is no farther than its row's calibrated
    distance. The ground's height may be off by 8 % (the level head's on a stair's approach)."""
    rows = np.arange(0, 480, 4)
    d = stair_map(CAM, 3.5, 0.6, rows)
    fd = CAM.floor_distance(rows)
    rim = int(np.flatnonzero(fd <= 3.5)[0])            # the floor's farthest map row
    d[rim] = d[rim] / 1.08
    ground = dataclasses.replace(CAM, height_m=CAM.height_m * (1 + height_error))
    (dr,) = [x for x in detect(d, ground, rows).detections if x.kind == "drop-off"]
    assert dr.in_path and not dr.bounded
    # no farther than the edge (+3 %), no nearer than the next floor row (with the ground 8 % low
    # the blurred row fails the floor test and the next row is the edge's)
    assert fd[rim + 1] - 0.02 <= dr.distance_m <= 3.5 * 1.03
    assert fd[rim] * 1.08 > 3.5 * 1.05   # what the rim row's disparity alone gives


def test_drop_off_beyond_the_view_is_only_bounded():
    """No floor below the region's rim in view (the edge has left the bottom of the image): the
    distance is the bottom row's floor distance, an upper bound."""
    rows = np.arange(0, 480, 4)
    d = stair_map(CAM, 1.5, 0.6, rows)   # the floor is in view from 1.97 m: the edge is below it
    (dr,) = detect(d, CAM, rows).detections
    assert dr.kind == "drop-off" and dr.bounded and dr.distance_m >= 1.5


@pytest.mark.parametrize("col_step", [1, 2, 3])
def test_column_step_keeps_the_detections_and_full_width_outputs(col_step):
    rows = np.arange(0, 480, 4)
    d, rows = floor_map(rows=rows)
    d = paint_box(d, rows, CAM, -0.3, 0.1, 0.0, 0.8, 3.0)
    p = DetectorParams(col_step=col_step)
    fd = detect(d, CAM, rows, p)
    (ob,) = fd.detections
    assert ob.kind == "obstacle" and ob.in_path and ob.distance_m == pytest.approx(3.0, rel=0.03)
    assert fd.full("labels").shape == d.shape and fd.full("classes").shape == d.shape
    assert fd.labels.shape == (len(rows), len(range(0, 640, col_step)))
    u0, _, u1, _ = ob.box
    assert CAM.project(-0.3, 3.0, 0.4)[0] - 4 <= u0 and u1 <= CAM.project(0.1, 3.0, 0.4)[0] + 4
    assert ob.area_px == pytest.approx(np.count_nonzero(fd.full("labels") == ob.label) * 4, rel=0.05)
    # a prepared map has every col_step-th column only
    with pytest.raises(ValueError, match="wide but the camera"):
        detect(d if col_step > 1 else d[:, 1:], CAM, rows, p, prepared=True)


def test_median_at_every_other_column_is_nanmedian():
    rng = np.random.default_rng(3)
    d = rng.uniform(0, 10, (12, 40)).astype(np.float32)
    d[rng.random(d.shape) < 0.4] = np.nan
    pad = np.pad(d, ((0, 0), (2, 2)), mode="edge")
    with np.errstate(all="ignore"), pytest.warns(RuntimeWarning):
        ref = np.nanmedian(np.stack([pad[:, i:i + 40] for i in range(5)]), axis=0)
    assert np.allclose(_median(d, 5, 4), ref, equal_nan=True)
    assert np.allclose(_median(d, 5, 4, 2), ref[:, ::2], equal_nan=True)


def test_principal_point_off_the_centre():
    """A rectified rig's principal point (EuRoC: 11 px right of the centre and 17 px below it): the
    geometry is measured from it, and scaling the image moves it with the image."""
    cam = dataclasses.replace(CAM, cx_px=308.5, cy_px=256.9)
    assert (cam.cx, cam.cy) == (308.5, 256.9) and (CAM.cx, CAM.cy) == (319.5, 239.5)
    assert cam.pitch_deg == pytest.approx(math.degrees(math.atan2(256.9 - 120, 500)))
    u, v, d = cam.project(np.array([0.0, 0.4]), np.array([3.0, 5.0]), np.array([1.6, 0.2]))
    # straight ahead of the rig's middle, at eye height: half a disparity right of the principal
    # point in the left camera (it sits B / 2 left of the middle)
    assert (u[0], v[0]) == (pytest.approx(308.5 + d[0] / 2), pytest.approx(120.0))   # on the horizon
    x, fwd, h = cam.points(np.diag(d), v, u)
    assert np.allclose(np.diag(x), [0.0, 0.4]) and np.allclose(np.diag(h), [1.6, 0.2])
    assert float(cam.bearing_deg(*cam.points(np.array([[d[0]]]), [v[0]], [u[0]])[:2])[0, 0]) == pytest.approx(
        0.0, abs=1e-9)
    half = cam.scaled(320, 240)
    assert (half.cx, half.cy) == (pytest.approx(154.0), pytest.approx(128.2))
    assert half.describe()["cx_px"] == pytest.approx(154.0)
    with pytest.raises(CameraError, match="principal point cx_px"):
        dataclasses.replace(CAM, cx_px=700.0)


def test_small_mirror_patch_is_not_a_drop_off():
    """Glare: a lamp's mirror image looks far below the floor but is small."""
    d, rows = floor_map()
    d[400:420, 300:310] = 2.0
    assert [x.kind for x in detect(d, CAM, rows).detections] == []


@pytest.mark.parametrize("step", [1, 4])
def test_mirror_image_beyond_where_the_floor_comes_back_is_not_a_drop_off(step):
    """Glare too, but as wide as the walking corridor (issue 16: the coupled segment matcher's maps
    of a glossy corridor with a pitched head gave a false drop-off warning in 20 s, 0.4-1.4 m
    below the floor): a patch of the floor, 3.6-4.2 m ahead and 0.6 m wide, that shows a ceiling
    lamp's mirror image (matched 0.8 m below the floor). The floor comes back beyond it at 4.2 m,
    and a gap in the floor 0.6 m long can show nothing farther than that; the patch's pixels are
    5.4-6.3 m away. A real drop-off (the floor beyond an edge, which does not come back) is still
    found with the same rows."""
    rows = np.arange(0, 480, step)
    d, rows = floor_map(rows=rows)
    dist = CAM.floor_distance(rows)
    u = np.arange(CAM.width)
    x_at = (u[None, :] - CAM.cx) * dist[:, None] / CAM.focal_px   # lateral position on the floor
    mirror = dataclasses.replace(CAM, height_m=CAM.height_m + 0.8)
    low = np.repeat(mirror.floor_disparity(rows)[:, None], CAM.width, axis=1)
    patch = ((dist >= 3.6) & (dist <= 4.2))[:, None] & (np.abs(x_at) <= 0.3)
    d[patch] = low[patch]
    assert detect(d, CAM, rows).detections == []
    # the same rows with the floor not coming back beyond them: a drop-off in the path
    d2, _ = floor_map(rows=rows)
    far = (dist >= 3.6)[:, None] & np.ones(CAM.width, bool)
    lower = dataclasses.replace(CAM, height_m=CAM.height_m + 0.5)
    d2[far] = np.repeat(lower.floor_disparity(rows)[:, None], CAM.width, axis=1)[far]
    d2[d2 <= 0.3] = np.nan
    (dr,) = detect(d2, CAM, rows).detections
    assert dr.kind == "drop-off" and dr.in_path and dr.distance_m == pytest.approx(3.6, rel=0.05)


def test_paper_rule_follows_one_outlier_pixel():
    d, rows = floor_map()
    d = paint_box(d, rows, CAM, -0.3, 0.3, 0.0, 1.0, 1.5)
    box = d >= np.nanmax(d) - 3
    d[10, 10] = 63.0  # one wrong pixel
    m_paper = paper_mask(d)
    m_pct = paper_mask(d, percentile=99.0)
    assert (m_paper & box).sum() == 0
    assert (m_pct & box).sum() > 0.9 * box.sum()
    dets = detect(d, CAM, rows, DetectorParams(rule="percentile")).detections
    assert any(x.in_path and x.distance_m == pytest.approx(1.5, rel=0.05) for x in dets)


def test_paper_rule_on_the_motorcycle_pair():
    """The issue's measurement: the rule as printed keeps under 1 % of the true nearest objects of
    StereoBM's map, a percentile for the maximum most of them."""
    cfg = preset("paper")
    left, right, truth, _ = demo_pair(cfg)
    near = paper_mask(truth)
    d = run_anchor("StereoBM", left, right, cfg)[0]
    recall = lambda m: (m & near).sum() / near.sum()  # noqa: E731
    assert recall(paper_mask(d)) < 0.02
    assert recall(paper_mask(d, percentile=99.0)) > 0.7


def test_bad_detector_parameters_refused():
    with pytest.raises(ValueError, match="rule must be one of robust, paper, percentile"):
        DetectorParams(rule="magic")
    with pytest.raises(ValueError, match="does not match 3 rows"):
        detect(np.zeros((4, 640)), CAM, rows=[0, 1, 2])


# ---- tracking -----------------------------------------------------------------------------------
def det(dist, x=0.0, kind="obstacle", bottom=False, bounded=False):
    b = math.degrees(math.atan2(x, dist))
    return Detection(kind, dist, x, b, abs(x) < 0.3, (0, 0, 1, 1), 500, 0.1, 0.8, bottom, 1, None, bounded)


@pytest.mark.parametrize("fps", [10.0, 30.0])
def test_time_to_impact_of_an_approach(fps, rng):
    tr = Tracker(fps)
    for k in range(int(3 * fps)):
        t = k / fps
        states = tr.update([det(6.0 - 1.2 * t + rng.normal(0, 0.05))], t)
    (s,) = states
    true_tti = (6.0 - 1.2 * t) / 1.2
    assert s.confirmed and s.tti_s == pytest.approx(true_tti, rel=0.1)


def test_standing_still_and_jitter_give_no_impact(rng):
    tr = Tracker(10.0)
    for k in range(40):
        states = tr.update([det(2.0 + rng.normal(0, 0.05))], k / 10)
    assert math.isinf(states[0].tti_s)


def test_one_frame_blips_are_not_confirmed(rng):
    tr = Tracker(10.0)
    confirmed = set()
    for k in range(40):
        dets = [det(float(rng.uniform(0.5, 8)), float(rng.uniform(-2, 2)))] if k % 3 == 0 else []
        confirmed |= {s.id for s in tr.update(dets, k / 10) if s.confirmed}
    assert not confirmed


@pytest.mark.parametrize("fps", [10.0, 30.0])
def test_a_drop_off_is_confirmed_only_when_seen_in_nearly_every_frame(fps):
    """A gap in the floor is part of the static scene: once in view it is in every frame's map. A
    drop-off seen in 3 of every 5 frames (a glossy floor's flickering mirror patch, approaching at
    walking speed) is never confirmed, though an obstacle seen as often is; a drop-off seen in 4 of
    every 5 frames is (TrackerParams.drop_confirm_fraction, 0.8, against confirm_fraction's 0.6)."""
    def confirmed(kind, seen_of_5, params=None):
        tr = Tracker(fps, params)
        out = False
        for k in range(int(2 * fps)):
            t = k / fps
            dets = [det(5.0 - 1.2 * t, kind=kind)] if (k % 5) < seen_of_5 else []
            out |= any(s.confirmed for s in tr.update(dets, t))
        return out

    assert not confirmed("drop-off", 3)
    assert confirmed("obstacle", 3)
    assert confirmed("drop-off", 4)
    assert confirmed("drop-off", 3, TrackerParams(drop_confirm_fraction=0.6))


def test_a_drop_off_closing_faster_than_a_walk_has_no_time_to_impact(rng):
    """A drop-off is static: it closes at the walker's own speed. A drop-off track whose distances
    fall at 2.8 m/s (a track hopping from one floor patch to a nearer one) gets no time to impact,
    while seen or coasting (``max_drop_closing_m_s``, 2 m/s); an obstacle closing at 2.8 m/s (a
    person walking towards the walker) and a drop-off approached at 1.2 m/s both get one."""
    def last_tti(kind, speed, frames=12, coast=2):
        tr = Tracker(10.0)
        for k in range(frames):
            states = tr.update([det(6.0 - speed * k / 10 + float(rng.normal(0, 0.02)), kind=kind)], k / 10)
        ttis = [states[0].tti_s]
        for k in range(frames, frames + coast):
            states = tr.update([], k / 10)
            ttis.append(states[0].tti_s if states else math.inf)
        return ttis

    assert all(math.isinf(v) for v in last_tti("drop-off", 2.8))
    fast = last_tti("obstacle", 2.8)
    assert fast[0] == pytest.approx((6.0 - 2.8 * 1.1) / 2.8, rel=0.1) and math.isfinite(fast[1])
    walk = last_tti("drop-off", 1.2)
    assert walk[0] == pytest.approx((6.0 - 1.2 * 1.1) / 1.2, rel=0.1) and math.isfinite(walk[1])


def test_a_track_leaving_below_the_view_is_predicted():
    tr = Tracker(10.0)
    for k in range(20):
        tr.update([det(4.0 - 0.12 * k, bottom=k == 19)], k / 10)
    states = tr.update([], 2.0)
    assert len(states) == 1 and states[0].coasting
    assert states[0].distance_m == pytest.approx(4.0 - 0.12 * 20, abs=0.05)
    # a drop-off whose edge is below the view only bounds the distance: the prediction goes on
    states = tr.update([det(1.9, kind="obstacle", bottom=True, bounded=True)], 2.1)
    assert states[0].distance_m == pytest.approx(4.0 - 0.12 * 21, abs=0.05)


def test_a_region_at_another_distance_is_another_track_not_a_fast_approach():
    """TrackerParams.speed_gate (off by default). A patch in the path seen at 5.5 m, then (0.3 s
    later, unseen between) another patch at 3.9 m, then 4.3 m: 1.6 m nearer in 0.3 s is more than a
    walking approach (max_closing_m_s) can close, so the second patch starts its own track, and
    nothing is confirmed with a time to impact. Without the speed gate the two join (the relative
    gate allows 0.5 m + 25 % of 5.5 m) and the jump reads as a closing speed. A real approach, seen
    every frame at 1.2 m/s, still passes the gate."""
    seen = [(0.0, 5.6), (0.1, 5.55), (0.2, 5.5), (0.5, 3.9), (0.6, 4.3), (0.7, 3.95), (0.8, 4.25)]
    # the gate alone: no cap on a drop-off's closing speed (the default cap, 2 m/s, also gives the
    # joined track no time to impact: test_a_drop_off_closing_faster_than_a_walk_has_no_time_to_impact)
    for gate, joined in ((True, False), (False, True)):
        tr = Tracker(10.0, TrackerParams(speed_gate=gate, max_drop_closing_m_s=math.inf))
        ids = set()
        for t, z in seen:
            states = tr.update([det(z, kind="drop-off")], t)
            ids |= {s.id for s in states}
        assert (len(ids) == 1) == joined
        assert math.isinf(states[-1].tti_s) != joined   # joined: the jump reads as an approach
    tr = Tracker(10.0, TrackerParams(speed_gate=True))
    for k in range(30):
        states = tr.update([det(6.0 - 0.12 * k, kind="drop-off")], k / 10)
    assert len({s.id for s in states}) == 1 and states[0].confirmed
    assert states[0].tti_s == pytest.approx((6.0 - 0.12 * 29) / 1.2, rel=0.1)


# ---- policy -------------------------------------------------------------------------------------
def state(id_, tti, bearing=0.0, kind="obstacle", in_path=True, confirmed=True):

    return TrackState(id_, kind, tti * 1.2, tti, 0.0, bearing, in_path, confirmed, False, None, False, None)


def test_policy_rate_pan_and_silence():
    p = Policy()
    assert p.rate(4.0, "obstacle") == pytest.approx(1.0) and p.rate(0.2, "obstacle") == pytest.approx(8.0)
    assert p.rate(0.2, "overhang") == pytest.approx(1 / (3 * 0.07))  # the burst caps the rate
    assert p.gains(0.0) == (1.0, 1.0) and p.gains(25.0) == (0.0, 1.0) and p.gains(-12.5) == (1.0, 0.5)
    wp = WarningPolicy()
    fw = wp.step([state(1, 6.0), state(2, 2.0, in_path=False), state(3, 1.0, confirmed=False)])
    assert fw.warnings == [] and fw.left.rate_hz == 0 and fw.right.rate_hz == 0


def test_policy_hysteresis():
    wp = WarningPolicy()
    assert wp.step([state(1, 4.3)]).warnings == []        # not yet: 4 s starts a warning
    assert len(wp.step([state(1, 3.9)]).warnings) == 1
    assert len(wp.step([state(1, 4.3)]).warnings) == 1    # ... and it lasts up to 4.5 s
    assert wp.step([state(1, 4.6)]).warnings == []


def test_several_warnings_each_channel_its_most_urgent():
    wp = WarningPolicy()
    fw = wp.step([state(1, 1.0, bearing=30.0), state(2, 3.0, bearing=-30.0), state(3, 2.0, kind="drop-off")])
    assert fw.right_track == 1 and fw.right.rate_hz == pytest.approx(4.0)
    assert fw.right.taps == TAPS["obstacle"]
    assert fw.left_track == 3 and fw.left.taps == TAPS["drop-off"] and fw.left_kind == "drop-off"


def test_wav_taps_in_the_right_ear(tmp_path):
    wp = WarningPolicy()
    frames = [wp.step([state(1, 2.0 - 0.1 * k, bearing=30.0)]) for k in range(10)]
    path = tmp_path / "w.wav"
    summary = render_wav(str(path), frames, [k / 10 for k in range(10)], 1.0)
    assert summary["left_taps"] == 0 and summary["right_taps"] >= 2
    with wave.open(str(path)) as w:
        assert w.getnchannels() == 2 and w.getframerate() == 16000
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2").reshape(-1, 2)
    assert np.abs(pcm[:, 0]).max() == 0 and np.abs(pcm[:, 1]).max() > 10000


def test_of_two_tracks_on_one_object_the_confirmed_approach_is_kept():
    """A patch at 2.4 m seen in 3 of every 5 frames (never confirmed as a drop-off) and a stair's
    edge seen from 3.6 m in every frame, closing at 1.2 m/s (confirmed, with a time to impact): when
    the edge comes within the merge distance of the patch, the patch has been seen in more frames,
    but the stair's track is the one kept, with its time to impact (it was the one dropped before
    2026-12-24, session 11)."""
    tr = Tracker(10.0)
    stair_id = None
    for k in range(17):
        t = k / 10
        dets = [det(2.4, kind="drop-off")] if k % 5 in (0, 2, 4) else []
        if k >= 9:
            dets.append(det(3.6 - 1.2 * (t - 0.9), kind="drop-off"))
        states = tr.update(dets, t)
        if k == 14:
            (stair,) = [s for s in states if s.distance_m > 2.7]
            assert stair.confirmed and math.isfinite(stair.tti_s)
            stair_id = stair.id
            assert len(states) == 2
    (kept,) = states
    assert kept.id == stair_id and kept.tti_s == pytest.approx((3.6 - 1.2 * 0.7) / 1.2, rel=0.1)
