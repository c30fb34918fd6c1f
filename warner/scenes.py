"""Textured stereo walking sequences with exact ground truth, for the warning chain.

A small ray caster renders what the glasses' two cameras (:class:`warner.camera.Camera`) see while a
person walks at ``speed`` m/s through a scene of planar patches and cylinders covered with real
photographic textures from scikit-image (``brick``, ``gravel``, ``grass``, ``moon``, ``camera`` and
crops of the Middlebury motorcycle photo; all ship in the wheel, nothing is downloaded).

Per frame it returns the left and right 8-bit grey images, the exact left-view disparity of every
pixel centre (``f * B / depth``, with the rendered head pose), the id of the surface each pixel sees,
and the hazard tracks: for each hazard its distance along the walking direction, time to impact at
the walking speed, bearing from the head's direction, whether it lies in the walking corridor, and
how many pixels of it are in view.

What makes matching hard on purpose: textures are photographs (repetitive brick, weak-texture
"moon" ceilings), mip-mapped and supersampled 2x2 per pixel; each camera adds Gaussian noise
(sigma ``noise``) and the right camera has a gain and an offset (``gain_right``, ``offset_right``);
glossy floors reflect the ceiling lights as glare, which each camera sees at a different place
(the mirror image of the lamp lies below the floor); the head bobs 2 cm and pitches +-0.7 degrees
at the step rate and yaws +-1 degree at half of it.

Head motions (:data:`HEAD_MOTIONS`, ``make_scene(..., head=NAME)``; without one the camera's own
pitch, 13.4 degrees down by default, and the gait above):

``level``    the cameras level (pitch 0), the gait above
``pitched``  a head held down by a fixed 3-20 degrees (drawn from the seed), the gait above
``bobbing``  pitch 10 +- 4 degrees and height +- 3 cm at the step rate (1.8 Hz), yaw +-1 degree
``rolled``   pitch 5-15 degrees, a roll of 2-5 degrees to either side swaying +-1 degree at half the
             step rate, the gait above

Scenes (:data:`SCENES`; every size and place drawn from ``seed`` within stated ranges):

``bin``       a hallway with a waste bin in the walking path (the paper's figure 9)
``wall``      a wall close on one side that the walker drifts toward at 5-9 degrees
``branch``    outdoors, a branch across the path at head height (an overhang a cane misses)
``step``      a hallway ending in a descending stair, 3-4 steps of 15-19 cm (a drop-off)
``corridor``  a clear corridor, 20 s of walking with nothing in the way
``person``    a hallway with a person (1.55-1.90 m tall) standing in the walking path
``doorway``   a wall across the hallway with a door opening 0.85-1.0 m wide on the walking line: the
              walker passes through, nothing to warn

Coordinates: ``x`` right, ``y`` up (the floor is y = 0), ``z`` forward (the walking direction).
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from dataclasses import dataclass, field

import cv2
import numpy as np
from skimage import data

from .camera import Camera

__all__ = ["TEXTURES", "SCENES", "HEAD_MOTIONS", "Quad", "Cylinder", "Hazard", "Scene", "Frame", "texture",
           "make_scene", "render", "truth", "head_truth", "write_sequence", "CORRIDOR_HALF_WIDTH_M"]

#: Half-width of the walking corridor (m): shoulders of 45 cm and 7.5 cm to spare on each side.
CORRIDOR_HALF_WIDTH_M = 0.30

TEXTURES = ("brick", "gravel", "grass", "moon", "camera", "motorcycle")


# ---- textures ------------------------------------------------------------------------------------
@functools.cache
def texture(name: str) -> tuple:
    """Mip-map pyramid (float32 0..1, level 0 first) of a scikit-image texture."""
    if name == "motorcycle":
        img = cv2.cvtColor(data.stereo_motorcycle()[0], cv2.COLOR_RGB2GRAY)[:, 100:612]
        img = cv2.resize(img, (512, 512), interpolation=cv2.INTER_AREA)
    elif name in TEXTURES:
        img = getattr(data, name)()
    else:
        raise ValueError(f"unknown texture {name!r}; textures are {', '.join(TEXTURES)}")
    img = np.asarray(img, dtype=np.float32) / 255.0
    levels = [img]
    while min(levels[-1].shape) > 8:
        levels.append(cv2.pyrDown(levels[-1]))
    return tuple(levels)


def _sample(name: str, tu: np.ndarray, tv: np.ndarray, level: np.ndarray) -> np.ndarray:
    """Trilinear lookup with wrap-around of texel coordinates (level 0 texels) at mip ``level``."""
    pyr = texture(name)
    out = np.zeros(tu.shape, dtype=np.float32)
    lv = np.clip(level, 0, len(pyr) - 1)
    lo = np.floor(lv).astype(np.int64)
    frac = (lv - lo).astype(np.float32)
    for k in np.unique(lo):
        sel = np.flatnonzero(lo == k)
        vals = []
        for j in (k, min(k + 1, len(pyr) - 1)):
            img = pyr[j]
            h, w = img.shape
            s = 2.0 ** j
            mu = np.mod(tu[sel] / s, w).astype(np.float32)
            mv = np.mod(tv[sel] / s, h).astype(np.float32)
            n = len(sel)
            pad = (-n) % 1024
            mu = np.concatenate([mu, np.zeros(pad, np.float32)]).reshape(-1, 1024)
            mv = np.concatenate([mv, np.zeros(pad, np.float32)]).reshape(-1, 1024)
            vals.append(cv2.remap(img, mu, mv, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP).reshape(-1)[:n])
        f = frac[sel]
        out[sel] = vals[0] * (1 - f) + vals[1] * f
    return out


# ---- primitives ----------------------------------------------------------------------------------
def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


@dataclass(frozen=True)
class Quad:
    """A rectangle ``p0 + a * eu + b * ev``, 0 <= a <= su, 0 <= b <= sv (sizes may be inf)."""

    p0: tuple
    eu: tuple
    ev: tuple
    su: float
    sv: float
    tex: str
    texel_m: float
    albedo: float
    oid: int
    gloss: float = 0.0
    offset: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class Cylinder:
    """A cylinder of ``radius`` around the axis ``a + s * w``, 0 <= s <= length, with a cap at s = length."""

    a: tuple
    w: tuple
    radius: float
    length: float
    tex: str
    texel_m: float
    albedo: float
    oid: int
    cap: bool = True
    offset: tuple = (0.0, 0.0)


@dataclass(frozen=True)
class Hazard:
    """Something the walker must be told about.

    ``kind`` is ``obstacle``, ``overhang`` or ``drop-off``; ``oids`` the surface ids that belong to it;
    ``near`` is (x, z, unused): z where the walker first reaches it inside the walking corridor, x the
    middle of its part inside the corridor there; None if it is never in the corridor;
    ``clutter`` marks structure beside the path (corridor walls) that must not raise a warning.
    """

    name: str
    kind: str
    oids: tuple
    near: tuple | None
    clutter: bool = False


@dataclass(frozen=True)
class Light:
    pos: tuple
    power: float


@dataclass
class Scene:
    name: str
    seed: int
    fps: float
    duration_s: float
    camera: Camera
    speed: float
    prims: list
    hazards: list
    lights: list = field(default_factory=list)
    noise: float = 2.0
    gain_right: float = 0.9
    offset_right: float = 8.0
    bob_m: float = 0.02
    pitch_jitter_deg: float = 0.7
    yaw_jitter_deg: float = 1.0
    step_hz: float = 1.8
    roll_jitter_deg: float = 0.0      # roll sway at half the step rate, on top of the camera's roll
    head: str | None = None           # the head motion (HEAD_MOTIONS) the scene was made with
    exposure: float = 1.0
    sky: str | None = None
    description: str = ""

    @property
    def n_frames(self) -> int:
        return int(math.floor(self.duration_s * self.fps + 1e-9)) + 1

    def times(self) -> np.ndarray:
        return np.arange(self.n_frames) / self.fps

    def pose(self, t: float) -> dict:
        """Rig centre (x, y, z), pitch, yaw and roll (radians) of the head at time t."""
        ph = 2 * math.pi * self.step_hz * t
        y = self.camera.height_m + self.bob_m * math.sin(ph)
        pitch = self.camera.pitch + math.radians(self.pitch_jitter_deg) * math.sin(ph + 1.1)
        yaw = math.radians(self.yaw_jitter_deg) * math.sin(0.5 * ph + 0.4)
        roll = self.camera.roll + math.radians(self.roll_jitter_deg) * math.sin(0.5 * ph + 2.0)
        return {"pos": np.array([0.0, y, self.speed * t]), "pitch": pitch, "yaw": yaw, "roll": roll}

    def baseline_half(self, pose: dict) -> np.ndarray:
        """Half the baseline as a world vector (rig centre to the right camera) at a pose."""
        yaw, pitch, roll = pose["yaw"], pose["pitch"], pose["roll"]
        # the camera's x axis: rolled (its right end down by sin(roll)), then pitched, then yawed
        x, down, fwd = math.cos(roll), math.sin(roll) * math.cos(pitch), -math.sin(roll) * math.sin(pitch)
        v = np.array([x * math.cos(yaw) + fwd * math.sin(yaw), -down,
                      -x * math.sin(yaw) + fwd * math.cos(yaw)])
        return v * self.camera.baseline_m / 2

    def describe(self) -> dict:
        return {"name": self.name, "seed": self.seed, "fps": self.fps, "duration_s": self.duration_s,
                "frames": self.n_frames, "speed_m_s": self.speed, "camera": self.camera.describe(),
                "noise_sigma": self.noise, "gain_right": self.gain_right, "offset_right": self.offset_right,
                "head_bob_m": self.bob_m, "pitch_jitter_deg": self.pitch_jitter_deg,
                "yaw_jitter_deg": self.yaw_jitter_deg, "roll_jitter_deg": self.roll_jitter_deg,
                "head": self.head, "description": self.description,
                "hazards": [{"name": h.name, "kind": h.kind, "in_path": h.near is not None,
                             "clutter": h.clutter} for h in self.hazards]}


# ---- ray casting ---------------------------------------------------------------------------------
def _rays(cam: Camera, pitch: float, yaw: float, rows, ss: int, roll: float = 0.0):
    """Unnormalised world directions with unit depth along the optical axis, (N, 3) each."""
    offs = (np.arange(ss) + 0.5) / ss - 0.5
    u = (np.arange(cam.width)[:, None] + offs[None, :]).reshape(-1)
    v = (np.asarray(rows, dtype=np.float64)[:, None] + offs[None, :]).reshape(-1)
    rx = (u - cam.cx) / cam.focal_px
    ry = (v - cam.cy) / cam.focal_px
    rx, ry = np.meshgrid(rx, ry)  # (rows*ss, W*ss)
    shape = rx.shape
    if roll:
        cr, sr = math.cos(roll), math.sin(roll)
        rx, ry = rx * cr - ry * sr, rx * sr + ry * cr
    c, s = math.cos(pitch), math.sin(pitch)
    down = ry * c + s
    fwd = c - ry * s
    cy_, sy_ = math.cos(yaw), math.sin(yaw)
    x = rx * cy_ + fwd * sy_
    z = -rx * sy_ + fwd * cy_
    d = np.stack([x.reshape(-1), -down.reshape(-1), z.reshape(-1)], axis=1).astype(np.float32)
    return d, shape


def _cast(prims, o: np.ndarray, d: np.ndarray):
    """Nearest hit of every ray: depth t, primitive index, texture coords (m), cosine of incidence."""
    n = len(d)
    best = np.full(n, np.inf)
    idx = np.full(n, -1, dtype=np.int64)
    tu = np.zeros(n)
    tv = np.zeros(n)
    cos = np.ones(n)
    normals = np.zeros((n, 3))
    dn = np.sqrt(np.einsum("ij,ij->i", d, d))
    for k, p in enumerate(prims):
        if isinstance(p, Quad):
            nrm = np.cross(p.eu, p.ev)
            den = d @ nrm
            with np.errstate(divide="ignore", invalid="ignore"):
                t = ((np.asarray(p.p0) - o) @ nrm) / den
            ok = np.isfinite(t) & (t > 1e-6) & (t < best)
            cand = np.flatnonzero(ok)
            hit = o + t[cand, None] * d[cand] - np.asarray(p.p0)
            a = hit @ np.asarray(p.eu)
            b = hit @ np.asarray(p.ev)
            inside = (a >= 0) & (a <= p.su) & (b >= 0) & (b <= p.sv)
            cand, a, b = cand[inside], a[inside], b[inside]
            best[cand] = t[cand]
            idx[cand] = k
            tu[cand], tv[cand] = a, b
            cos[cand] = np.abs(den[cand]) / dn[cand]
            normals[cand] = nrm
        else:
            w = np.asarray(p.w)
            oc = o - np.asarray(p.a)
            dw = d @ w
            dp = d - dw[:, None] * w
            ocp = oc - (oc @ w) * w
            A = np.einsum("ij,ij->i", dp, dp)
            B = 2 * dp @ ocp
            C = ocp @ ocp - p.radius ** 2
            disc = B * B - 4 * A * C
            hitmask = (disc > 0) & (A > 1e-12)
            sq = np.sqrt(np.where(hitmask, disc, 0))
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(hitmask, (-B - sq) / (2 * A), np.inf)
            s_ax = oc @ w + t * dw
            ok = hitmask & (t > 1e-6) & (t < best) & (s_ax >= 0) & (s_ax <= p.length)
            cand = np.flatnonzero(ok)
            hit = o + t[cand, None] * d[cand] - np.asarray(p.a)
            radial = hit - (hit @ w)[:, None] * w
            e1 = _unit(np.cross(w, [0.0, 0.0, 1.0]) if abs(w[2]) < 0.9 else np.cross(w, [1.0, 0.0, 0.0]))
            e2 = np.cross(w, e1)
            ang = np.arctan2(radial @ e2, radial @ e1)
            best[cand] = t[cand]
            idx[cand] = k
            tu[cand] = ang * p.radius
            tv[cand] = s_ax[cand]
            nr = radial / p.radius
            cos[cand] = np.abs(np.einsum("ij,ij->i", nr, d[cand])) / dn[cand]
            normals[cand] = nr
            if p.cap:
                top = np.asarray(p.a) + p.length * w
                with np.errstate(divide="ignore", invalid="ignore"):
                    tc = ((top - o) @ w) / dw
                ok = np.isfinite(tc) & (tc > 1e-6) & (tc < best)
                cand = np.flatnonzero(ok)
                hit = o + tc[cand, None] * d[cand] - top
                inside = np.einsum("ij,ij->i", hit, hit) <= p.radius ** 2
                cand, hit = cand[inside], hit[inside]
                best[cand] = tc[cand]
                idx[cand] = k
                tu[cand], tv[cand] = hit @ e1, hit @ e2
                cos[cand] = np.abs(dw[cand]) / dn[cand]
                normals[cand] = w
    return best, idx, tu, tv, np.maximum(cos, 0.05), normals


_SUN = _unit([0.3, 1.0, -0.4])
#: Sharpness of the ceiling lamps' reflection on glossy floors (Blinn-Phong exponent).
GLARE_EXPONENT = 800


def _shade(scene: Scene, prims, o, d, t, idx, tu, tv, cos, normals, f_eff):
    n = len(t)
    out = np.full(n, 0.35, dtype=np.float32)  # anything missed: a dim distant background, or the sky
    miss = np.flatnonzero(idx < 0)
    if scene.sky and len(miss):
        dm = d[miss].astype(np.float64)
        az = np.arctan2(dm[:, 0], dm[:, 2])
        el = np.arctan2(dm[:, 1], np.hypot(dm[:, 0], dm[:, 2]))
        per_rad = 400.0  # sky texels per radian: clouds a few degrees across
        level = np.full(len(miss), np.log2(max(per_rad / f_eff, 1.0)))
        out[miss] = 0.55 + 0.6 * (_sample(scene.sky, az * per_rad, el * per_rad, level) - 0.45)
    hitp = o + np.where(np.isfinite(t), t, 0)[:, None] * d
    for k in np.unique(idx[idx >= 0]):
        p = prims[k]
        sel = np.flatnonzero(idx == k)
        rng = t[sel] * np.sqrt(np.einsum("ij,ij->i", d[sel], d[sel]))
        foot = rng / (f_eff * np.sqrt(cos[sel]))
        level = np.log2(np.maximum(foot / p.texel_m, 1.0))
        tex = _sample(p.tex, tu[sel] / p.texel_m + p.offset[0], tv[sel] / p.texel_m + p.offset[1], level)
        nrm = normals[sel]
        face = np.sign(np.einsum("ij,ij->i", nrm, -d[sel]))[:, None]
        lam = np.clip((nrm * face) @ _SUN, 0, 1)
        val = p.albedo * tex * (0.7 + 0.3 * lam)
        if getattr(p, "gloss", 0.0) > 0 and scene.lights:
            pts = hitp[sel]
            view = -d[sel] / np.sqrt(np.einsum("ij,ij->i", d[sel], d[sel]))[:, None]
            nn = (nrm * face).astype(np.float32)
            spec = np.zeros(len(sel), dtype=np.float32)
            for lt in scene.lights:
                if not -2.0 < lt.pos[2] - o[2] < 15.0:
                    continue  # a lamp behind the walker or far ahead leaves no glare in view
                ld = (np.asarray(lt.pos) - pts).astype(np.float32)
                ld /= np.sqrt(np.einsum("ij,ij->i", ld, ld))[:, None]
                h = ld + view
                cos_h = np.einsum("ij,ij->i", nn, h) / np.sqrt(np.einsum("ij,ij->i", h, h))
                spec += lt.power * np.clip(cos_h, 0, 1) ** GLARE_EXPONENT
            val = val + p.gloss * spec
        out[sel] = val
    return out


@dataclass
class Frame:
    t: float
    rows: np.ndarray
    left: np.ndarray        # uint8 (len(rows), W)
    right: np.ndarray       # uint8 (len(rows), W)
    disparity: np.ndarray   # float32 (len(rows), W), exact left-view disparity of the pixel centres
    ids: np.ndarray         # int32 (len(rows), W), surface id seen by each left pixel (-1: nothing)


def render(scene: Scene, index: int, rows=None, supersample: int = 2, images: bool = True) -> Frame:
    """Frame ``index`` of a scene (only ``rows`` of it, default all), with its ground truth;
    ``images=False``: the ground truth only (the images are left black, much faster)."""
    cam = scene.camera
    rows = np.arange(cam.height) if rows is None else np.asarray(rows, dtype=np.int64)
    t_s = index / scene.fps
    pose = scene.pose(t_s)
    yaw, pitch, roll = pose["yaw"], pose["pitch"], pose["roll"]
    half = scene.baseline_half(pose)
    rng = np.random.default_rng([scene.seed, index, 7])
    imgs = [] if images else [np.zeros((len(rows), cam.width), np.uint8)] * 2
    for side, o in (("left", pose["pos"] - half), ("right", pose["pos"] + half)) if images else ():
        d, shape = _rays(cam, pitch, yaw, rows, supersample, roll)
        t, idx, tu, tv, cos, nrm = _cast(scene.prims, o, d)
        val = _shade(scene, scene.prims, o, d, t, idx, tu, tv, cos, nrm, cam.focal_px * supersample)
        img = val.reshape(shape).reshape(len(rows), supersample, cam.width, supersample).mean(axis=(1, 3))
        img = cv2.GaussianBlur(img.astype(np.float32), (0, 0), sigmaX=0.5, sigmaY=0.01)
        img = img * 255.0 * scene.exposure
        if side == "right":
            img = img * scene.gain_right + scene.offset_right
        img = img + rng.normal(0.0, scene.noise, img.shape)
        imgs.append(np.clip(np.rint(img), 0, 255).astype(np.uint8))
    d, shape = _rays(cam, pitch, yaw, rows, 1, roll)
    o = pose["pos"] - half
    t, idx, *_ = _cast(scene.prims, o, d)
    with np.errstate(divide="ignore"):
        disp = np.where(np.isfinite(t), cam.fb / t, 0.0).astype(np.float32).reshape(shape)
    oid = np.array([p.oid for p in scene.prims] + [-1], dtype=np.int32)
    return Frame(t_s, rows, imgs[0], imgs[1], disp, oid[idx].reshape(shape))


def truth(scene: Scene, index: int, ids: np.ndarray | None = None) -> list:
    """Ground-truth hazard track entries at frame ``index``.

    Each entry: ``name``, ``kind``, ``in_path``, ``clutter``, ``distance_m`` (along the walking
    direction to the near point in the corridor; None if never in the corridor), ``tti_s``
    (distance / speed), ``bearing_deg`` (of the near point, from the head's direction) and
    ``visible_px`` (left-image pixels of the hazard, when ``ids`` is given).
    """
    t_s = index / scene.fps
    pose = scene.pose(t_s)
    out = []
    for h in scene.hazards:
        e = {"name": h.name, "kind": h.kind, "in_path": h.near is not None, "clutter": h.clutter,
             "distance_m": None, "tti_s": None, "bearing_deg": None}
        if h.near is not None:
            nx, nz = h.near[0], h.near[1]
            dist = nz - pose["pos"][2]
            e["distance_m"] = float(dist)
            e["tti_s"] = float(dist / scene.speed) if scene.speed > 0 else None
            e["bearing_deg"] = float(math.degrees(math.atan2(nx - pose["pos"][0], dist) - pose["yaw"]))
        if ids is not None:
            e["visible_px"] = int(np.isin(ids, h.oids).sum())
        out.append(e)
    return out


def head_truth(scene: Scene, index: int) -> dict:
    """The true ground as the left camera sees it at frame ``index``: pitch and roll (degrees, the
    conventions of :class:`warner.camera.Camera`), height above the floor (m) and horizon row."""
    pose = scene.pose(index / scene.fps)
    o = pose["pos"] - scene.baseline_half(pose)
    cam = scene.camera
    return {"pitch_deg": math.degrees(pose["pitch"]), "roll_deg": math.degrees(pose["roll"]),
            "height_m": float(o[1]), "horizon_row": cam.cy - cam.focal_px * math.tan(pose["pitch"])}


# ---- scene builders ------------------------------------------------------------------------------
_IDS = {"floor": 0, "ceiling": 1, "wall_l": 2, "wall_r": 3, "end": 4}


def _box(x0, x1, y0, y1, z0, z1, tex, texel, albedo, oid, faces=("front", "top", "left", "right")):
    out = []
    if "front" in faces:
        out.append(Quad((x0, y0, z0), (1, 0, 0), (0, 1, 0), x1 - x0, y1 - y0, tex, texel, albedo, oid))
    if "top" in faces:
        out.append(Quad((x0, y1, z0), (1, 0, 0), (0, 0, 1), x1 - x0, z1 - z0, tex, texel, albedo, oid))
    if "left" in faces:
        out.append(Quad((x0, y0, z0), (0, 0, 1), (0, 1, 0), z1 - z0, y1 - y0, tex, texel, albedo, oid))
    if "right" in faces:
        out.append(Quad((x1, y0, z0), (0, 0, 1), (0, 1, 0), z1 - z0, y1 - y0, tex, texel, albedo, oid))
    return out


def _hallway(rng, length, half_width, ceiling=2.5, floor_tex="gravel", glare=True, z0=-2.0):
    """Floor, two side walls, a ceiling, an end wall; ceiling lamps every 3 m (glare on the floor)."""
    wl, wr = half_width
    wall_tex = str(rng.choice(["brick", "motorcycle", "camera"]))
    wall_tex2 = str(rng.choice(["brick", "motorcycle", "gravel"]))
    off = lambda: (float(rng.uniform(0, 512)), float(rng.uniform(0, 512)))  # noqa: E731
    prims = [
        Quad((-wl, 0, z0), (1, 0, 0), (0, 0, 1), wl + wr, length, floor_tex, 0.004, 0.9, _IDS["floor"],
             gloss=float(rng.uniform(0.15, 0.35)) if glare else 0.0, offset=off()),
        Quad((-wl, ceiling, z0), (1, 0, 0), (0, 0, 1), wl + wr, length, "moon", 0.006, 1.25, _IDS["ceiling"],
             offset=off()),
        Quad((-wl, 0, z0), (0, 0, 1), (0, 1, 0), length, ceiling, wall_tex, 0.005, 0.95, _IDS["wall_l"],
             offset=off()),
        Quad((wr, 0, z0), (0, 0, 1), (0, 1, 0), length, ceiling, wall_tex2, 0.005, 0.85, _IDS["wall_r"],
             offset=off()),
        Quad((-wl, 0, z0 + length), (1, 0, 0), (0, 1, 0), wl + wr, ceiling, "brick", 0.005, 0.8, _IDS["end"],
             offset=off()),
    ]
    lights = [Light((float(rng.uniform(-0.2, 0.2)), ceiling - 0.02, z), 1.0)
              for z in np.arange(z0 + float(rng.uniform(1, 3)), z0 + length, 3.0)] if glare else []
    hazards = [Hazard("left wall", "obstacle", (_IDS["wall_l"],), None, clutter=True),
               Hazard("right wall", "obstacle", (_IDS["wall_r"],), None, clutter=True)]
    return prims, lights, hazards


def _duration(start_dist, speed, end_dist=0.6):
    return (start_dist - end_dist) / speed


def _bin(rng, cam, speed):
    c = CORRIDOR_HALF_WIDTH_M
    hw = (float(rng.uniform(0.9, 1.3)), float(rng.uniform(0.9, 1.3)))
    prims, lights, hazards = _hallway(rng, 40.0, hw)
    r = float(rng.uniform(0.2, 0.3))
    hb = float(rng.uniform(0.6, 0.95))
    bx = float(rng.uniform(-(c + r) * 0.6, (c + r) * 0.6))
    start = float(rng.uniform(6.5, 7.5))
    bz = start + r
    prims.append(Cylinder((bx, 0, bz), (0, 1, 0), r, hb, str(rng.choice(["camera", "motorcycle", "gravel"])),
                          0.003, 0.8, 10, offset=(float(rng.uniform(0, 512)), 0.0)))
    # the walker first reaches the bin's front where it is nearest the walking line; the bearing is
    # that of the middle of the bin's part inside the corridor
    x_close = float(np.clip(0.0, bx - r, bx + r))
    nz = bz - math.sqrt(max(r * r - (x_close - bx) ** 2, 0.0))
    nx = 0.5 * (max(bx - r, -c) + min(bx + r, c))
    hazards.append(Hazard("bin", "obstacle", (10,), (nx, nz, None)))
    desc = (f"hallway {hw[0] + hw[1]:.2f} m wide; bin r={r:.2f} m h={hb:.2f} m at x={bx:+.2f} m, "
            f"{start:.2f} m ahead")
    return prims, lights, hazards, _duration(start, speed), desc


def _wall(rng, cam, speed):
    c = CORRIDOR_HALF_WIDTH_M
    side = 1.0 if rng.random() < 0.5 else -1.0
    ang = math.radians(float(rng.uniform(5.0, 9.0)))
    start = float(rng.uniform(6.0, 7.0))  # the wall meets the corridor this far ahead
    # the wall's line: |x| = c + (start - z) * tan(ang) on the chosen side, running 14 m from z = -4
    z_a, z_b = -4.0, start + 4.0
    x_a = side * (c + (start - z_a) * math.tan(ang))
    x_b = side * (c + (start - z_b) * math.tan(ang))
    length = math.hypot(x_b - x_a, z_b - z_a)
    eu = _unit([x_b - x_a, 0, z_b - z_a])
    wall_tex = str(rng.choice(["brick", "motorcycle", "camera"]))
    prims = [
        Quad((-12, 0, -4), (1, 0, 0), (0, 0, 1), 24, 40, str(rng.choice(["gravel", "grass"])), 0.004, 0.9, 0,
             offset=(float(rng.uniform(0, 512)), 0.0)),
        Quad((x_a, 0, z_a), tuple(eu), (0, 1, 0), length, 2.8, wall_tex, 0.005, 0.9, 11,
             offset=(float(rng.uniform(0, 512)), 0.0)),
        Quad((-12, 0, 30), (1, 0, 0), (0, 1, 0), 24, 6, "brick", 0.01, 0.7, 4),
    ]
    hazards = [Hazard("wall", "obstacle", (11,), (side * c, start, None))]
    desc = (f"wall on the {'right' if side > 0 else 'left'} converging at {math.degrees(ang):.1f} degrees, "
            f"meets the corridor {start:.2f} m ahead")
    return prims, [], hazards, _duration(start, speed), desc


def _branch(rng, cam, speed):
    c = CORRIDOR_HALF_WIDTH_M
    side = 1.0 if rng.random() < 0.5 else -1.0
    start = float(rng.uniform(6.0, 7.0))
    rb = float(rng.uniform(0.04, 0.08))
    yb = float(rng.uniform(1.50, 1.70))  # the branch's axis height
    trunk_x = side * float(rng.uniform(1.0, 1.6))
    tip_x = -side * float(rng.uniform(0.1, 0.5))
    zb = start + rb
    prims = [Quad((-15, 0, -4), (1, 0, 0), (0, 0, 1), 30, 50, "grass", 0.004, 0.9, 0,
                  offset=(float(rng.uniform(0, 512)), 0.0))]
    # the trunk beside the path and the branch from it across the path
    prims.append(Cylinder((trunk_x, 0, zb), (0, 1, 0), 0.15, 4.0, "gravel", 0.004, 0.6, 12, cap=False))
    w = _unit([tip_x - trunk_x, float(rng.uniform(-0.05, 0.05)), 0.0])
    prims.append(Cylinder((trunk_x, yb, zb), tuple(w), rb, abs(tip_x - trunk_x), "gravel", 0.003, 0.55, 13))
    # a hedge and a fence far behind
    prims.append(Quad((-15, 0, 25), (1, 0, 0), (0, 1, 0), 30, 3, "grass", 0.008, 0.7, 4))
    lo, hi = sorted((trunk_x, tip_x))
    nx = 0.5 * (max(lo, -c) + min(hi, c))  # the middle of the branch's part inside the corridor
    hazards = [Hazard("branch", "overhang", (13,), (nx, start, None)),
               Hazard("trunk", "obstacle", (12,), None, clutter=True)]
    desc = (f"branch r={rb:.2f} m at {yb - rb:.2f}-{yb + rb:.2f} m height from a trunk at "
            f"x={trunk_x:+.2f} to x={tip_x:+.2f} m, {start:.2f} m ahead")
    return prims, [], hazards, _duration(start, speed), desc


def _step(rng, cam, speed):
    hw = (float(rng.uniform(1.0, 1.5)), float(rng.uniform(1.0, 1.5)))
    start = float(rng.uniform(6.0, 7.0))
    n = int(rng.integers(3, 5))
    rise = float(rng.uniform(0.15, 0.19))
    tread = float(rng.uniform(0.26, 0.32))
    prims, lights, hazards = _hallway(rng, start + 2.0, hw, glare=True)
    prims = [p for p in prims if p.oid not in (_IDS["end"],)]
    floor = prims[0]
    prims[0] = dataclasses.replace(floor, sv=start + 2.0)  # the floor ends at the stair's edge
    wl, wr = hw
    tex = str(rng.choice(["gravel", "brick"]))
    for k in range(1, n + 1):
        y = -rise * k
        z0 = start + (k - 1) * tread
        z1 = start + k * tread if k < n else start + 30.0
        prims.append(Quad((-wl, y, z0), (1, 0, 0), (0, 0, 1), wl + wr, z1 - z0, tex, 0.004, 0.85, 20,
                          offset=(float(rng.uniform(0, 512)), 0.0)))
        prims.append(Quad((-wl, y, z0), (1, 0, 0), (0, 1, 0), wl + wr, rise, tex, 0.004, 0.7, 20))
    ylow = -rise * n
    prims += [
        Quad((-wl, ylow, start), (0, 0, 1), (0, 1, 0), 30, 2.5 - ylow, "brick", 0.005, 0.9, _IDS["wall_l"]),
        Quad((wr, ylow, start), (0, 0, 1), (0, 1, 0), 30, 2.5 - ylow, "brick", 0.005, 0.8, _IDS["wall_r"]),
        Quad((-wl, 2.5, start), (1, 0, 0), (0, 0, 1), wl + wr, 30, "moon", 0.006, 1.25, _IDS["ceiling"]),
        Quad((-wl, ylow, start + 30), (1, 0, 0), (0, 1, 0), wl + wr, 2.5 - ylow, "brick", 0.01, 0.7, 4),
    ]
    hazards.append(Hazard("stair down", "drop-off", (20,), (0.0, start, None)))
    desc = (f"descending stair {n} x {rise * 100:.0f} cm (tread {tread * 100:.0f} cm), "
            f"edge {start:.2f} m ahead")
    return prims, lights, hazards, _duration(start, speed), desc


def _corridor(rng, cam, speed):
    hw = (float(rng.uniform(0.7, 1.0)), float(rng.uniform(0.7, 1.0)))
    prims, lights, hazards = _hallway(rng, 60.0, hw)
    desc = f"clear corridor {hw[0] + hw[1]:.2f} m wide, 20 s of walking"
    return prims, lights, hazards, 20.0, desc


def _person(rng, cam, speed):
    c = CORRIDOR_HALF_WIDTH_M
    hw = (float(rng.uniform(0.9, 1.3)), float(rng.uniform(0.9, 1.3)))
    prims, lights, hazards = _hallway(rng, 40.0, hw)
    r = float(rng.uniform(0.17, 0.24))   # shoulders 0.34-0.48 m across
    tall = float(rng.uniform(1.55, 1.90))
    px = float(rng.uniform(-0.15, 0.15))
    start = float(rng.uniform(6.5, 7.5))
    pz = start + r
    prims.append(Cylinder((px, 0, pz), (0, 1, 0), r, tall - 0.25, str(rng.choice(["camera", "motorcycle"])),
                          0.003, 0.8, 30, cap=False, offset=(float(rng.uniform(0, 512)), 0.0)))
    prims.append(Cylinder((px, tall - 0.25, pz), (0, 1, 0), 0.1, 0.25, "gravel", 0.002, 0.7, 30))  # the head
    nz = pz - math.sqrt(max(r * r - px * px, 0.0)) if abs(px) < r else pz
    nx = 0.5 * (max(px - r, -c) + min(px + r, c))
    hazards.append(Hazard("person", "obstacle", (30,), (nx, nz, None)))
    desc = (f"hallway {hw[0] + hw[1]:.2f} m wide; a person {tall:.2f} m tall at x={px:+.2f} m, "
            f"{start:.2f} m ahead")
    return prims, lights, hazards, _duration(start, speed), desc


def _doorway(rng, cam, speed):
    hw = (float(rng.uniform(0.9, 1.3)), float(rng.uniform(0.9, 1.3)))
    prims, lights, hazards = _hallway(rng, 40.0, hw)
    wl, wr = hw
    door = float(rng.uniform(0.85, 1.0))
    dx = float(rng.uniform(-0.05, 0.05))
    lo, hi = dx - door / 2, dx + door / 2
    top = float(rng.uniform(2.0, 2.1))
    thick = float(rng.uniform(0.10, 0.15))
    start = float(rng.uniform(6.0, 7.0))
    tex = str(rng.choice(["brick", "motorcycle"]))
    off = (float(rng.uniform(0, 512)), 0.0)
    prims += [
        Quad((-wl, 0, start), (1, 0, 0), (0, 1, 0), lo + wl, 2.5, tex, 0.005, 0.85, 31, offset=off),
        Quad((hi, 0, start), (1, 0, 0), (0, 1, 0), wr - hi, 2.5, tex, 0.005, 0.85, 31, offset=off),
        Quad((lo, top, start), (1, 0, 0), (0, 1, 0), door, 2.5 - top, tex, 0.005, 0.85, 31, offset=off),
        Quad((lo, 0, start), (0, 0, 1), (0, 1, 0), thick, top, "gravel", 0.004, 0.7, 31),   # the jambs
        Quad((hi, 0, start), (0, 0, 1), (0, 1, 0), thick, top, "gravel", 0.004, 0.7, 31),
        Quad((lo, top, start), (1, 0, 0), (0, 0, 1), door, thick, "gravel", 0.004, 0.7, 31),
    ]
    hazards.append(Hazard("doorway", "obstacle", (31,), None, clutter=True))
    desc = (f"hallway {wl + wr:.2f} m wide; a door opening {door:.2f} m wide (x {lo:+.2f} to {hi:+.2f} m, "
            f"{top:.2f} m high) {start:.2f} m ahead")
    return prims, lights, hazards, _duration(start, speed, end_dist=-0.3), desc


SCENES = {"bin": _bin, "wall": _wall, "branch": _branch, "step": _step, "corridor": _corridor,
          "person": _person, "doorway": _doorway}
#: Each scene's stream of random numbers (fixed, so a new scene does not change the others).
_SCENE_STREAM = {"bin": 0, "branch": 1, "corridor": 2, "step": 3, "wall": 4, "person": 5, "doorway": 6}


def _level(rng):
    return 0.0, 0.0, {}


def _pitched(rng):
    return float(rng.uniform(3.0, 20.0)), 0.0, {}


def _bobbing(rng):
    return 10.0, 0.0, {"bob_m": 0.03, "pitch_jitter_deg": 4.0}


def _rolled(rng):
    side = 1.0 if rng.random() < 0.5 else -1.0
    return float(rng.uniform(5.0, 15.0)), side * float(rng.uniform(2.0, 5.0)), {"roll_jitter_deg": 1.0}


#: Head motions: name -> (pitch down in degrees, roll in degrees, Scene fields), drawn from the seed.
HEAD_MOTIONS = {"level": _level, "pitched": _pitched, "bobbing": _bobbing, "rolled": _rolled}


def make_scene(name: str, seed: int = 0, fps: float = 10.0, camera: Camera | None = None,
               speed: float = 1.2, duration_s: float | None = None, head: str | None = None,
               **overrides) -> Scene:
    """A walking sequence: ``name`` from :data:`SCENES`, its sizes and textures drawn from ``seed``;
    ``head`` one of :data:`HEAD_MOTIONS` sets the camera's pitch and roll and the head's motion (its
    values drawn from ``seed`` too); without it the camera's own pitch and the default gait."""
    if name not in SCENES:
        raise ValueError(f"unknown scene {name!r}; scenes are {', '.join(SCENES)}")
    if head is not None and head not in HEAD_MOTIONS:
        raise ValueError(f"unknown head motion {head!r}; head motions are {', '.join(HEAD_MOTIONS)}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, not {fps!r}")
    cam = camera or Camera()
    rng = np.random.default_rng([seed, _SCENE_STREAM[name]])
    prims, lights, hazards, dur, desc = SCENES[name](rng, cam, speed)
    scene = Scene(name=name, seed=seed, fps=float(fps), duration_s=duration_s or dur, camera=cam,
                  speed=speed, prims=prims, hazards=hazards, lights=lights, description=desc,
                  sky=None if lights else "moon",
                  gain_right=float(rng.uniform(0.85, 0.95)), offset_right=float(rng.uniform(4, 12)))
    if head is not None:
        pitch, roll, fields = HEAD_MOTIONS[head](np.random.default_rng([seed, _SCENE_STREAM[name], 99]))
        horizon = cam.cy - cam.focal_px * math.tan(math.radians(pitch))
        hcam = dataclasses.replace(cam, horizon_row=horizon, roll_deg=roll)
        scene = dataclasses.replace(scene, camera=hcam, head=head, **fields,
                                    description=f"{desc}; head {head}: pitch {pitch:.1f} deg down, roll "
                                                f"{roll:+.1f} deg")
    return dataclasses.replace(scene, **overrides) if overrides else scene


def write_sequence(scene: Scene, out: str, progress=None) -> dict:
    """Render every frame into ``out/left/NNNN.png``, ``out/right/NNNN.png``, ``out/truth/NNNN.npz``
    (disparity, ids) and ``out/truth.json`` (the scene and the per-frame hazard tracks)."""
    for sub in ("left", "right", "truth"):
        os.makedirs(os.path.join(out, sub), exist_ok=True)
    tracks = []
    for k in range(scene.n_frames):
        fr = render(scene, k)
        name = f"{k:04d}"
        cv2.imwrite(os.path.join(out, "left", name + ".png"), fr.left)
        cv2.imwrite(os.path.join(out, "right", name + ".png"), fr.right)
        np.savez_compressed(os.path.join(out, "truth", name + ".npz"), disparity=fr.disparity, ids=fr.ids)
        tracks.append({"frame": k, "t_s": round(fr.t, 6), "hazards": truth(scene, k, fr.ids)})
        if progress:
            progress(k + 1, scene.n_frames)
    meta = {"scene": scene.describe(), "frames": tracks}
    with open(os.path.join(out, "truth.json"), "w") as f:
        json.dump(meta, f, indent=1)
    return meta
