"""Arms held inside the hull: an elbow placed where both of its bones lie inside the visual hull.

The hull holds the body, so an arm's two bones lie wholly inside it. Where an upper arm hangs against
the torso the hull's skeleton has no arm at all (the torso's medial axis runs 15-20 cm from it), and the
per-frame method puts the elbow inside the chest while the hand, an end point, is right. Given the
track's shoulder, the per-frame hand and the two bone lengths, the elbow lies on a circle; part of it
keeps both bones inside the hull, but that part reaches into the chest too (the torso is hull as well).
An arm does not pass through the torso, so of the circle's points whose bones lie inside the hull the
one farthest from the trunk's axis (the track's pelvis to neck) becomes the elbow's evidence, and the
per-frame hand is kept; only points on the shoulder's side of the body's midplane count, as the part of
the circle inside the hull can reach through the torso to the far side. Where the whole circle is inside
(an arm in front of the body) or none of it, the hull says nothing. Legs are left out: a folded thigh
and calf merge into one blob of hull, in which many wrong knees lie (tried: the deep squat 2.7 mm
worse).

Axis legend: F frames, K = 18 keypoints, N points on the circle.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from hullpose.body.kinematics import JOINT_INDEX
from hullpose.hull.sketch import HullSketch
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES
from hullpose.tracking.medial_fit import LIMBS, limb_samples, middle_joint_circle

#: Shoulder, elbow, hand of each arm.
ARMS = tuple(limb for limb in LIMBS if KEYPOINT_NAMES[limb[0]].endswith("shoulder"))
_CIRCLE = 24
_ALONG = np.linspace(0.05, 0.95, 10)[:, None, None]


def bones_inside(sketch: HullSketch, occupancy: np.ndarray, root: np.ndarray, middles: np.ndarray, end: np.ndarray) -> np.ndarray:
    """(N,) whether both bones root -> middle -> end lie inside the hull, for each of ``middles`` (N, 3)."""
    return sketch.contains(limb_samples(root, middles, end, _ALONG), occupancy).all(axis=0)  # samples (20, N, 3)


def elbows_inside_hull(
    poses: np.ndarray,
    points: np.ndarray,
    conf: np.ndarray,
    trusted: np.ndarray,
    settled: np.ndarray,
    hulls: Sequence[HullSketch | None],
    lengths: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Elbows placed inside the hull, for the arms whose hand the track did not trust (``trusted`` (F, K)
    False) and where neither the hand nor the elbow was ``settled`` (F, K) on the medial axis.

    ``poses`` (F, K, 3) the track (NaN where it has no pose); ``points`` (F, K, 3) and ``conf`` (F, K) the
    evidence; ``hulls`` each frame's sketch (or None). Returns the evidence with those elbows replaced and
    (F, K) True where an elbow was.
    """
    out = np.array(points, float)
    placed = np.zeros(out.shape[:2], bool)
    for f, sketch in enumerate(hulls):
        if sketch is None or not np.all(np.isfinite(poses[f])):
            continue
        occupancy = None
        for shoulder, elbow, hand in ARMS:
            if trusted[f, hand] or settled[f, hand] or settled[f, elbow]:
                continue
            if conf[f, hand] <= 0 or not np.all(np.isfinite(points[f, hand])):
                continue
            upper, lower = lengths[JOINT_INDEX[KEYPOINT_NAMES[elbow]]], lengths[JOINT_INDEX[KEYPOINT_NAMES[hand]]]
            circle = middle_joint_circle(poses[f, shoulder], points[f, hand], upper, lower, _CIRCLE)
            if circle is None:
                continue
            occupancy = sketch.occupancy() if occupancy is None else occupancy
            inside = bones_inside(sketch, occupancy, poses[f, shoulder], circle, points[f, hand])
            if not inside.any() or inside.all():
                continue  # the hull says nothing
            inside &= on_own_side(circle, poses[f, shoulder], poses[f, INDEX["chest"]])
            if inside.any():
                out[f, elbow] = farthest_from_trunk(circle[inside], poses[f, INDEX["pelvis"]], poses[f, INDEX["neck"]])
                placed[f, elbow] = True
    return out, placed


def on_own_side(elbows: np.ndarray, shoulder: np.ndarray, chest: np.ndarray) -> np.ndarray:
    """(N,) whether each of ``elbows`` (N, 3) lies on its ``shoulder``'s side of the body's midplane (through
    the ``chest``, across the shoulder line): an elbow crosses it only with the whole upper arm across the
    chest, while the part of a circle the hull keeps can reach across the torso (a kick's guard at a third
    of the frame rate: a left elbow placed on the right of the chest, 450 mm off)."""
    return (elbows - chest) @ (shoulder - chest) > 0


def farthest_from_trunk(points: np.ndarray, pelvis: np.ndarray, neck: np.ndarray) -> np.ndarray:
    """Of ``points`` (N, 3), the one farthest from the trunk's axis, the line through ``pelvis`` and
    ``neck`` (from ``pelvis`` itself when the two coincide)."""
    rel = points - pelvis
    axis = neck - pelvis
    if np.linalg.norm(axis) > 1e-12:
        axis = axis / np.linalg.norm(axis)
        rel = rel - (rel @ axis)[:, None] * axis
    return points[int(np.argmax(np.linalg.norm(rel, axis=1)))]
