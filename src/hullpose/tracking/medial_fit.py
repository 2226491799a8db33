"""Limbs fitted to the hull: each elbow and knee placed where its two bones lie along the medial axis.

Given a limb's root and end (shoulder and hand, hip and ankle) from the track and its two bone lengths, the
middle joint lies on a circle around the root-end line. Of 48 points on that circle, the one is taken whose
two bones run closest to the frame's medial points (the thinned skeleton's voxels; mean distance of 16
points along the bones, each clipped so one far point does not decide), with a pull towards where the
track had it. An elbow the per-frame method put inside the torso, or off the arm where a hand rests on a
knee, comes back onto the arm; a limb whose best bones still lie off the medial axis is left as it was.

Axis legend: F frames, K = 18 keypoints, N points on the circle.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from hullpose.body.kinematics import JOINT_INDEX
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES

#: (root, middle, end) of each limb.
LIMBS: tuple[tuple[int, int, int], ...] = tuple(
    (INDEX[f"{side}_{a}"], INDEX[f"{side}_{b}"], INDEX[f"{side}_{c}"])
    for side in ("left", "right")
    for a, b, c in (("shoulder", "elbow", "hand"), ("hip", "knee", "ankle"))
)
_CIRCLE = 48
_ALONG = np.linspace(0.0, 1.0, 8)[:, None, None]


def middle_joint_circle(root: np.ndarray, end: np.ndarray, upper: float, lower: float, n: int = _CIRCLE) -> np.ndarray | None:
    """(n, 3) the places a middle joint can take between ``root`` and ``end`` with bones ``upper`` and
    ``lower`` long, or None when the two cannot meet (the limb would have to stretch or fold through)."""
    d = end - root
    dist = float(np.linalg.norm(d))
    if dist < 1e-9 or dist >= upper + lower or dist <= abs(upper - lower):
        return None
    axis = d / dist
    along = (upper**2 - lower**2 + dist**2) / (2 * dist)
    radius = np.sqrt(max(upper**2 - along**2, 0.0))
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    p = np.cross(axis, helper)
    p /= np.linalg.norm(p)
    q = np.cross(axis, p)
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return root + along * axis + radius * (np.cos(angle)[:, None] * p + np.sin(angle)[:, None] * q)


def _best_on_circle(tree: cKDTree, root, middle, end, circle: np.ndarray, clip: float, pull: float) -> tuple[np.ndarray, float]:
    """The circle point whose bones lie closest to the medial axis (pulled towards ``middle``), and their
    mean clipped distance from it."""
    samples = np.concatenate([root + _ALONG * (circle - root), circle + _ALONG * (end - circle)])  # (16, N, 3)
    dist, _ = tree.query(samples.reshape(-1, 3))
    off = np.minimum(dist.reshape(samples.shape[:2]), clip).mean(axis=0)
    best = int(np.argmin(off + pull * np.sum((circle - middle) ** 2, axis=1)))
    return circle[best], float(off[best])


def fit_to_medial_axis(
    poses: np.ndarray, medial: list[np.ndarray | None], lengths: np.ndarray, stature: float, *, tolerance: float = 0.01
) -> tuple[np.ndarray, np.ndarray]:
    """Elbows and knees of tracked ``poses`` (F, K, 3) moved onto the frames' medial axes.

    ``medial``: each frame's medial points (or None); ``lengths``: the skeleton's (J,) bone lengths.
    Returns the poses with the middle joints moved and (F, K) True where one was: where the best bones lie
    within ``tolerance`` x stature of the medial axis on average. Distances are clipped at 3.5 % of the
    stature; the pull towards the track is its squared distance over the stature (for a 1.7 m person,
    10 cm off the track weighs as 6 mm off the axis).
    """
    out = np.array(poses, float)
    moved = np.zeros(out.shape[:2], bool)
    clip, pull = 0.035 * stature, 1.0 / stature
    for f, pts in enumerate(medial):
        if pts is None or len(pts) < 2 or not np.all(np.isfinite(out[f])):
            continue
        tree = cKDTree(np.asarray(pts, float))
        for r, m, e in LIMBS:
            upper = lengths[JOINT_INDEX[KEYPOINT_NAMES[m]]]
            lower = lengths[JOINT_INDEX[KEYPOINT_NAMES[e]]]
            circle = middle_joint_circle(out[f, r], out[f, e], upper, lower)
            if circle is None:
                continue
            best, off = _best_on_circle(tree, out[f, r], out[f, m], out[f, e], circle, clip, pull)
            if off <= tolerance * stature:
                out[f, m], moved[f, m] = best, True
    return out, moved

