"""The synthetic body: capsules and ellipsoids posed by joint angles, and its ground-truth keypoints.

The body is a union of capsules and ellipsoids on the 18-keypoint kinematic skeleton of
:mod:`hullpose.io.keypoints`, with adult proportions scaled to a height (after Winter's anthropometric
segment ratios). It is posed by named joint angles (a pose dictionary, below) or by the built-in motions
of :mod:`hullpose.synthetic.motions`.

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

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from hullpose.io.keypoints import KEYPOINT_NAMES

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

_UP = np.array([0.0, 0.0, 1.0])
_DOWN = -_UP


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


class _Parts:
    """The keypoints and primitives of a pose as forward kinematics adds them; radii in fractions of the height."""

    def __init__(self, height: float):
        self.H = height
        self.kp: dict[str, np.ndarray] = {}
        self.prims: list[Primitive] = []

    def cap(self, name, a, b, r, mat):
        self.prims.append(Capsule(name, a, b, r * self.H, mat))

    def ell(self, name, c, R, radii, mat):
        self.prims.append(Ellipsoid(name, c, R, np.asarray(radii, float) * self.H, mat))


def _trunk(b: _Parts, q: dict, pelvis: np.ndarray, R_root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pelvis, spine, neck and head; returns the chest keypoint and the chest's rotation."""
    H, up = b.H, _UP
    spine_base = pelvis + R_root @ up * (_SPINE_BASE * H)
    lean, bend, twist = q["spine_lean"], q["spine_bend"], q["spine_twist"]
    R_chest = R_root @ _rx(-lean) @ _ry(bend) @ _rz(twist)
    R_abd = R_root @ _rx(-lean / 2) @ _ry(bend / 2) @ _rz(twist / 2)
    chest = spine_base + R_chest @ up * (_SPINE * H)
    neck = chest + R_chest @ up * (_NECK * H)
    R_head = R_chest @ _rx(-q["neck_flexion"]) @ _rz(q["neck_rotation"])
    head = neck + R_head @ up * (_HEAD * H)
    b.kp.update(pelvis=pelvis, chest=chest, neck=neck, head=head)

    b.ell("head", head, R_head, (0.045, 0.056, 0.066), "skin")
    b.cap("neck", chest + R_chest @ up * (0.02 * H), neck + R_head @ up * (0.03 * H), 0.030, "skin")
    b.ell("chest", chest + R_chest @ up * (-0.06 * H), R_chest, (0.095, 0.062, 0.100), "shirt")
    b.ell("abdomen", spine_base + R_abd @ up * (0.10 * H), R_abd, (0.085, 0.058, 0.090), "shirt")
    b.ell("pelvis", pelvis + R_root @ up * (0.03 * H), R_root, (0.098, 0.062, 0.075), "trousers")
    return chest, R_chest


def _arm(b: _Parts, side: str, sgn: float, ang: dict, chest: np.ndarray, R_chest: np.ndarray) -> None:
    """One arm: abduction in the frontal plane, then flexion forwards; the elbow bends the forearm forwards."""
    H = b.H
    shoulder = chest + R_chest @ np.array([sgn * _SHOULDER_HALF * H, 0.0, 0.0])
    R_ua = R_chest @ _rx(ang["shoulder_flexion"]) @ _ry(-sgn * ang["shoulder_abduction"])
    elbow = shoulder + R_ua @ _DOWN * (_UPPER_ARM * H)
    R_fa = R_ua @ _rx(ang["elbow_flexion"])
    wrist = elbow + R_fa @ _DOWN * (_FOREARM * H)
    hand = wrist + R_fa @ _DOWN * (_HAND * H / 2)
    b.kp[f"{side}_shoulder"], b.kp[f"{side}_elbow"], b.kp[f"{side}_hand"] = shoulder, elbow, hand
    b.cap(f"{side}_shoulder", chest, shoulder, 0.030, "shirt")
    b.cap(f"{side}_upper_arm", shoulder, elbow, 0.026, "shirt")
    b.cap(f"{side}_forearm", elbow, wrist, 0.021, "skin")
    b.ell(f"{side}_hand", hand, R_fa, (0.013, 0.026, _HAND / 2), "skin")


