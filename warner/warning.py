"""The warning policy: from tracked obstacles to the two vibrators (or a stereo sound), and the chain
disparity -> detections -> tracks -> warnings for one frame after another.

Policy (section 4.3 of the paper: tapping frequency for time to impact, left/right intensity for
direction), with the defaults of :class:`Policy`:

* **What is warned.** A confirmed track in the walking corridor whose time to impact is at most
  ``warn_tti_s`` (4 s, 4.8 m at 1.2 m/s). Once warned it stays warned while its time to impact is
  at most ``release_tti_s`` (4.5 s), also while it is briefly unseen or has left through the bottom
  of the view (the tracker predicts it). Tracks beside the path, receding or standing still are not
  warned.
* **Tap rate.** ``taps_to_impact / TTI`` bursts per second (4 taps before the impact), between 1 Hz
  (TTI 4 s) and 8 Hz (TTI 0.5 s); a longer burst caps the rate so bursts never run into each other.
* **Kind.** One tap per burst for an obstacle, two for a drop-off, three for an overhang; in the
  sound, a 880 Hz click for an obstacle, 440 Hz for a drop-off, 1760 Hz for an overhang.
* **Direction.** The bearing pans the intensity: with ``p = clip(bearing / 25 deg, -1, 1)`` the left
  channel gets ``min(1, 1 - p)`` and the right ``min(1, 1 + p)``: straight ahead both tap fully, an
  obstacle 25 degrees or more to the right taps only on the right.
* **Several warnings.** Each channel follows the most urgent warning (smallest TTI; ties: drop-off,
  overhang, obstacle) among those that reach it with a gain of at least ``min_gain`` (0.2). So an
  urgent obstacle on the right and a later one on the left tap on their own sides at their own rates.
* **Silence.** No warning, no tap: a clear path is silent.
* **Why.** Every track's record says why it is warned or not (``reason``): not confirmed yet,
  beside the path, not approaching, a time to impact beyond the limit, coasting unseen.

The chain (:class:`WarningChain`) estimates the ground in every frame first (:mod:`warner.ground`:
pitch, roll and camera height from the map) and detects against that ground; with
``estimate_ground=False`` it keeps the camera it was given.
"""

from __future__ import annotations

import math
import wave
from dataclasses import dataclass, field

import numpy as np

from golden.haptic import SILENT, ChannelCommand, HapticConfig, frame_writes, tap_intervals

from .camera import Camera
from .ground import GroundEstimate, GroundEstimator, GroundParams
from .obstacles import DetectorParams, detect, side_of, trusted
from .tracking import Tracker, TrackerParams

__all__ = ["Policy", "HazardWarning", "FrameWarning", "WarningPolicy", "WarningChain", "FrameOutput",
           "render_wav", "TONE_HZ", "TAPS"]

TAPS = {"obstacle": 1, "drop-off": 2, "overhang": 3}
TONE_HZ = {"obstacle": 880.0, "drop-off": 440.0, "overhang": 1760.0}
_PRIORITY = {"drop-off": 0, "overhang": 1, "obstacle": 2}


@dataclass(frozen=True)
class Policy:
    warn_tti_s: float = 4.0
    release_tti_s: float = 4.5
    taps_to_impact: float = 4.0
    min_rate_hz: float = 1.0
    max_rate_hz: float = 8.0
    full_pan_deg: float = 25.0
    min_gain: float = 0.2
    tap_on_ms: float = 30.0
    tap_gap_ms: float = 40.0

    def rate(self, tti_s: float, kind: str) -> float:
        burst_s = TAPS[kind] * (self.tap_on_ms + self.tap_gap_ms) * 1e-3
        hi = min(self.max_rate_hz, 1.0 / burst_s)
        return float(np.clip(self.taps_to_impact / max(tti_s, 1e-3), self.min_rate_hz, hi))

    def gains(self, bearing_deg: float) -> tuple:
        p = float(np.clip(bearing_deg / self.full_pan_deg, -1.0, 1.0))
        return min(1.0, 1.0 - p), min(1.0, 1.0 + p)


@dataclass
class HazardWarning:
    track: int
    kind: str
    distance_m: float
    tti_s: float
    bearing_deg: float
    rate_hz: float
    gain_left: float
    gain_right: float

    def as_dict(self) -> dict:
        return {"track": self.track, "kind": self.kind, "distance_m": round(self.distance_m, 3),
                "tti_s": round(self.tti_s, 3), "bearing_deg": round(self.bearing_deg, 2),
                "side": side_of(self.bearing_deg), "rate_hz": round(self.rate_hz, 3),
                "gain_left": round(self.gain_left, 3), "gain_right": round(self.gain_right, 3)}


