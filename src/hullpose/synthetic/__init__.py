"""Synthetic multi-camera captures of an articulated human, with exact silhouettes and ground truth.

The body is a union of capsules and ellipsoids on the 18-keypoint kinematic skeleton of
:mod:`hullpose.io.keypoints`, with adult proportions scaled to a height (after Winter's anthropometric
segment ratios). It is posed by named joint angles or by the built-in motions ``stand``, ``walk``,
``raise_arms`` and ``squat``, seen by calibrated cameras on a ring, and rendered exactly: a mask pixel is
on iff the ray through the pixel centre (lens distortion included) hits the body. RGB frames shade the
body over a textured room (checkerboard floor, noise-textured walls with posters) that is deterministic
from a seed; the clean plate is the same room without the person.

World frame: metres, +z up, floor at z = 0. With yaw 0 the person faces +y, so their right is +x and
their left is -x (forward x up = right).

Pose dictionaries
-----------------
A pose is a ``dict``; missing keys take their defaults (0 degrees). Angles are in degrees.

``height`` (m, 1.75)
    Standing height (floor to top of head).
``root`` ((x, y, z) m, (0, 0, None))
    Pelvis position (midpoint of the hip joint centres). ``z = None`` puts the lowest point of the body
    on the floor. With ``anchor="feet"`` the x, y give the midpoint of the ankles instead.
``anchor`` ("pelvis")
    ``"pelvis"`` or ``"feet"`` (see ``root``).
``root_yaw``
    Heading, counter-clockwise about +z seen from above; 90 faces -x.
``spine_lean``, ``spine_bend``, ``spine_twist``
    Forward lean, side bend to the person's right, twist of the chest to the person's left.
``neck_flexion``, ``neck_rotation``
    Chin down, look to the person's left.
``{left,right}_shoulder_abduction``, ``{left,right}_shoulder_flexion``, ``{left,right}_elbow_flexion``
    Arm raised sideways, arm raised forwards (after abduction), forearm bent (forwards when hanging).
``{left,right}_hip_flexion``, ``{left,right}_hip_abduction``, ``{left,right}_knee_flexion``, ``{left,right}_ankle_flexion``
    Thigh forwards, leg outwards, shank bent backwards, toes up (dorsiflexion).
"""

from __future__ import annotations

import json
import math
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping, Sequence

import cv2
import numpy as np
from numba import njit

from hullpose.io.calibration import write_easymocap
from hullpose.io.cameras import Camera, distort_normalized
from hullpose.io.cameras import look_at as _look_at
from hullpose.io.keypoints import BONES, KEYPOINT_NAMES

__all__ = [
    "KEYPOINT_NAMES",
    "BONES",
    "MOTIONS",
    "POSE_ANGLES",
    "Capsule",
    "Ellipsoid",
    "default_pose",
    "pose_keypoints",
    "body_primitives",
    "body_contains",
    "motion_pose",
    "walk_speed",
    "ring_cameras",
    "render_masks",
    "render_rgb",
    "render_background",
    "write_capture",
]

MOTIONS: tuple[str, ...] = ("stand", "walk", "raise_arms", "squat")

_SIDE_ANGLES = (
    "shoulder_abduction", "shoulder_flexion", "elbow_flexion",
    "hip_flexion", "hip_abduction", "knee_flexion", "ankle_flexion",
)  # fmt: skip
#: Every joint-angle key a pose accepts (degrees).
POSE_ANGLES: tuple[str, ...] = (
    "root_yaw", "spine_lean", "spine_bend", "spine_twist", "neck_flexion", "neck_rotation",
    *(f"{side}_{a}" for side in ("left", "right") for a in _SIDE_ANGLES),
)  # fmt: skip
_OTHER_KEYS = ("height", "root", "anchor")

# --- proportions, as fractions of the height ----------------------------------------------------------------
# Segment lengths follow Winter (Biomechanics and Motor Control of Human Movement, fig. 4.1).
_ANKLE_H = 0.039  # ankle joint centre above the floor
_SHANK = 0.246  # knee -> ankle
_THIGH = 0.245  # hip -> knee (so the hip joint centres are at 0.530 H)
_HIP_HALF = 0.050  # half the distance between the hip joint centres
_SPINE_BASE = 0.030  # lumbosacral joint above the pelvis keypoint
_SPINE = 0.240  # lumbosacral joint -> chest (so the chest is at 0.800 H)
_SHOULDER_HALF = 0.100  # half the distance between the shoulder joint centres
_NECK = 0.057  # chest -> neck
_HEAD = 0.077  # neck -> head centre (head centre at 0.934 H, top at 1.000 H)
_UPPER_ARM = 0.186
_FOREARM = 0.146
_HAND = 0.108  # wrist -> fingertips
_FOOT = 0.152  # heel -> toes
_FOOT_R = 0.017  # foot capsule radius (its axis is at this height when the foot is flat)

_MATERIALS = {  # RGB
    "skin": (226.0, 176.0, 146.0),
    "shirt": (48.0, 98.0, 172.0),
    "trousers": (58.0, 62.0, 80.0),
    "shoes": (38.0, 32.0, 32.0),
}
_MATERIAL_NAMES = tuple(_MATERIALS)


# --- primitives -----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Capsule:
    """The points within ``radius`` of the segment ``a``-``b``.

    Parameters
    ----------
    name : str
        Body part, e.g. ``"left_thigh"``.
    a, b : (3,) ndarray
        Segment end points, world metres.
    radius : float
        Radius, metres.
    material : str
        Surface colour name (``skin``, ``shirt``, ``trousers``, ``shoes``).
    """

    name: str
    a: np.ndarray
    b: np.ndarray
    radius: float
    material: str

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box ``(lo, hi)``, metres."""
        return np.minimum(self.a, self.b) - self.radius, np.maximum(self.a, self.b) + self.radius

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points (N, 3) lie within ``radius + margin`` of the axis (exactly the ``margin``-offset body)."""
        p = np.atleast_2d(np.asarray(points, dtype=float))
        ab = self.b - self.a
        L2 = float(ab @ ab)
        s = np.clip(((p - self.a) @ ab) / L2, 0.0, 1.0) if L2 > 0 else np.zeros(len(p))
        d2 = np.sum((p - (self.a + s[:, None] * ab)) ** 2, axis=1)
        r = self.radius + margin
        return (d2 <= r * r) if r > 0 else np.zeros(len(p), bool)


