"""Obstacle tracks over frames and their time to impact.

:class:`Tracker` associates regions over frames, confirms a track only when it is seen in most of the
recent frames (agreement over frames; a drop-off in nearly all of them), and estimates time to
impact from a robust straight-line fit of distance against time over the last ``window_s`` seconds
(Theil-Sen slope): TTI = distance / closing speed. A track that leaves through the bottom of the
image (the walker is about to reach it) is predicted along its fitted line for up to
``coast_bottom_s``.

A detection joins a track only within the gate around its prediction (``gate_m`` plus ``gate_rel``
of the distance) and, with ``speed_gate``, no farther from the track's last distance than
``gate_m`` plus what ``max_closing_m_s`` covers in the time since the track was last seen: a region
1.6 m nearer 0.3 s later is another region (a floor's mirror patch after another), not an approach
(off by default: docs/warning.md, 2026-12-21, session 8).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .obstacles import Detection, side_of

__all__ = ["TrackerParams", "Track", "TrackState", "Tracker"]


@dataclass(frozen=True)
class TrackerParams:
    window_s: float = 1.5         # distance history used for the closing speed
    min_fit_points: int = 4
    min_fit_span_s: float = 0.3
    confirm_s: float = 0.5        # agreement over frames: seen in ...
    confirm_fraction: float = 0.6  # ... this share of the frames of the last confirm_s (at least 3)
    drop_confirm_fraction: float = 0.8  # a drop-off's share: a gap in the floor is part of the static
                                        # scene, in every frame's map once in view; a glossy floor's
                                        # mirror patches flicker (docs/warning.md, 2026-12-24)
    max_miss_s: float = 0.35      # an unseen track lives this long ...
    coast_bottom_s: float = 2.0   # ... or this long when it left through the bottom of the image
    min_closing_m_s: float = 0.15  # slower closing: no impact expected
    significance: float = 3.0      # ... and the closing speed must be this many standard errors
    min_scatter_m: float = 0.02    # floor of the distance scatter behind the standard error
    max_closing_m_s: float = 3.0   # faster: not a walking approach, the fit is not trusted
    max_drop_closing_m_s: float = 2.0  # a drop-off is static: it closes at the walker's own speed, and
                                       # faster than a brisk walk is a track jumping between patches
    gate_m: float = 0.5
    gate_rel: float = 0.25
    speed_gate: bool = False       # a detection is no farther from the track's last distance than
                                   # gate_m plus max_closing_m_s times the time since it was seen
                                   # (measured 2026-12-21, warn8, and not adopted: off by default)


@dataclass
class Track:
    id: int
    kind: str
    history: list = field(default_factory=list)   # (t, distance, x, bearing, in_path, touches_bottom)
    seen: list = field(default_factory=list)      # times it was detected
    last_t: float = 0.0
    last_det: Detection | None = None
    slope: float | None = None
    intercept_t: float | None = None
    distance_m: float = math.inf
    tti_s: float = math.inf
    coasting: bool = False
    confirmed: bool = False
    kinds: dict = field(default_factory=dict)

    @property
    def x_m(self) -> float:
        return self.history[-1][2]

    @property
    def bearing_deg(self) -> float:
        return self.history[-1][3]

    @property
    def in_path(self) -> bool:
        recent = [hh[4] for hh in self.history[-3:]]
        return sum(recent) * 2 > len(recent)

    def state(self) -> TrackState:
        d = self.last_det
        return TrackState(self.id, self.kind, float(self.distance_m), float(self.tti_s), float(self.x_m),
                          float(self.bearing_deg), self.in_path, self.confirmed, self.coasting,
                          None if d is None else tuple(d.box), bool(self.history[-1][5]),
                          None if d is None else d.tag)


@dataclass(frozen=True)
class TrackState:
    """A track as it was after one frame (what the policy and the outputs see)."""

    id: int
    kind: str
    distance_m: float
    tti_s: float
    x_m: float
    bearing_deg: float
    in_path: bool
    confirmed: bool
    coasting: bool
    box: tuple | None
    touches_bottom: bool
    tag: str | None

    def as_dict(self) -> dict:
        tti = None if not math.isfinite(self.tti_s) else round(self.tti_s, 3)
        return {"id": self.id, "kind": self.kind, "distance_m": round(self.distance_m, 3),
                "x_m": round(self.x_m, 3), "bearing_deg": round(self.bearing_deg, 2),
                "side": side_of(self.bearing_deg), "tti_s": tti, "in_path": self.in_path,
                "confirmed": self.confirmed, "coasting": self.coasting,
                "box": None if self.box is None else [int(v) for v in self.box]}


def _standing(tr: Track) -> tuple:
    """Which of two tracks on one object to keep (:meth:`Tracker._merge`): the larger."""
    return (tr.confirmed, math.isfinite(tr.tti_s), len(tr.seen), -tr.id)


def _theil_sen(t: np.ndarray, y: np.ndarray):
    i, j = np.triu_indices(len(t), 1)
    dt = t[j] - t[i]
    ok = dt > 1e-9
    slope = float(np.median((y[j] - y[i])[ok] / dt[ok]))
    return slope, float(np.median(y - slope * t))


class Tracker:
    """Tracks of detections over frames; time to impact per track."""

    def __init__(self, fps: float, params: TrackerParams | None = None):
        if not (isinstance(fps, (int, float)) and fps > 0):
            raise ValueError(f"fps must be positive, not {fps!r}")
        self.fps = float(fps)
        self.p = params or TrackerParams()
        self.tracks: list[Track] = []
        self._next = 1

    def _predict(self, tr: Track, t: float) -> float:
        if tr.slope is not None:
            return tr.intercept_t + tr.slope * t
        return tr.history[-1][1]

    def update(self, dets: list, t: float) -> list:
        """Feed one frame's detections at time ``t``; returns the live tracks' states."""
        p = self.p
        pairs = []
        for ti, tr in enumerate(self.tracks):
            zp = self._predict(tr, t)
            xp = tr.history[-1][2]
            fam_tr = tr.kind == "drop-off"
            for di, d in enumerate(dets):
                if (d.kind == "drop-off") != fam_tr:
                    continue
                gz = p.gate_m + p.gate_rel * max(zp, 0.0)
                if p.speed_gate and abs(d.distance_m - tr.history[-1][1]) > \
                        p.gate_m + p.max_closing_m_s * max(t - tr.last_t, 0.0):
                    continue   # no walking approach moves a thing that far in that time: another region
                dz, dx = abs(d.distance_m - zp), abs(d.x_m - xp)
                if dz <= gz and dx <= p.gate_m + 0.1 * max(zp, 0.0):
                    pairs.append((dz / gz + dx / (p.gate_m + 0.1 * max(zp, 0.0)), ti, di))
        pairs.sort()
        used_t, used_d = set(), set()
        for _, ti, di in pairs:
            if ti in used_t or di in used_d:
                continue
            used_t.add(ti)
            used_d.add(di)
            self._add(self.tracks[ti], dets[di], t)
        for di, d in enumerate(dets):
            if di not in used_d:
                tr = Track(self._next, d.kind)
                self._next += 1
                self._add(tr, d, t)
                self.tracks.append(tr)
        alive = []
        for ti, tr in enumerate(self.tracks):
            if ti not in used_t and tr.last_t < t:
                gap = t - tr.last_t
                left_below = tr.history[-1][5] and tr.slope is not None and tr.slope < -p.min_closing_m_s
                limit = p.coast_bottom_s if left_below else p.max_miss_s
                if gap > limit:
                    continue
                tr.coasting = True
                zp = self._predict(tr, t)
                if left_below and zp <= 0:
                    continue
                tr.distance_m = zp
                closing = -tr.slope if tr.slope is not None else 0.0
                tr.tti_s = zp / closing if self._approaching(tr, closing) else math.inf
            self._confirm(tr, t)
            alive.append(tr)
        self.tracks = self._merge(alive)
        return [tr.state() for tr in self.tracks]

    def drop_off_ahead(self, t: float) -> float | None:
        """Where the nearest confirmed in-path drop-off's edge is expected at time ``t`` (m, along
        its fitted line), or None: the walker's own floor ends there."""
        ahead = [self._predict(tr, t) for tr in self.tracks
                 if tr.kind == "drop-off" and tr.confirmed and tr.in_path]
        ahead = [z for z in ahead if math.isfinite(z)]
        return max(min(ahead), 0.0) if ahead else None

    def _merge(self, tracks: list) -> list:
        """Two tracks on one object (born from a split region): keep the confirmed one, then the one
        with an approach (a time to impact), then the one seen in more frames, then the older."""
        p = self.p
        drop = set()
        for i, a in enumerate(tracks):
            for b in tracks[i + 1:]:
                if a.id in drop or b.id in drop or (a.kind == "drop-off") != (b.kind == "drop-off"):
                    continue
                za, zb = a.distance_m, b.distance_m
                if not (math.isfinite(za) and math.isfinite(zb)):
                    continue
                if abs(za - zb) <= 0.5 * (p.gate_m + p.gate_rel * min(za, zb)) and abs(a.x_m - b.x_m) <= 0.3:
                    young = a if _standing(a) < _standing(b) else b
                    drop.add(young.id)
        return [tr for tr in tracks if tr.id not in drop]

    def _add(self, tr: Track, d: Detection, t: float):
        p = self.p
        if d.bounded and tr.slope is not None:
            # seen, but its near edge is below the view: keep predicting, the detection only bounds it
            tr.seen.append(t)
            tr.last_t = t
            tr.last_det = d
            tr.coasting = False
            zp = self._predict(tr, t)
            tr.distance_m = max(min(zp, d.distance_m), 0.0)
            tr.tti_s = tr.distance_m / -tr.slope if self._approaching(tr, -tr.slope) else math.inf
            tr.history[-1] = tr.history[-1][:5] + (True,)
            return
        tr.history.append((t, d.distance_m, d.x_m, d.bearing_deg, d.in_path, d.touches_bottom))
        tr.history = [hh for hh in tr.history if hh[0] > t - p.window_s - 1e-9]
        tr.seen.append(t)
        tr.seen = [s for s in tr.seen if s > t - max(p.window_s, p.confirm_s) - 1e-9]
        tr.kinds[d.kind] = tr.kinds.get(d.kind, 0) + 1
        tr.kind = max(tr.kinds, key=tr.kinds.get)
        tr.last_t = t
        tr.last_det = d
        tr.coasting = False
        ts = np.array([hh[0] for hh in tr.history])
        zs = np.array([hh[1] for hh in tr.history])
        tr.slope = None
        tr.tti_s = math.inf
        tr.distance_m = d.distance_m
        if len(ts) >= p.min_fit_points and ts[-1] - ts[0] >= p.min_fit_span_s - 1e-9:
            slope, icpt = _theil_sen(ts, zs)
            closing = -slope
            # the approach must stand out of the scatter: closing speed >= k standard errors
            resid = zs - (icpt + slope * ts)
            scatter = max(1.4826 * float(np.median(np.abs(resid - np.median(resid)))), p.min_scatter_m)
            se = scatter / math.sqrt(float(np.sum((ts - ts.mean()) ** 2)))
            if closing <= p.max_closing_m_s:
                tr.slope, tr.intercept_t = slope, icpt
                tr.distance_m = max(icpt + slope * t, 0.0)
                if closing >= p.significance * se and self._approaching(tr, closing):
                    tr.tti_s = tr.distance_m / closing

    def _approaching(self, tr: Track, closing: float) -> bool:
        """Does a closing speed (m/s) mean an approach, with a time to impact? At least
        ``min_closing_m_s``; for a drop-off at most ``max_drop_closing_m_s``."""
        p = self.p
        return closing >= p.min_closing_m_s and (tr.kind != "drop-off" or closing <= p.max_drop_closing_m_s)

    def _confirm(self, tr: Track, t: float):
        p = self.p
        n_win = max(3, int(round(p.confirm_s * self.fps)))
        recent = [s for s in tr.seen if s > t - n_win / self.fps + 1e-9]
        share = p.drop_confirm_fraction if tr.kind == "drop-off" else p.confirm_fraction
        tr.confirmed = tr.confirmed or len(recent) >= max(3, math.ceil(share * n_win))
