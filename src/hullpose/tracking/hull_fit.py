"""Arms held inside the hull: an elbow placed where both of its bones lie inside the visual hull.

The hull holds the body, so an arm's two bones lie wholly inside it. Where an upper arm hangs against the
torso the hull's skeleton has no arm at all (the torso's medial axis runs 15-20 cm from it), and the
per-frame method puts the elbow inside the chest while the hand, an end point, is right. Given the
track's shoulder, the per-frame hand and the two bone lengths, the elbow lies on a circle; usually a
short arc of it keeps both bones inside the hull (in two of kick's first frames, one of 24 points: the
one 5 cm from the truth). The middle of that arc (of the arcs, the one passing nearest the track's
elbow) becomes the elbow's evidence, and the per-frame hand is kept. Where the whole circle is inside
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
from hullpose.io.keypoints import KEYPOINT_NAMES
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
            if inside.any() and not inside.all():
                out[f, elbow] = arc_middle(circle, inside, poses[f, elbow])
                placed[f, elbow] = True
    return out, placed


def arc_middle(circle: np.ndarray, inside: np.ndarray, near: np.ndarray) -> np.ndarray:
    """The middle of the run of ``inside`` points of ``circle`` (N, 3, evenly spaced; runs wrap around)
    that passes nearest ``near``, on the circle: an arm's hull holds an arc centred on its elbow."""
    n = len(circle)
    start = int(np.argmin(inside))  # an outside point: runs do not wrap from here
    order = (start + np.arange(n)) % n
    runs, run = [], []
    for i in order:
        if inside[i]:
            run.append(i)
        elif run:
            runs, run = runs + [run], []
    runs += [run] if run else []
    best = min(runs, key=lambda r: float(np.min(np.sum((circle[r] - near) ** 2, axis=1))))
    centre = circle.mean(axis=0)
    middle = circle[best].mean(axis=0) - centre
    if np.linalg.norm(middle) < 1e-12:  # a half circle or more: its mean is the centre
        return circle[best[len(best) // 2]]
    return centre + np.linalg.norm(circle[0] - centre) * middle / np.linalg.norm(middle)