def _leg(b: _Parts, side: str, sgn: float, ang: dict, pelvis: np.ndarray, R_root: np.ndarray) -> None:
    """One leg: flexion forwards after abduction; the knee bends the shank backwards; the ankle lifts the toes."""
    H = b.H
    hip = pelvis + R_root @ np.array([sgn * _HIP_HALF * H, 0.0, 0.0])
    R_th = R_root @ _rx(ang["hip_flexion"]) @ _ry(-sgn * ang["hip_abduction"])
    knee = hip + R_th @ _DOWN * (_THIGH * H)
    R_sh = R_th @ _rx(-ang["knee_flexion"])
    ankle = knee + R_sh @ _DOWN * (_SHANK * H)
    R_ft = R_sh @ _rx(ang["ankle_flexion"])
    drop = (_ANKLE_H - _FOOT_R) * H  # ankle above the foot capsule's axis
    heel = ankle + R_ft @ np.array([0.0, -(0.25 * _FOOT - _FOOT_R) * H, -drop])
    toe = ankle + R_ft @ np.array([0.0, (0.75 * _FOOT - _FOOT_R) * H, -drop])
    foot = (heel + toe) / 2  # centroid of the foot, heel to toes: ahead of and below the ankle
    b.kp[f"{side}_hip"], b.kp[f"{side}_knee"], b.kp[f"{side}_ankle"], b.kp[f"{side}_foot"] = hip, knee, ankle, foot
    b.cap(f"{side}_thigh", hip, knee, 0.043, "trousers")
    b.cap(f"{side}_shank", knee, ankle, 0.029, "trousers")
    b.cap(f"{side}_foot", heel, toe, _FOOT_R, "shoes")


def _build(pose: Mapping | None) -> tuple[np.ndarray, list[Primitive]]:
    """Forward kinematics: the (18, 3) keypoints and the body primitives of a pose."""
    q = _resolve(pose)
    x0, y0, z0 = q["root"]
    b = _Parts(q["height"])
    R_root = _rz(q["root_yaw"])
    pelvis = np.array([x0, y0, 0.0])
    chest, R_chest = _trunk(b, q, pelvis, R_root)
    for side, sgn in (("left", -1.0), ("right", 1.0)):
        ang = {a: q[f"{side}_{a}"] for a in _SIDE_ANGLES}
        _arm(b, side, sgn, ang, chest, R_chest)
        _leg(b, side, sgn, ang, pelvis, R_root)

    shift = np.zeros(3)
    if q["anchor"] == "feet":
        mid = (b.kp["left_ankle"] + b.kp["right_ankle"]) / 2
        shift[:2] = np.array([x0, y0]) - mid[:2]
    shift[2] = -min(_lowest_z(p) for p in b.prims) if z0 is None else z0
    keypoints = np.stack([b.kp[n] for n in KEYPOINT_NAMES]) + shift
    return keypoints, [_translated(p, shift) for p in b.prims]


def pose_keypoints(pose: Mapping | None) -> np.ndarray:
    """The 18 ground-truth keypoints of a pose.

    Parameters
    ----------
    pose : dict or None
        Joint angles and root (see the module docstring); ``None`` is :func:`default_pose`.

    Returns
    -------
    (18, 3) ndarray
        World positions, metres, in :data:`~hullpose.io.keypoints.KEYPOINT_NAMES` order.
    """
    return _build(pose)[0]


def body_primitives(pose: Mapping | None) -> list[Primitive]:
    """The body of a pose as a list of :class:`Capsule` and :class:`Ellipsoid` (world metres)."""
    return _build(pose)[1]


def _as_primitives(pose_or_primitives: Mapping | list | None) -> list[Primitive]:
    """A list of primitives as it is, or the primitives of a pose."""
    return pose_or_primitives if isinstance(pose_or_primitives, list) else body_primitives(pose_or_primitives)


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
    prims = _as_primitives(pose_or_primitives)
    p = np.atleast_2d(np.asarray(points, dtype=float))
    inside = np.zeros(len(p), bool)
    for prim in prims:
        inside |= prim.contains(p, margin)
    return inside