@dataclass
class FrameWarning:
    warnings: list
    left: ChannelCommand
    right: ChannelCommand
    left_track: int | None = None
    right_track: int | None = None
    left_kind: str | None = None
    right_kind: str | None = None
    reasons: dict = field(default_factory=dict)   # track id -> why it is warned or not

    def channels(self) -> dict:
        out = {}
        for name, cmd, trk, kind in (("left", self.left, self.left_track, self.left_kind),
                                     ("right", self.right, self.right_track, self.right_kind)):
            out[name] = {"rate_hz": round(cmd.rate_hz, 3), "intensity": round(cmd.intensity, 3),
                         "taps": cmd.taps if cmd.rate_hz > 0 else 0, "kind": kind, "track": trk}
        return out


class WarningPolicy:
    """Applies :class:`Policy` frame by frame (it remembers which tracks are being warned)."""

    def __init__(self, policy: Policy | None = None):
        self.p = policy or Policy()
        self.active: set = set()

    def step(self, tracks) -> FrameWarning:
        p = self.p
        warns = []
        now = set()
        why = {}
        for tr in tracks:
            if not tr.confirmed:
                why[tr.id] = "not warned: not confirmed yet (seen in too few of the recent frames)"
                continue
            if not tr.in_path:
                why[tr.id] = "not warned: beside the walking path"
                continue
            if not math.isfinite(tr.tti_s):
                why[tr.id] = "not warned: not approaching (no significant closing speed)"
                continue
            limit = p.release_tti_s if tr.id in self.active else p.warn_tti_s
            if tr.coasting and tr.id not in self.active:
                why[tr.id] = "not warned: unseen in this frame and not warned before"
                continue
            if tr.tti_s > limit:
                why[tr.id] = f"not warned: time to impact {tr.tti_s:.1f} s > {limit:g} s"
                continue
            why[tr.id] = (f"warned: in the path, time to impact {tr.tti_s:.1f} s <= {limit:g} s"
                          + (" (predicted while unseen)" if tr.coasting else ""))
            now.add(tr.id)
            gl, gr = p.gains(tr.bearing_deg)
            warns.append(HazardWarning(tr.id, tr.kind, tr.distance_m, tr.tti_s, tr.bearing_deg,
                                 p.rate(tr.tti_s, tr.kind), gl, gr))
        self.active = now
        out = FrameWarning(warns, SILENT, SILENT, reasons=why)
        for side in ("left", "right"):
            cands = [w for w in warns if (w.gain_left if side == "left" else w.gain_right) >= p.min_gain]
            if not cands:
                continue
            w = min(cands, key=lambda w: (w.tti_s, _PRIORITY[w.kind]))
            gain = w.gain_left if side == "left" else w.gain_right
            setattr(out, side, ChannelCommand(w.rate_hz, gain, TAPS[w.kind]))
            setattr(out, f"{side}_track", w.track)
            setattr(out, f"{side}_kind", w.kind)
        return out


@dataclass
class FrameOutput:
    t_s: float
    detections: object      # FrameDetections
    tracks: list
    warning: FrameWarning
    ground: GroundEstimate | None = None
    n_detections: int | None = None

    def as_dict(self, frame: int) -> dict:
        """The frame's record: the ground, the confirmed tracks and the unconfirmed ones in the
        path (each with why it is warned or not), the warnings and the two channels."""
        warned = {w.track for w in self.warning.warnings}
        obstacles = []
        for tr in self.tracks:
            if not (tr.confirmed or tr.in_path):
                continue
            d = tr.as_dict()
            d["warned"] = tr.id in warned
            d["reason"] = self.warning.reasons.get(tr.id, "")
            obstacles.append(d)
        n = self.n_detections if self.detections is None else len(self.detections.detections)
        out = {"frame": frame, "t_s": round(self.t_s, 4)}
        if self.ground is not None:
            out["ground"] = self.ground.as_dict()
        out.update({"obstacles": obstacles, "warnings": [w.as_dict() for w in self.warning.warnings],
                    "channels": self.warning.channels(), "detections": n})
        return out