@dataclass(frozen=True, eq=False)
class Ellipsoid:
    """A solid ellipsoid.

    Parameters
    ----------
    name : str
        Body part, e.g. ``"head"``.
    center : (3,) ndarray
        Centre, world metres.
    axes : (3, 3) ndarray
        Rotation whose columns are the ellipsoid's local x, y, z axes in world coordinates.
    radii : (3,) ndarray
        Semi-axes along the local axes, metres.
    material : str
        Surface colour name.
    """

    name: str
    center: np.ndarray
    axes: np.ndarray
    radii: np.ndarray
    material: str

    def aabb(self) -> tuple[np.ndarray, np.ndarray]:
        """Axis-aligned bounding box ``(lo, hi)``, metres (exact)."""
        ext = np.sqrt(((self.axes * self.radii[None, :]) ** 2).sum(axis=1))
        return self.center - ext, self.center + ext

    def contains(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Whether points (N, 3) lie in the ellipsoid scaled by ``1 + margin / min(radii)``.

        The scaled ellipsoid contains the ``margin``-offset body when ``margin > 0`` and is contained in
        the points at depth ``-margin`` when ``margin < 0``, so either way the test is conservative.
        """
        p = np.atleast_2d(np.asarray(points, dtype=float))
        scale = 1.0 + margin / float(self.radii.min())
        if scale <= 0:
            return np.zeros(len(p), bool)
        loc = (p - self.center) @ self.axes / (self.radii * scale)
        return np.sum(loc * loc, axis=1) <= 1.0


Primitive = Capsule | Ellipsoid


# --- kinematics -------------------------------------------------------------------------------------------------
def _rx(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _ry(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _rz(deg: float) -> np.ndarray:
    c, s = math.cos(math.radians(deg)), math.sin(math.radians(deg))
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def default_pose(height: float = 1.75) -> dict:
    """A neutral pose: every angle 0 (arms hanging, legs straight), root at the origin on the floor."""
    pose = {k: 0.0 for k in POSE_ANGLES}
    pose.update(height=float(height), root=(0.0, 0.0, None), anchor="pelvis")
    return pose


def _resolve(pose: Mapping | None) -> dict:
    out = default_pose()
    if pose is None:
        return out
    unknown = set(pose) - set(POSE_ANGLES) - set(_OTHER_KEYS)
    if unknown:
        raise ValueError(f"unknown pose keys {sorted(unknown)}; valid keys are {list(_OTHER_KEYS) + list(POSE_ANGLES)}")
    out.update(pose)
    root = tuple(out["root"])
    if len(root) == 2:
        root = (*root, None)
    if len(root) != 3:
        raise ValueError(f"pose 'root' must be (x, y) or (x, y, z), got {out['root']!r}")
    out["root"] = (float(root[0]), float(root[1]), None if root[2] is None else float(root[2]))
    if out["anchor"] not in ("pelvis", "feet"):
        raise ValueError(f"pose 'anchor' must be 'pelvis' or 'feet', got {out['anchor']!r}")
    if not out["height"] > 0:
        raise ValueError(f"pose 'height' must be positive, got {out['height']!r}")
    return out


def _lowest_z(p: Primitive) -> float:
    if isinstance(p, Capsule):
        return float(min(p.a[2], p.b[2]) - p.radius)
    return float(p.aabb()[0][2])


def _translated(p: Primitive, d: np.ndarray) -> Primitive:
    if isinstance(p, Capsule):
        return Capsule(p.name, p.a + d, p.b + d, p.radius, p.material)
    return Ellipsoid(p.name, p.center + d, p.axes, p.radii, p.material)


def _build(pose: Mapping | None) -> tuple[np.ndarray, list[Primitive]]:
    """Forward kinematics: the (18, 3) keypoints and the body primitives of a pose."""
    q = _resolve(pose)
    H = q["height"]
    x0, y0, z0 = q["root"]
    kp: dict[str, np.ndarray] = {}
    prims: list[Primitive] = []

    def cap(name, a, b, r, mat):
        prims.append(Capsule(name, a, b, r * H, mat))

    def ell(name, c, R, radii, mat):
        prims.append(Ellipsoid(name, c, R, np.asarray(radii, float) * H, mat))

    up = np.array([0.0, 0.0, 1.0])
    R_root = _rz(q["root_yaw"])
    pelvis = np.array([x0, y0, 0.0])
    kp["pelvis"] = pelvis
    spine_base = pelvis + R_root @ up * (_SPINE_BASE * H)
    lean, bend, twist = q["spine_lean"], q["spine_bend"], q["spine_twist"]
    R_chest = R_root @ _rx(-lean) @ _ry(bend) @ _rz(twist)
    R_abd = R_root @ _rx(-lean / 2) @ _ry(bend / 2) @ _rz(twist / 2)
    chest = spine_base + R_chest @ up * (_SPINE * H)
    kp["chest"] = chest
    neck = chest + R_chest @ up * (_NECK * H)
    kp["neck"] = neck
    R_head = R_chest @ _rx(-q["neck_flexion"]) @ _rz(q["neck_rotation"])
    head = neck + R_head @ up * (_HEAD * H)
    kp["head"] = head

    ell("head", head, R_head, (0.045, 0.056, 0.066), "skin")
    cap("neck", chest + R_chest @ up * (0.02 * H), neck + R_head @ up * (0.03 * H), 0.030, "skin")
    ell("chest", chest + R_chest @ up * (-0.06 * H), R_chest, (0.095, 0.062, 0.100), "shirt")
    ell("abdomen", spine_base + R_abd @ up * (0.10 * H), R_abd, (0.085, 0.058, 0.090), "shirt")
    ell("pelvis", pelvis + R_root @ up * (0.03 * H), R_root, (0.098, 0.062, 0.075), "trousers")

    down = -up
    for side, sgn in (("left", -1.0), ("right", 1.0)):
        ang = {a: q[f"{side}_{a}"] for a in _SIDE_ANGLES}
        # arm: abduction in the frontal plane, then flexion forwards; elbow bends the forearm forwards
        shoulder = chest + R_chest @ np.array([sgn * _SHOULDER_HALF * H, 0.0, 0.0])
        R_ua = R_chest @ _rx(ang["shoulder_flexion"]) @ _ry(-sgn * ang["shoulder_abduction"])
        elbow = shoulder + R_ua @ down * (_UPPER_ARM * H)
        R_fa = R_ua @ _rx(ang["elbow_flexion"])
        wrist = elbow + R_fa @ down * (_FOREARM * H)
        hand = wrist + R_fa @ down * (_HAND * H / 2)
        kp[f"{side}_shoulder"], kp[f"{side}_elbow"], kp[f"{side}_hand"] = shoulder, elbow, hand
        cap(f"{side}_shoulder", chest, shoulder, 0.030, "shirt")
        cap(f"{side}_upper_arm", shoulder, elbow, 0.026, "shirt")
        cap(f"{side}_forearm", elbow, wrist, 0.021, "skin")
        ell(f"{side}_hand", hand, R_fa, (0.013, 0.026, _HAND / 2), "skin")
        # leg: flexion forwards after abduction; the knee bends the shank backwards; ankle lifts the toes
        hip = pelvis + R_root @ np.array([sgn * _HIP_HALF * H, 0.0, 0.0])
        R_th = R_root @ _rx(ang["hip_flexion"]) @ _ry(-sgn * ang["hip_abduction"])
        knee = hip + R_th @ down * (_THIGH * H)
        R_sh = R_th @ _rx(-ang["knee_flexion"])
        ankle = knee + R_sh @ down * (_SHANK * H)
        R_ft = R_sh @ _rx(ang["ankle_flexion"])
        drop = (_ANKLE_H - _FOOT_R) * H  # ankle above the foot capsule's axis
        heel = ankle + R_ft @ np.array([0.0, -(0.25 * _FOOT - _FOOT_R) * H, -drop])
        toe = ankle + R_ft @ np.array([0.0, (0.75 * _FOOT - _FOOT_R) * H, -drop])
        foot = (heel + toe) / 2  # centroid of the foot, heel to toes: ahead of and below the ankle
        kp[f"{side}_hip"], kp[f"{side}_knee"], kp[f"{side}_ankle"], kp[f"{side}_foot"] = hip, knee, ankle, foot
        cap(f"{side}_thigh", hip, knee, 0.043, "trousers")
        cap(f"{side}_shank", knee, ankle, 0.029, "trousers")
        cap(f"{side}_foot", heel, toe, _FOOT_R, "shoes")

    shift = np.zeros(3)
    if q["anchor"] == "feet":
        mid = (kp["left_ankle"] + kp["right_ankle"]) / 2
        shift[:2] = np.array([x0, y0]) - mid[:2]
    shift[2] = -min(_lowest_z(p) for p in prims) if z0 is None else z0
    keypoints = np.stack([kp[n] for n in KEYPOINT_NAMES]) + shift
    return keypoints, [_translated(p, shift) for p in prims]


def pose_keypoints(pose: Mapping | None) -> np.ndarray:
    """The 18 ground-truth keypoints of a pose.

    Parameters
    ----------
    pose : dict or None
        Joint angles and root (see the module docstring); ``None`` is :func:`default_pose`.

    Returns
    -------
    (18, 3) ndarray
        World positions, metres, in :data:`KEYPOINT_NAMES` order.
    """
    return _build(pose)[0]


def body_primitives(pose: Mapping | None) -> list[Primitive]:
    """The body of a pose as a list of :class:`Capsule` and :class:`Ellipsoid` (world metres)."""
    return _build(pose)[1]


def body_contains(pose_or_primitives, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
    """Whether points lie inside the body.

    Parameters
    ----------
    pose_or_primitives : dict or list of primitives
        A pose, or the output of :func:`body_primitives`.
    points : (N, 3) ndarray
        World points, metres.
    margin : float
        Metres. ``> 0`` grows every primitive (a point outside with margin ``m`` is at least ``m`` from the
        body); ``< 0`` shrinks them (a point inside with margin ``-m`` is at least ``m`` deep).

    Returns
    -------
    (N,) bool ndarray
    """
    prims = pose_or_primitives if isinstance(pose_or_primitives, list) else body_primitives(pose_or_primitives)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    inside = np.zeros(len(p), bool)
    for prim in prims:
        inside |= prim.contains(p, margin)
    return inside


# --- motions ---------------------------------------------------------------------------------------------------
_WALK_PERIOD = 1.1  # s per gait cycle (two steps)
_WALK_HIP = (6.0, 19.0)  # hip flexion mean and amplitude, degrees
_WALK_STANCE = 0.55  # fraction of the cycle over which the stance foot sweeps back


def walk_speed(height: float = 1.75) -> float:
    """Forward speed of the ``walk`` motion, m/s (the speed at which the stance foot stays roughly still)."""
    leg = (_THIGH + _SHANK) * height
    mean, amp = _WALK_HIP
    sweep = leg * (math.sin(math.radians(mean + amp)) - math.sin(math.radians(mean - amp)))
    return sweep / (_WALK_STANCE * _WALK_PERIOD)


def _bump(phase: float, a: float, b: float) -> float:
    """A smooth bump, 0 outside [a, b] (phase taken modulo 1) and 1 at its middle."""
    for p in (phase - 1.0, phase, phase + 1.0):
        if a <= p <= b:
            return math.sin(math.pi * (p - a) / (b - a)) ** 2
    return 0.0


def motion_pose(
    motion: str,
    frame: int,
    fps: float = 30.0,
    *,
    height: float = 1.75,
    root: Sequence[float] = (0.0, 0.0),
    yaw: float = 0.0,
) -> dict:
    """The pose of a built-in motion at a frame.

    Parameters
    ----------
    motion : {"stand", "walk", "raise_arms", "squat"}
        ``stand`` is static; ``walk`` walks along the heading at :func:`walk_speed` with alternating legs and
        opposite arm swing (cycle 1.1 s); ``raise_arms`` raises both arms sideways overhead and back (3 s);
        ``squat`` squats to thighs horizontal and back with the feet flat and fixed on the floor (3 s).
    frame : int
        Frame index; the time is ``frame / fps`` seconds.
    fps : float
        Frames per second.
    height : float
        Person's height, metres.
    root : (x, y)
        Floor position at time 0, metres (the pelvis, or the midpoint of the ankles for ``squat``).
    yaw : float
        Heading, degrees counter-clockwise from +y.

    Returns
    -------
    dict
        A pose for :func:`pose_keypoints`, :func:`body_primitives` and the renderers.
    """
    if motion not in MOTIONS:
        raise ValueError(f"unknown motion {motion!r}; expected one of {MOTIONS}")
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps!r}")
    t = frame / fps
    pose = default_pose(height)
    pose["root_yaw"] = float(yaw)
    x, y = float(root[0]), float(root[1])
    relaxed = {"shoulder_abduction": 9.0, "elbow_flexion": 10.0, "hip_abduction": 3.0}
    for side in ("left", "right"):
        for k, v in relaxed.items():
            pose[f"{side}_{k}"] = v

    if motion == "walk":
        dist = walk_speed(height) * t
        heading = np.array([-math.sin(math.radians(yaw)), math.cos(math.radians(yaw))])
        x, y = x + dist * heading[0], y + dist * heading[1]
        phase_left = (t / _WALK_PERIOD) % 1.0
        mean, amp = _WALK_HIP
        pose["spine_lean"] = 4.0
        for side, ph in (("left", phase_left), ("right", (phase_left + 0.5) % 1.0)):
            c = math.cos(2 * math.pi * ph)  # +1 at this leg's heel strike (leg forward)
            hip = mean + amp * c
            knee = 5.0 + 12.0 * _bump(ph, 0.0, 0.35) + 58.0 * _bump(ph, 0.55, 0.95)
            foot_pitch = 8.0 * _bump(ph, 0.85, 1.12) - 22.0 * _bump(ph, 0.42, 0.68)
            pose[f"{side}_hip_flexion"] = hip
            pose[f"{side}_knee_flexion"] = knee
            pose[f"{side}_ankle_flexion"] = foot_pitch - (hip - knee)
            other = "right" if side == "left" else "left"  # the opposite arm swings with this leg
            pose[f"{other}_shoulder_flexion"] = 18.0 * c
            pose[f"{other}_elbow_flexion"] = 20.0 + 10.0 * c
    elif motion == "raise_arms":
        s = 0.5 * (1.0 - math.cos(2 * math.pi * t / 3.0))
        for side in ("left", "right"):
            pose[f"{side}_shoulder_abduction"] = 9.0 + 156.0 * s
            pose[f"{side}_shoulder_flexion"] = 8.0 * s
            pose[f"{side}_elbow_flexion"] = 10.0 - 5.0 * s
    elif motion == "squat":
        s = 0.5 * (1.0 - math.cos(2 * math.pi * t / 3.0))
        pose["anchor"] = "feet"
        pose["spine_lean"] = 35.0 * s
        pose["neck_flexion"] = -25.0 * s
        for side in ("left", "right"):
            hip, knee = 90.0 * s, 110.0 * s
            pose[f"{side}_hip_flexion"] = hip
            pose[f"{side}_hip_abduction"] = 0.0
            pose[f"{side}_knee_flexion"] = knee
            pose[f"{side}_ankle_flexion"] = knee - hip  # keeps the foot flat
            pose[f"{side}_shoulder_flexion"] = 85.0 * s
            pose[f"{side}_shoulder_abduction"] = 9.0 * (1.0 - s)
    pose["root"] = (x, y, None)
    return pose


# --- cameras ---------------------------------------------------------------------------------------------------
def _fit_focal(eye, R, t, size, dist, target_xy, margin_px) -> float:
    """Largest focal length (px) at which a 1 m radius, 2.1 m tall cylinder around the target fits the image."""
    w, h = size
    cx, cy = (w - 1) / 2, (h - 1) / 2
    ang = np.linspace(0, 2 * np.pi, 72, endpoint=False)
    pts = [np.stack([target_xy[0] + np.cos(ang), target_xy[1] + np.sin(ang), np.full_like(ang, z)], 1) for z in (0.0, 1.05, 2.1)]
    pc = np.concatenate(pts) @ R.T + t
    if np.any(pc[:, 2] <= 0.05):
        raise ValueError("the capture volume reaches behind a camera; increase the ring radius")
    xn, yn = pc[:, 0] / pc[:, 2], pc[:, 1] / pc[:, 2]
    f = min((cx - margin_px) / max(-xn.min(), 1e-9), (w - 1 - margin_px - cx) / max(xn.max(), 1e-9),
            (cy - margin_px) / max(-yn.min(), 1e-9), (h - 1 - margin_px - cy) / max(yn.max(), 1e-9))  # fmt: skip
    for _ in range(100):  # lens distortion can push points outwards: shrink until everything fits
        xd, yd = distort_normalized(xn, yn, dist)
        u, v = f * xd + cx, f * yd + cy
        if u.min() >= margin_px and v.min() >= margin_px and u.max() <= w - 1 - margin_px and v.max() <= h - 1 - margin_px:
            break
        f *= 0.97
    return float(f)


def ring_cameras(
    n: int = 8,
    radius: float = 4.0,
    height: float = 2.0,
    size: tuple[int, int] = (640, 480),
    focal: float | None = None,
    look_at: Sequence[float] = (0.0, 0.0, 0.9),
    distortion: float | Sequence[float] | None = None,
    phase: float = 90.0,
) -> list[Camera]:
    """Cameras evenly spaced on a horizontal ring, all looking at one point.

    Parameters
    ----------
    n : int
        Number of cameras, named ``"01"``, ``"02"``, ...
    radius : float
        Ring radius around ``look_at``, metres.
    height : float
        Camera height above the floor, metres.
    size : (width, height)
        Image size, pixels.
    focal : float or None
        Focal length, pixels. ``None`` picks the largest that keeps a 1 m radius, 2.1 m tall cylinder
        around ``look_at`` in every view (room for the built-in motions).
    look_at : (x, y, z)
        Point every camera looks at, metres.
    distortion : float, sequence or None
        ``k1`` of a radial distortion, or a full OpenCV distortion vector; ``None`` for none.
    phase : float
        Angle of camera ``"01"`` on the ring, degrees counter-clockwise from +x (90: in front of a person
        facing +y).

    Returns
    -------
    list of Camera
    """
    if n < 1:
        raise ValueError(f"need at least one camera, got n={n}")
    target = np.asarray(look_at, dtype=float)
    if distortion is None:
        dist = np.zeros(5)
    elif np.ndim(distortion) == 0:
        dist = np.array([float(distortion), 0.0, 0.0, 0.0, 0.0])
    else:
        dist = np.asarray(distortion, dtype=float)
    w, h = int(size[0]), int(size[1])
    cams = []
    for i in range(n):
        a = math.radians(phase + 360.0 * i / n)
        eye = np.array([target[0] + radius * math.cos(a), target[1] + radius * math.sin(a), height])
        R, t = _look_at(eye, target)
        f = focal if focal is not None else _fit_focal(eye, R, t, (w, h), dist, target[:2], 0.02 * min(w, h))
        K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
        cams.append(Camera(f"{i + 1:02d}", K, dist, R, t, (w, h)))
    return cams


# --- ray casting -------------------------------------------------------------------------------------------------
@njit(cache=True)
def _hit_capsule(dx, dy, dz, q):
    """Distance along the unit ray from the origin to the capsule ``q`` (a, b, r), or -1."""
    ax, ay, az, bx, by, bz, r = q[0], q[1], q[2], q[3], q[4], q[5], q[6]
    best = np.inf
    # lateral surface of the cylinder a-b
    bax, bay, baz = bx - ax, by - ay, bz - az
    baba = bax * bax + bay * bay + baz * baz
    bard = bax * dx + bay * dy + baz * dz
    baoa = -(bax * ax + bay * ay + baz * az)
    rdoa = -(dx * ax + dy * ay + dz * az)
    oaoa = ax * ax + ay * ay + az * az
    A = baba - bard * bard
    if A > 1e-14:
        B = baba * rdoa - baoa * bard
        C = baba * oaoa - baoa * baoa - r * r * baba
        h = B * B - A * C
        if h >= 0.0:
            t = (-B - math.sqrt(h)) / A
            y = baoa + t * bard
            if t > 0.0 and y > 0.0 and y < baba:
                best = t
    # the two end spheres
    for k in range(2):
        cx, cy, cz = q[3 * k], q[3 * k + 1], q[3 * k + 2]
        b = -(dx * cx + dy * cy + dz * cz)
        c = cx * cx + cy * cy + cz * cz - r * r
        h = b * b - c
        if h >= 0.0:
            t = -b - math.sqrt(h)
            if t > 0.0 and t < best:
                best = t
    return best if best < np.inf else -1.0


@njit(cache=True)
def _hit_ellipsoid(dx, dy, dz, q):
    """Distance along the unit ray from the origin to the ellipsoid ``q`` (centre, 3x3 M to the unit sphere), or -1."""
    cx, cy, cz = q[0], q[1], q[2]
    ox = -(q[3] * cx + q[4] * cy + q[5] * cz)
    oy = -(q[6] * cx + q[7] * cy + q[8] * cz)
    oz = -(q[9] * cx + q[10] * cy + q[11] * cz)
    ex = q[3] * dx + q[4] * dy + q[5] * dz
    ey = q[6] * dx + q[7] * dy + q[8] * dz
    ez = q[9] * dx + q[10] * dy + q[11] * dz
    A = ex * ex + ey * ey + ez * ez
    B = ox * ex + oy * ey + oz * ez
    C = ox * ox + oy * oy + oz * oz - 1.0
    h = B * B - A * C
    if h < 0.0:
        return -1.0
    t = (-B - math.sqrt(h)) / A
    return t if t > 0.0 else -1.0


@njit(cache=True)
def _raycast(kind, params, rects, rays, use_rays, kinv, x0, y0, depth, prim, normals, want_normals):
    """Nearest hit per pixel of a crop (origin x0, y0) over the primitives' pixel rectangles.

    Rays start at the camera centre (the origin of camera coordinates) through the pixel centres; their
    normalised image coordinates come from ``rays[v, u]`` (distorted cameras) or ``kinv`` (pinhole).
    """
    for p in range(kind.shape[0]):
        q = params[p]
        for v in range(rects[p, 1], rects[p, 3] + 1):
            for u in range(rects[p, 0], rects[p, 2] + 1):
                if use_rays:
                    xn = rays[v, u, 0]
                    yn = rays[v, u, 1]
                else:
                    xn = kinv[0] * u + kinv[1] * v + kinv[2]
                    yn = kinv[3] * v + kinv[4]
                inv = 1.0 / math.sqrt(xn * xn + yn * yn + 1.0)
                dx, dy, dz = xn * inv, yn * inv, inv
                if kind[p] == 0:
                    t = _hit_capsule(dx, dy, dz, q)
                else:
                    t = _hit_ellipsoid(dx, dy, dz, q)
                if t > 0.0 and t < depth[v - y0, u - x0]:
                    depth[v - y0, u - x0] = t
                    prim[v - y0, u - x0] = p
    if not want_normals:
        return
    hh, ww = depth.shape
    for i in range(hh):
        for j in range(ww):
            p = prim[i, j]
            if p < 0:
                continue
            u, v = j + x0, i + y0
            if use_rays:
                xn = rays[v, u, 0]
                yn = rays[v, u, 1]
            else:
                xn = kinv[0] * u + kinv[1] * v + kinv[2]
                yn = kinv[3] * v + kinv[4]
            inv = depth[i, j] / math.sqrt(xn * xn + yn * yn + 1.0)
            px, py, pz = xn * inv, yn * inv, inv
            q = params[p]
            if kind[p] == 0:
                bax, bay, baz = q[3] - q[0], q[4] - q[1], q[5] - q[2]
                L2 = bax * bax + bay * bay + baz * baz
                s = ((px - q[0]) * bax + (py - q[1]) * bay + (pz - q[2]) * baz) / L2 if L2 > 0 else 0.0
                s = min(max(s, 0.0), 1.0)
                nx, ny, nz = px - q[0] - s * bax, py - q[1] - s * bay, pz - q[2] - s * baz
            else:
                lx, ly, lz = px - q[0], py - q[1], pz - q[2]
                ux = q[3] * lx + q[4] * ly + q[5] * lz
                uy = q[6] * lx + q[7] * ly + q[8] * lz
                uz = q[9] * lx + q[10] * ly + q[11] * lz
                nx = q[3] * ux + q[6] * uy + q[9] * uz
                ny = q[4] * ux + q[7] * uy + q[10] * uz
                nz = q[5] * ux + q[8] * uy + q[11] * uz
            nn = math.sqrt(nx * nx + ny * ny + nz * nz)
            if nn > 0:
                normals[i, j, 0] = nx / nn
                normals[i, j, 1] = ny / nn
                normals[i, j, 2] = nz / nn


@njit(cache=True)
def _distort1(x, y, d):
    r2 = x * x + y * y
    radial = (1 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]))) / (1 + r2 * (d[5] + r2 * (d[6] + r2 * d[7])))
    return (x * radial + 2 * d[2] * x * y + d[3] * (r2 + 2 * x * x),
            y * radial + d[2] * (r2 + 2 * y * y) + 2 * d[3] * x * y)  # fmt: skip


@njit(cache=True)
def _undistort_kernel(xd, yd, d, out):
    """Newton's method per point on OpenCV's distortion model (as :func:`distort_normalized`); NaN if it fails."""
    h = 1e-7
    for i in range(xd.shape[0]):
        tx, ty = xd[i], yd[i]
        x, y = tx, ty
        ok = False
        for _ in range(30):
            fx, fy = _distort1(x, y, d)
            rx, ry = fx - tx, fy - ty
            if abs(rx) < 1e-14 and abs(ry) < 1e-14:
                ok = True
                break
            ax, ay = _distort1(x + h, y, d)
            bx, by = _distort1(x, y + h, d)
            j11, j21 = (ax - fx) / h, (ay - fy) / h
            j12, j22 = (bx - fx) / h, (by - fy) / h
            det = j11 * j22 - j12 * j21
            if det == 0.0 or not math.isfinite(det):
                break
            x -= (j22 * rx - j12 * ry) / det
            y -= (-j21 * rx + j11 * ry) / det
        if not ok:
            fx, fy = _distort1(x, y, d)
            ok = abs(fx - tx) < 1e-10 and abs(fy - ty) < 1e-10
        out[i, 0] = x if ok else np.nan
        out[i, 1] = y if ok else np.nan


def _undistort_normalized(xd: np.ndarray, yd: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert :func:`hullpose.io.cameras.distort_normalized` on normalised coordinates.

    Exactly consistent with :meth:`Camera.project` (whatever the OpenCV version); where the distortion
    model folds over (no inverse found) the result is NaN.
    """
    shape = np.shape(xd)
    out = np.empty((np.size(xd), 2))
    d = np.zeros(8)
    d[: len(dist)] = dist
    _undistort_kernel(np.ravel(xd).astype(np.float64), np.ravel(yd).astype(np.float64), d, out)
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)


