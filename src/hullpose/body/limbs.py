"""Rule 6, the limbs' joints: at curvature extrema of the resampled branches, else by body proportions.

A limb's branch runs from the trunk to its end point. Its distal joint (ankle, wrist) is placed first,
from the end, then the middle joint (knee, elbow) a segment's length above it where the branch bends,
then the proximal joint (hip, shoulder) along the proximal segment's axis. Beyond the method: a joint on
a straight limb (no curvature extremum) is placed by proportions with a lower confidence, and hands and
feet are centroids of the hull their branch owns (body-part centres, not skeleton tips).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from hullpose.body.curves import arc_lengths, point_at, principal_axis, resample, sharpest_bend
from hullpose.body.evidence import Joint, RegistrationParams
from hullpose.body.proportions import FOOT_LENGTH, FOREARM, HAND, SHANK, THIGH, UPPER_ARM

#: Hand centres: the centroid of the hull a hand's branch owns beyond half a hand's length from its end
#: point. From the wrist (0.8 hand lengths from the end), the hull's excess around the wrist pulled it
#: 16 mm towards the wrist on the clean shared captures. Chosen among 0.4/0.5/0.6/0.8: 0.5 is best, or
#: within 0.3 mm of it, on every shared capture, and on the synthetic capsule body of the tests it takes
#: the hands from 22-39 to 7-19 mm. (The same for the feet, from a third of a foot past the ankle,
#: halved the feet's error on the shared captures but doubled it on the capsule body: not kept.)
HAND_FROM_END = 0.5

#: ``centroid(path_vox, raw_arc, s_from)``: the centroid of the hull owned by the path beyond raw arc
#: length ``s_from``, or None (see :meth:`hullpose.body.cues.PartCentroids.beyond`).
Centroid = Callable[[list, np.ndarray, float], "np.ndarray | None"]


@dataclass
class Limb:
    """The joints of one limb branch, in voxels, each with its confidence (None: the branch is too short).

    Legs: root = hip, middle = knee, distal = ankle, end = foot. Arms: root = shoulder, middle = elbow,
    distal = wrist (not a model keypoint), end = hand.
    """

    curve: np.ndarray  # the smoothed branch, from the trunk to the end point
    root: Joint | None = None
    middle: Joint | None = None
    distal: Joint | None = None
    end: Joint | None = None


class _Branch:
    """A limb's raw voxel path and its smoothed, resampled curve."""

    def __init__(self, vox: list, raw_pts: np.ndarray, raw_arc: np.ndarray, smooth: float):
        self.vox, self.raw_arc = vox, raw_arc
        self.pts, self.arc = resample(raw_pts, 1.0, smooth)
        self.length = self.arc[-1]
        self.to_raw = raw_arc[-1] / max(self.length, 1e-9)  # smoothed arc length -> raw voxel-path arc length

    def at(self, s: float) -> np.ndarray:
        return point_at(self.pts, self.arc, s)

    def part_centre(self, centroid: Centroid, s_from: float) -> Joint:
        """The centroid of the hull the branch owns beyond (smoothed) arc length ``s_from``, else its end point."""
        c = centroid(self.vox, self.raw_arc, s_from * self.to_raw)
        return (c, 0.9) if c is not None else (self.pts[-1], 0.5)


def leg_joints(vox: list, raw_pts: np.ndarray, raw_arc: np.ndarray, centroid: Centroid, smooth: float, H: float, params: RegistrationParams) -> Limb:
    """Foot centroid, ankle (the bend between shank and foot), knee and hip of a leg's branch."""
    b = _Branch(vox, raw_pts, raw_arc, smooth)
    if b.length < 0.1 * H:
        return Limb(b.pts)
    L = b.length
    # ankle: where the shank turns into the foot, within a foot's length of the end
    s_ank, ang = sharpest_bend(b.pts, b.arc, L - 1.3 * FOOT_LENGTH * H, L - 0.25 * FOOT_LENGTH * H, 0.05 * H)
    if ang < params.bend_degrees:
        s_ank = L - 0.6 * FOOT_LENGTH * H
    limb = Limb(b.pts, distal=(b.at(s_ank), 0.9 if ang >= params.bend_degrees else 0.6))
    limb.end = b.part_centre(centroid, s_ank + 0.01 * H)
    limb.middle, limb.root = _middle_and_root(b, s_ank, SHANK, THIGH, H, params)
    return limb


