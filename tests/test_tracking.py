"""Tracker association from hand-made detections (no scene)."""

from warner.obstacles import Detection
from warner.tracking import Tracker, TrackerParams


def _det(z, x=0.0, kind="drop-off"):
    return Detection(kind, z, x, 0.0, True, (0, 0, 10, 10), 1000, -0.5, -0.2, False, 1)


def test_static_region_does_not_join_an_approaching_track():
    """An edge approached at 1.2 m/s is missed for one frame while a static region 0.9 m farther is
    seen: the edge's track must not take it (the jump is not a walking approach), with the motion
    gate; the old relative gate (25 % of the distance) lets it through."""
    for gate, joins in ((True, False), (False, True)):
        tr = Tracker(10.0, TrackerParams(motion_gate=gate))
        for k in range(6):
            tr.update([_det(4.8 - 0.12 * k)], k / 10)
        states = tr.update([_det(4.8 - 0.12 * 6 + 0.9)], 0.6)
        assert (len(states) == 1) is joins     # not joined: the static region is a track of its own


def test_motion_gate_keeps_a_noisy_approach():
    """A far approach with 0.3 m of scatter stays one track (the gate widens with the track's scatter)."""
    tr = Tracker(10.0)
    noise = [0.0, 0.3, -0.3, 0.25, -0.25, 0.3, -0.3, 0.2, -0.2, 0.3]
    for k, e in enumerate(noise):
        tr.update([_det(7.5 - 0.12 * k + e)], k / 10)
    assert len(tr.tracks) == 1