@dataclass
class WarningChain:
    """Disparity maps in, warnings out: detection, tracking over frames, the policy."""

    camera: Camera
    fps: float
    detector: DetectorParams = field(default_factory=DetectorParams)
    tracker: TrackerParams = field(default_factory=TrackerParams)
    policy: Policy = field(default_factory=Policy)
    ground: GroundParams = field(default_factory=GroundParams)
    estimate_ground: bool = True   # False: the camera's pitch, roll and height are taken as they are
    prior_given: bool = False      # the camera's pose was given by the user (a prior, not a default)

    def __post_init__(self):
        self._tracker = Tracker(self.fps, self.tracker)
        self._policy = WarningPolicy(self.policy)
        self._ground = GroundEstimator(self.camera, self.fps, self.ground, self.prior_given)

    def step(self, disparity, rows, t_s: float, left=None, right=None, tagger=None) -> FrameOutput:
        """One frame: its disparity rows (image rows ``rows``), time, the images' same rows;
        ``tagger`` (evaluation only) names each detection from the ground truth before it is tracked."""
        rows = np.arange(np.shape(disparity)[0]) if rows is None else np.asarray(rows)
        robust = self.detector.rule == "robust"
        d = trusted(disparity, rows, self.detector, left, right) if robust else disparity
        mcs = self.detector.col_step if robust else 1
        g = None
        if self.estimate_ground:
            # with fit_before_drop_off: the floor beyond a drop-off's edge ahead is not the walker's
            edge = self._tracker.drop_off_ahead(t_s) if self.ground.fit_before_drop_off else None
            g = self._ground.update(d, rows, t_s, mcs, drop_off_m=edge)
        cam = self.camera if g is None else g.camera(self.camera)
        dets = detect(d, cam, rows, self.detector, left, right, prepared=robust)
        if tagger is not None:
            tagger(dets)
        tracks = self._tracker.update(dets.detections, t_s)
        return FrameOutput(t_s, dets, tracks, self._policy.step(tracks), g, len(dets.detections))


# ---- sound -----------------------------------------------------------------------------------------
def render_wav(path: str, frames: list, times, duration_s: float, rate: int = 16000,
               policy: Policy | None = None) -> dict:
    """Write the warnings as a stereo 16-bit WAV: each tap a short tone burst in its ear.

    ``frames`` are :class:`FrameWarning` objects shown from ``times[k]``. The tap timing is the
    haptic driver's pulse train (:func:`golden.haptic.tap_intervals`, at 1 ms ticks), so the sound and
    the vibrators agree tap for tap. Returns a summary (taps per channel, seconds).
    """
    p = policy or Policy()
    hcfg = HapticConfig(clock_hz=1000, tick_div=1, pwm_div=1, tap_on_ms=p.tap_on_ms, tap_gap_ms=p.tap_gap_ms)
    n_ms = int(math.ceil(duration_s * 1000)) + 1
    edges = [int(round(t * 1000)) for t in times]
    writes = frame_writes([(f.left, f.right) for f in frames], edges, hcfg)
    n = int(math.ceil(duration_s * rate))
    audio = np.zeros((n, 2), dtype=np.float64)
    summary = {"seconds": round(duration_s, 3), "rate_hz": rate}
    times = np.asarray(times, dtype=np.float64)
    for ch, side in enumerate(("left", "right")):
        taps = tap_intervals(writes, n_ms, hcfg, ch)
        summary[f"{side}_taps"] = len(taps)
        for a, b, duty in taps:
            k = max(0, int(np.searchsorted(times, a / 1000.0, side="right")) - 1)
            kind = getattr(frames[k], f"{side}_kind") or "obstacle"
            s0, s1 = int(a * rate / 1000), min(n, int(b * rate / 1000))
            if s1 <= s0:
                continue
            tt = np.arange(s1 - s0) / rate
            ramp = min(len(tt) // 2, int(0.004 * rate))
            env = np.ones(len(tt))
            if ramp > 0:
                r = 0.5 - 0.5 * np.cos(np.linspace(0, math.pi, ramp))
                env[:ramp], env[-ramp:] = r, r[::-1]
            audio[s0:s1, ch] += 0.7 * duty / hcfg.pwm_levels * env * np.sin(2 * math.pi * TONE_HZ[kind] * tt)
    pcm = (np.clip(audio, -1, 1) * 32767).astype("<i2")
    with wave.open(path, "wb") as w:
        w.setnchannels(2)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(pcm.tobytes())
    return summary