_RAY_CACHE: dict[tuple, np.ndarray] = {}


class _View:
    """Per-camera data the renderer reuses across frames: pixel rays and the clean plates."""

    def __init__(self, cam: Camera):
        if cam.size is None:
            raise ValueError(f"camera {cam.name}: image size unknown")
        self.cam = cam
        self.w, self.h = cam.size
        Ki = np.linalg.inv(cam.K)
        self.kinv = np.array([Ki[0, 0], Ki[0, 1], Ki[0, 2], Ki[1, 1], Ki[1, 2]])
        self._rays: np.ndarray | None = None
        self.plates: dict[int, np.ndarray] = {}

    @property
    def rays(self) -> np.ndarray:
        """(H, W, 2) float32 normalised undistorted coordinates of the pixel centres (computed once)."""
        if self._rays is None:
            key = (self.cam.K.tobytes(), self.cam.dist.tobytes(), self.w, self.h)
            if self.cam.has_distortion and key in _RAY_CACHE:
                self._rays = _RAY_CACHE[key]
            elif self.cam.has_distortion:
                u, v = np.meshgrid(np.arange(self.w, dtype=np.float64), np.arange(self.h, dtype=np.float64))
                Ki = np.linalg.inv(self.cam.K)
                xd = Ki[0, 0] * u + Ki[0, 1] * v + Ki[0, 2]
                yd = Ki[1, 1] * v + Ki[1, 2]
                xn, yn = _undistort_normalized(xd, yd, self.cam.dist)
                self._rays = np.stack([xn, yn], axis=2).astype(np.float32)
                self._rays.flags.writeable = False
                if len(_RAY_CACHE) >= 16:  # a small cache: distorted rays cost a Newton solve per pixel
                    _RAY_CACHE.pop(next(iter(_RAY_CACHE)))
                _RAY_CACHE[key] = self._rays
            else:
                u, v = np.meshgrid(np.arange(self.w, dtype=np.float32), np.arange(self.h, dtype=np.float32))
                k = self.kinv.astype(np.float32)
                self._rays = np.stack([k[0] * u + k[1] * v + k[2], k[3] * v + k[4]], axis=2)
        return self._rays

    def pixel_rects(self, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
        """Pixel rectangles (P, 4) u0 v0 u1 v1 (inclusive, clipped; empty when u1 < u0) bounding boxes (P, 3)."""
        cam = self.cam
        P = lo.shape[0]
        sel = np.array([[(i >> k) & 1 for k in range(3)] for i in range(8)], dtype=bool)  # (8, 3)
        corners = np.where(sel[None], hi[:, None, :], lo[:, None, :])  # (P, 8, 3)
        pc = corners @ cam.R.T + cam.t
        z = pc[..., 2]
        rects = np.empty((P, 4), dtype=np.int64)
        full = np.array([0, 0, self.w - 1, self.h - 1])
        behind = z.min(axis=1) <= 1e-6
        zs = np.where(z > 1e-6, z, 1.0)
        xn, yn = pc[..., 0] / zs, pc[..., 1] / zs
        x_lo, x_hi, y_lo, y_hi = xn.min(1), xn.max(1), yn.min(1), yn.max(1)
        n = 24  # samples per edge of the normalised rectangle (its distorted image bounds the pixels to test)
        s = np.linspace(0.0, 1.0, n)
        ex = np.concatenate([np.outer(x_lo, 1 - s) + np.outer(x_hi, s), np.outer(x_lo, 1 - s) + np.outer(x_hi, s),
                             np.repeat(x_lo[:, None], n, 1), np.repeat(x_hi[:, None], n, 1)], axis=1)  # fmt: skip
        ey = np.concatenate([np.repeat(y_lo[:, None], n, 1), np.repeat(y_hi[:, None], n, 1),
                             np.outer(y_lo, 1 - s) + np.outer(y_hi, s), np.outer(y_lo, 1 - s) + np.outer(y_hi, s)], axis=1)  # fmt: skip
        if cam.has_distortion:
            ex, ey = distort_normalized(ex, ey, cam.dist)
        K = cam.K
        u = K[0, 0] * ex + K[0, 1] * ey + K[0, 2]
        v = K[1, 1] * ey + K[1, 2]
        pad = 2.0 if cam.has_distortion else 1.0
        rects[:, 0] = np.floor(u.min(1) - pad)
        rects[:, 1] = np.floor(v.min(1) - pad)
        rects[:, 2] = np.ceil(u.max(1) + pad)
        rects[:, 3] = np.ceil(v.max(1) + pad)
        rects[behind] = full
        rects[:, 0:2] = np.maximum(rects[:, 0:2], 0)
        rects[:, 2] = np.minimum(rects[:, 2], self.w - 1)
        rects[:, 3] = np.minimum(rects[:, 3], self.h - 1)
        return rects

    def cast(self, body: "_Body", want_normals: bool):
        """Ray-cast the body: (crop origin (x0, y0), depth (h, w), primitive index (h, w), camera normals or None)."""
        cam = self.cam
        rects = self.pixel_rects(body.lo, body.hi)
        ok = (rects[:, 2] >= rects[:, 0]) & (rects[:, 3] >= rects[:, 1])
        if not ok.any():
            return (0, 0), np.full((0, 0), np.inf, np.float32), np.full((0, 0), -1, np.int16), None
        x0, y0 = int(rects[ok, 0].min()), int(rects[ok, 1].min())
        x1, y1 = int(rects[ok, 2].max()), int(rects[ok, 3].max())
        # primitives in camera coordinates
        params = body.params.copy()
        R, t = cam.R, cam.t
        cap = body.kind == 0
        params[cap, 0:3] = body.params[cap, 0:3] @ R.T + t
        params[cap, 3:6] = body.params[cap, 3:6] @ R.T + t
        ell = ~cap
        params[ell, 0:3] = body.params[ell, 0:3] @ R.T + t
        M = body.params[ell, 3:12].reshape(-1, 3, 3) @ R.T  # world->unit sphere, composed with camera->world
        params[ell, 3:12] = M.reshape(-1, 9)
        idx = np.flatnonzero(ok)
        shape = (y1 - y0 + 1, x1 - x0 + 1)
        depth = np.full(shape, np.inf, np.float32)
        prim = np.full(shape, -1, np.int16)
        normals = np.zeros((*shape, 3), np.float32) if want_normals else np.zeros((1, 1, 3), np.float32)
        use_rays = cam.has_distortion
        rays = self.rays if use_rays else np.zeros((1, 1, 2), np.float32)
        _raycast(body.kind[idx], np.ascontiguousarray(params[idx]), np.ascontiguousarray(rects[idx]), rays, use_rays,
                 self.kinv, x0, y0, depth, prim, normals, want_normals)  # fmt: skip
        prim = np.where(prim >= 0, idx[np.maximum(prim, 0)], -1).astype(np.int16)
        return (x0, y0), depth, prim, (normals if want_normals else None)

    def mask(self, body: "_Body") -> np.ndarray:
        (x0, y0), depth, prim, _ = self.cast(body, False)
        m = np.zeros((self.h, self.w), bool)
        m[y0 : y0 + prim.shape[0], x0 : x0 + prim.shape[1]] = prim >= 0
        return m


class _Body:
    """The primitives of one pose packed for the ray caster."""

    def __init__(self, prims: list[Primitive]):
        P = len(prims)
        self.prims = prims
        self.kind = np.array([0 if isinstance(p, Capsule) else 1 for p in prims], dtype=np.int64)
        self.params = np.zeros((P, 12))
        self.lo = np.empty((P, 3))
        self.hi = np.empty((P, 3))
        self.material = np.array([_MATERIAL_NAMES.index(p.material) for p in prims])
        for i, p in enumerate(prims):
            if isinstance(p, Capsule):
                self.params[i, 0:3], self.params[i, 3:6], self.params[i, 6] = p.a, p.b, p.radius
            else:
                self.params[i, 0:3] = p.center
                self.params[i, 3:12] = (p.axes.T / p.radii[:, None]).ravel()  # x -> S^-1 A^T (x - c)
            self.lo[i], self.hi[i] = p.aabb()


# --- the room ---------------------------------------------------------------------------------------------------
_ROOM_HALF = 7.0  # m, walls at x, y = +-7
_ROOM_HEIGHT = 4.0  # m
_LIGHT = np.array([0.35, 0.55, 1.0]) / np.linalg.norm([0.35, 0.55, 1.0])


@njit(cache=True)
def _room_hits(rays, R, c, L, Hr):
    """Where each pixel's ray leaves the room box |x|, |y| <= L, 0 <= z <= Hr.

    Returns the surface id (0 floor, 1 wall x=-L, 2 x=+L, 3 y=-L, 4 y=+L, 5 ceiling, 6 none) and the hit
    point (world metres) per pixel.
    """
    h, w = rays.shape[0], rays.shape[1]
    surf = np.full((h, w), 6, np.int8)
    hit = np.zeros((h, w, 3), np.float32)
    axes = (2, 0, 0, 1, 1, 2)
    values = (0.0, -L, L, -L, L, Hr)
    for i in range(h):
        for j in range(w):
            xn, yn = rays[i, j, 0], rays[i, j, 1]
            d0 = R[0, 0] * xn + R[1, 0] * yn + R[2, 0]
            d1 = R[0, 1] * xn + R[1, 1] * yn + R[2, 1]
            d2 = R[0, 2] * xn + R[1, 2] * yn + R[2, 2]
            best = np.inf
            for k in range(6):
                a = axes[k]
                da = d0 if a == 0 else (d1 if a == 1 else d2)
                if da == 0.0:
                    continue
                t = (values[k] - c[a]) / da
                if t <= 0.0 or t >= best:
                    continue
                px, py, pz = c[0] + t * d0, c[1] + t * d1, c[2] + t * d2
                if abs(px) <= L + 1e-6 and abs(py) <= L + 1e-6 and pz >= -1e-6 and pz <= Hr + 1e-6:
                    best = t
                    surf[i, j] = k
                    hit[i, j, 0], hit[i, j, 1], hit[i, j, 2] = px, py, pz
    return surf, hit


class _Room:
    """The deterministic textured room of a seed: value-noise lattices, wall colours and posters."""

    def __init__(self, seed: int):
        rng = np.random.default_rng([int(seed), 0x51A7E])
        self.lattices = rng.random((6, 2, 64, 64)).astype(np.float32)  # per surface, two octaves
        palette = np.array([[196, 186, 168], [170, 182, 190], [186, 170, 160], [176, 188, 170], [200, 196, 186]], float)
        self.wall_rgb = palette[rng.permutation(len(palette))[:4]] * rng.uniform(0.85, 1.05, (4, 1))
        self.posters = []  # per wall: (s0, s1, z0, z1, rgb)
        for _ in range(4):
            items = []
            for _ in range(4):
                w, h = rng.uniform(0.5, 1.6), rng.uniform(0.4, 1.2)
                s0, z0 = rng.uniform(-_ROOM_HALF + 0.3, _ROOM_HALF - 0.3 - w), rng.uniform(0.25, 2.7 - h)
                items.append((s0, s0 + w, z0, z0 + h, rng.uniform(30, 230, 3)))
            self.posters.append(items)
        self.floor_rgb = np.array([[150, 142, 128], [88, 84, 80]], float) * rng.uniform(0.9, 1.1)

        self.poster_array = np.array([[(*it[:4], *it[4]) for it in wall] for wall in self.posters])  # (4, 4, 7)

    def render(self, view: _View) -> np.ndarray:
        """The clean plate of a camera without noise, (H, W, 3) uint8 RGB."""
        cam = view.cam
        surf, hit = _room_hits(view.rays, cam.R, cam.center, _ROOM_HALF, _ROOM_HEIGHT)
        out = np.empty((view.h, view.w, 3), np.uint8)
        _shade_room(surf, hit, self.lattices, self.wall_rgb, self.floor_rgb, self.poster_array, _ROOM_HALF, out)
        return out


@njit(cache=True)
def _value_noise(lat, s, t):
    """Two-octave value noise in [0, 1] at surface coordinates (metres); ``lat`` is (2, 64, 64)."""
    out = 0.0
    for octave in range(2):
        cell = 0.45 if octave == 0 else 0.07
        weight = 0.65 if octave == 0 else 0.35
        gs, gt = s / cell, t / cell
        fi, fj = math.floor(gs), math.floor(gt)
        fs, ft = gs - fi, gt - fj
        fs, ft = fs * fs * (3 - 2 * fs), ft * ft * (3 - 2 * ft)
        i0, j0 = int(fi) % 64, int(fj) % 64
        i1, j1 = (i0 + 1) % 64, (j0 + 1) % 64
        v = (lat[octave, i0, j0] * (1 - fs) + lat[octave, i1, j0] * fs) * (1 - ft)
        v += (lat[octave, i0, j1] * (1 - fs) + lat[octave, i1, j1] * fs) * ft
        out += weight * v
    return out


@njit(cache=True)
def _shade_room(surf, hit, lattices, wall_rgb, floor_rgb, posters, L, out):
    """Colour each pixel by the room surface its ray leaves through (see :func:`_room_hits`)."""
    h, w = surf.shape
    col = np.empty(3)
    for i in range(h):
        for j in range(w):
            k = surf[i, j]
            x, y, z = hit[i, j, 0], hit[i, j, 1], hit[i, j, 2]
            if k == 6:  # no surface (a camera outside the room looking away)
                col[0], col[1], col[2] = 150.0, 170.0, 200.0
            elif k == 0:  # floor: 0.5 m checkerboard
                c = (int(math.floor(x / 0.5)) + int(math.floor(y / 0.5))) & 1
                f = 0.8 + 0.4 * _value_noise(lattices[0], x, y)
                for ch in range(3):
                    col[ch] = floor_rgb[c, ch] * f
            elif k == 5:  # ceiling
                f = 0.9 + 0.1 * _value_noise(lattices[5], x, y)
                col[0], col[1], col[2] = 215.0 * f, 215.0 * f, 210.0 * f
            else:  # walls: textured panels, a skirting board and striped posters
                s = y if k <= 2 else x
                f = 0.68 + 0.5 * _value_noise(lattices[k], s, z) - 0.07 * (int(math.floor(s / 0.9)) & 1)
                if z < 0.12:
                    f *= 0.55
                for ch in range(3):
                    col[ch] = wall_rgb[k - 1, ch] * f
                for q in range(posters.shape[1]):
                    s0, s1, z0, z1 = posters[k - 1, q, 0], posters[k - 1, q, 1], posters[k - 1, q, 2], posters[k - 1, q, 3]
                    if s0 <= s <= s1 and z0 <= z <= z1:
                        stripes = 0.75 + 0.25 * math.sin((s - s0) * 23.0 + (z - z0) * 11.0)
                        for ch in range(3):
                            col[ch] = posters[k - 1, q, 4 + ch] * stripes
            # a soft falloff of the light with distance from the room centre
            fall = 1.05 - 0.25 * min(math.sqrt(x * x + y * y) / (L * 1.4), 1.0)
            for ch in range(3):
                v = col[ch] * fall + 0.5
                out[i, j, ch] = 0 if v < 0 else (255 if v >= 255 else int(v))


class _Renderer:
    """Renders masks, RGB frames and clean plates for a fixed set of cameras."""

    def __init__(self, cameras: Sequence[Camera], seed: int = 0):
        self.views = [_View(c) for c in cameras]
        self.seed = int(seed)
        if self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {seed}")
        self._room: _Room | None = None
        self._bank: dict[tuple, np.ndarray] = {}

    @property
    def room(self) -> _Room:
        if self._room is None:
            self._room = _Room(self.seed)
        return self._room

    def plate(self, i: int) -> np.ndarray:
        v = self.views[i]
        if self.seed not in v.plates:
            v.plates[self.seed] = self.room.render(v)
        return v.plates[self.seed]

    def _noise(self, shape: tuple[int, int], sigma: float, key: tuple) -> np.ndarray:
        """Gaussian sensor noise (sigma grey levels): a per-seed noise bank and a seeded window offset into it."""
        h, w = shape
        bk = (shape, sigma)
        if bk not in self._bank:
            rng = np.random.default_rng([self.seed, 0xB0B, h, w])
            self._bank = {bk: np.round(rng.standard_normal((h + 61, w + 157)) * sigma).astype(np.int16)}
        oy, ox = np.random.default_rng([self.seed, *key]).integers(0, (62, 158))
        return self._bank[bk], int(oy), int(ox)

    def masks(self, prims: list[Primitive]) -> list[np.ndarray]:
        body = _Body(prims)
        return [v.mask(body) for v in self.views]

    def rgb(self, i: int, prims: list[Primitive] | None, noise: float, frame: int, body: _Body | None = None):
        """(RGB image uint8 (H, W, 3), mask bool (H, W) or None) of camera i."""
        v = self.views[i]
        img = self.plate(i).copy()
        mask = None
        if prims is not None:
            body = body or _Body(prims)
            (x0, y0), depth, prim, normals = v.cast(body, True)
            hit = prim >= 0
            mask = np.zeros((v.h, v.w), bool)
            mask[y0 : y0 + hit.shape[0], x0 : x0 + hit.shape[1]] = hit
            if hit.any():
                n_world = normals[hit] @ v.cam.R  # camera -> world
                ii, jj = np.nonzero(hit)
                xy = v.rays[ii + y0, jj + x0]
                view_dir = np.hstack([xy, np.ones((len(xy), 1), np.float32)]) @ v.cam.R
                view_dir /= np.linalg.norm(view_dir, axis=1, keepdims=True)
                lambert = np.clip(n_world @ _LIGHT, 0, None)
                facing = np.abs(np.sum(n_world * view_dir, axis=1))
                shade = 0.28 + 0.52 * lambert + 0.25 * facing
                base = np.array([_MATERIALS[m] for m in _MATERIAL_NAMES], np.float32)[body.material[prim[hit]]]
                crop = img[y0 : y0 + hit.shape[0], x0 : x0 + hit.shape[1]]
                crop[hit] = (np.clip(base * shade[:, None], 0, 255) + 0.5).astype(np.uint8)
        if noise > 0:
            flat = img.reshape(v.h, v.w * 3)
            bank, oy, ox = self._noise(flat.shape, float(noise), (i, frame + 1))  # the plate is frame -1
            # integer image + rounded noise == rounded (image + noise)
            flat[:] = np.clip(flat.astype(np.int16) + bank[oy : oy + flat.shape[0], ox : ox + flat.shape[1]], 0, 255)
        return img, mask


def render_masks(cameras: Sequence[Camera], pose: Mapping | list | None) -> list[np.ndarray]:
    """Exact silhouettes of the body.

    Parameters
    ----------
    cameras : sequence of Camera
        Cameras with known image sizes.
    pose : dict, list of primitives or None
        A pose (see the module docstring), or the output of :func:`body_primitives`.

    Returns
    -------
    list of (H, W) bool ndarray
        Per camera: True where the ray through the pixel centre (with lens distortion) hits the body.
    """
    prims = pose if isinstance(pose, list) else body_primitives(pose)
    return _Renderer(cameras).masks(prims)


def render_rgb(
    cameras: Sequence[Camera],
    pose: Mapping | list | None = None,
    *,
    seed: int = 0,
    noise: float = 0.0,
    frame: int = 0,
    person: bool = True,
) -> list[np.ndarray]:
    """RGB images of the body (depth-ordered, shaded) in the textured room.

    Parameters
    ----------
    cameras : sequence of Camera
        Cameras with known image sizes.
    pose : dict, list of primitives or None
        A pose or the output of :func:`body_primitives`; ``None`` is :func:`default_pose`.
    seed : int
        Seed of the room's textures and of the noise.
    noise : float
        Standard deviation of Gaussian sensor noise, grey levels (0 for none).
    frame : int
        Frame index; with the seed and the camera index it selects the noise.
    person : bool
        False renders the clean plate (the room without the person).

    Returns
    -------
    list of (H, W, 3) uint8 ndarray
        RGB (not BGR) images.
    """
    r = _Renderer(cameras, seed)
    prims = (pose if isinstance(pose, list) else body_primitives(pose)) if person else None
    body = _Body(prims) if prims is not None else None
    return [r.rgb(i, prims, noise, frame, body)[0] for i in range(len(r.views))]


def render_background(cameras: Sequence[Camera], *, seed: int = 0, noise: float = 0.0) -> list[np.ndarray]:
    """Clean plates: :func:`render_rgb` without the person, (H, W, 3) uint8 RGB per camera."""
    r = _Renderer(cameras, seed)
    return [r.rgb(i, None, noise, -1)[0] for i in range(len(r.views))]


# --- capture writer ---------------------------------------------------------------------------------------------
def write_capture(
    out_dir: str | Path,
    motion: str = "walk",
    frames: int = 20,
    cameras: int | Sequence[Camera] = 8,
    size: tuple[int, int] = (640, 480),
    rgb: bool = True,
    seed: int = 0,
    *,
    fps: float = 30.0,
    height: float = 1.75,
    radius: float = 4.0,
    camera_height: float = 2.0,
    focal: float | None = None,
    distortion: float | Sequence[float] | None = None,
    noise: float = 2.0,
    root: Sequence[float] = (0.0, 0.0),
    yaw: float = 0.0,
    jpeg_quality: int = 95,
    check_view: bool = True,
) -> Path:
    """Write a synthetic capture folder that :mod:`hullpose.io.capture` reads.

    Layout::

        intri.yml, extri.yml          EasyMocap calibration
        mask/<cam>/NNNNNN.png         uint8 silhouettes, 0 background / 255 person
        images/<cam>/NNNNNN.jpg       RGB frames (rgb=True)
        background/<cam>.png          clean plates (rgb=True)
        gt/keypoints3d.json           ground-truth keypoints, metres, +z up
        gt/meta.json                  generator settings

    Parameters
    ----------
    out_dir : path
        Output folder (created; existing files are overwritten).
    motion : str
        One of :data:`MOTIONS`. A ``walk`` is centred on ``root`` (it passes ``root`` half-way); the default
        ring keeps about 1.5 s of it (45 frames at 30 fps) in view.
    frames : int
        Number of frames, numbered from 0.
    cameras : int or sequence of Camera
        Number of :func:`ring_cameras`, or the cameras themselves (with image sizes; ``size``,
        ``radius``, ``camera_height``, ``focal`` and ``distortion`` are then ignored).
    size : (width, height)
        Image size, pixels.
    rgb : bool
        Also write RGB frames and clean plates.
    seed : int
        Seed of the room's textures and the sensor noise; the same seed gives the same files.
    fps : float
        Frame rate, frames per second.
    height : float
        Person's height, metres.
    radius, camera_height : float
        Ring radius and camera height, metres.
    focal : float or None
        Focal length, pixels (``None``: fit the capture volume, see :func:`ring_cameras`).
    distortion : float, sequence or None
        Lens distortion (``k1`` or an OpenCV vector).
    noise : float
        Sensor noise standard deviation of the RGB frames and plates, grey levels.
    root : (x, y)
        Floor position of the person, metres.
    yaw : float
        Heading, degrees counter-clockwise from +y.
    jpeg_quality : int
        JPEG quality of the RGB frames.
    check_view : bool
        Raise if the person touches the border of any image.

    Returns
    -------
    Path
        ``out_dir``.
    """
    out = Path(out_dir)
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    if isinstance(cameras, (int, np.integer)):
        cams = ring_cameras(int(cameras), radius, camera_height, size, focal, distortion=distortion)
    else:
        cams = list(cameras)
    if motion not in MOTIONS:
        raise ValueError(f"unknown motion {motion!r}; expected one of {MOTIONS}")
    start = np.asarray(root, dtype=float)[:2].copy()
    if motion == "walk":  # centre the walk on root
        half = walk_speed(height) * (frames - 1) / fps / 2
        start -= half * np.array([-math.sin(math.radians(yaw)), math.cos(math.radians(yaw))])

    write_easymocap(cams, out)
    for c in cams:
        (out / "mask" / c.name).mkdir(parents=True, exist_ok=True)
        if rgb:
            (out / "images" / c.name).mkdir(parents=True, exist_ok=True)
    (out / "gt").mkdir(parents=True, exist_ok=True)
    renderer = _Renderer(cams, seed)
    jpeg = [cv2.IMWRITE_JPEG_QUALITY, int(jpeg_quality)]
    gt = []
    with _ImageWriter() as writer:  # encodes and writes on one thread while the next views render
        if rgb:
            (out / "background").mkdir(parents=True, exist_ok=True)
            for i, c in enumerate(cams):
                plate, _ = renderer.rgb(i, None, noise, -1)
                writer.put(out / "background" / f"{c.name}.png", cv2.cvtColor(plate, cv2.COLOR_RGB2BGR))
        for f in range(frames):
            pose = motion_pose(motion, f, fps, height=height, root=start, yaw=yaw)
            kp, prims = _build(pose)
            gt.append({"frame": f, "keypoints3d": np.round(kp, 6).tolist()})
            body = _Body(prims)
            for i, c in enumerate(cams):
                if rgb:
                    img, mask = renderer.rgb(i, prims, noise, f, body)
                else:
                    img, mask = None, renderer.views[i].mask(body)
                if check_view and (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any()):
                    raise ValueError(
                        f"frame {f}: the person leaves the view of camera {c.name}; use fewer frames, a larger "
                        "radius or a shorter focal length (or check_view=False)"
                    )
                writer.put(out / "mask" / c.name / f"{f:06d}.png", mask.astype(np.uint8) * 255)
                if img is not None:
                    writer.put(out / "images" / c.name / f"{f:06d}.jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), jpeg)

    doc = {"keypoints": list(KEYPOINT_NAMES), "units": "m", "up": "+z", "fps": fps, "frames": gt}
    (out / "gt" / "keypoints3d.json").write_text(json.dumps(doc, separators=(",", ":")))
    meta = {
        "generator": "hullpose.synthetic",
        "motion": motion,
        "frames": frames,
        "cameras": len(cams),
        "camera_names": [c.name for c in cams],
        "size": list(cams[0].size),
        "seed": seed,
        "fps": fps,
        "height": height,
        "rgb": rgb,
        "noise": noise,
        "distortion": None if distortion is None else np.ravel(distortion).tolist(),
        "root": np.asarray(root, float)[:2].tolist(),
        "yaw": yaw,
    }
    (out / "gt" / "meta.json").write_text(json.dumps(meta, indent=2))
    return out


class _ImageWriter:
    """``cv2.imwrite`` on one background thread (OpenCV releases the GIL), with a bounded backlog."""

    def __init__(self, backlog: int = 32):
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hullpose-imwrite")
        self._pending: deque = deque()
        self._backlog = backlog

    def put(self, path: Path, img: np.ndarray, params: list[int] | None = None) -> None:
        self._pending.append(self._pool.submit(self._write, str(path), img, params or []))
        while len(self._pending) > self._backlog:
            self._pending.popleft().result()

    @staticmethod
    def _write(path: str, img: np.ndarray, params: list[int]) -> None:
        if not cv2.imwrite(path, img, params):
            raise OSError(f"{path}: could not write the image")

    def __enter__(self) -> "_ImageWriter":
        return self

    def __exit__(self, *exc) -> None:
        try:
            while self._pending:
                self._pending.popleft().result()  # re-raises a failed write
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)