def arm_joints(vox: list, raw_pts: np.ndarray, raw_arc: np.ndarray, centroid: Centroid, smooth: float, H: float, params: RegistrationParams) -> Limb:
    """Hand centroid, wrist (a hand's length from the end, less the tip's retreat), elbow and shoulder."""
    b = _Branch(vox, raw_pts, raw_arc, smooth)
    if b.length < 0.1 * H:
        return Limb(b.pts)
    s_wr = b.length - 0.8 * HAND * H
    limb = Limb(b.pts, end=b.part_centre(centroid, b.length - HAND_FROM_END * HAND * H))
    limb.distal = (b.at(s_wr), 0.6)
    limb.middle, limb.root = _middle_and_root(b, s_wr, FOREARM, UPPER_ARM, H, params)
    return limb


def _middle_and_root(b: _Branch, s_dist: float, seg_mid: float, seg_prox: float, H: float, params: RegistrationParams) -> tuple[Joint, Joint]:
    """The middle joint (knee, elbow) and the root (hip, shoulder) above the distal joint at ``s_dist``.

    The middle joint is at the curvature extremum between its expected place (a shank or forearm from the
    distal joint) and a third of a segment towards the end, else by proportion. Not towards the trunk:
    where a limb hangs against the body its branch turns into the torso's medial axis, a sharper turn than
    a straight elbow's, and taking it put elbows 70-125 mm too high on the 6-camera walk. The root lies a
    proximal segment along that segment's axis from the middle joint, fitted over the half next to the
    middle joint (nearer the trunk the branch bends into the torso's medial axis).
    """
    expect = s_dist - seg_mid * H
    s_mid, ang = sharpest_bend(b.pts, b.arc, expect, expect + 0.35 * seg_mid * H, 0.06 * H)
    if ang >= params.bend_degrees and s_mid > 0:
        middle = (b.at(s_mid), 0.9)
    else:
        s_mid = max(expect, 0.0)
        middle = (b.at(s_mid), 0.6)
    prox = b.pts[(b.arc <= s_mid) & (b.arc >= s_mid - 0.5 * seg_prox * H)]
    if len(prox) >= 3:
        d = principal_axis(prox[::-1])  # pointing from the middle joint towards the trunk
        return middle, (middle[0] + d * seg_prox * H, 0.7)
    return middle, (b.pts[0], 0.4)


def folded_knee(hip: np.ndarray, knee: np.ndarray, ankle: np.ndarray, thigh: float, shank: float) -> np.ndarray | None:
    """The knee of a leg folded beyond a right angle, or None for a straighter leg.

    A folded thigh lies on its calf and the two merge into one blob of the hull, whose skeleton cuts the
    corner: the bend is not on the branch and the knee found there sits inside the fold. Such a knee
    is put a thigh's length from the hip and a shank's from the ankle, on the side where the branch's
    knee is (the circle of such points is then wide, so the side is well defined). Folded beyond a right
    angle means the hip and ankle are closer than sin(45 deg) of the leg's length.
    """
    d = ankle - hip
    span = float(np.linalg.norm(d))
    if span < 1e-9 or span >= np.sin(np.radians(45)) * (thigh + shank):
        return None
    u = d / span
    along = (thigh**2 - shank**2 + span**2) / (2 * span)  # the circle's centre, from the hip along u
    radius = np.sqrt(max(thigh**2 - along**2, 0.0))
    centre = hip + along * u
    off = knee - centre
    off -= (off @ u) * u
    if np.linalg.norm(off) < 1e-9:
        return None
    return centre + radius * off / np.linalg.norm(off)


def near_root(limb: Limb, reach: float | None) -> np.ndarray:
    """Mean point of a limb's smoothed branch, or of its first ``reach`` of arc from the trunk."""
    pts = limb.curve
    if reach is None or len(pts) < 2:
        return pts.mean(axis=0)
    arc = arc_lengths(pts)
    return pts[arc <= max(reach, arc[1])].mean(axis=0)
