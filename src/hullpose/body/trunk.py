"""The trunk: the head-to-pelvis curve, the neck at its thinnest, the head's centre, shoulders, hips.

The skeleton's arm and leg branches join the trunk at its medial axis, not at the joints, so the
shoulders come from the hull's cross-section at shoulder height, and the hips from a rigid trunk and
pelvis; chest and pelvis are the midpoints of the shoulders and of the hips (the model's definition).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter1d

from hullpose.body.cues import box_around, points_in_box
from hullpose.body.curves import point_at, resample
from hullpose.body.evidence import Estimate, Evidence
from hullpose.body.proportions import HIP_HALF_SEPARATION, TRUNK
from hullpose.io.keypoints import INDEX

#: Shoulder-joint geometry as fractions of stature: the joint centres lie this far below the middle of
#: the neck (Drillis & Contini: shoulder height 0.818 H, neck ~0.88 H)...
SHOULDER_DROP = 0.07
#: ...at most this far from the midline (half the biacromial breadth, 0.129 H, plus soft tissue)...
SHOULDER_HALF_WIDTH = 0.135
#: ...and this far inside the outer surface of the shoulder (the deltoid's thickness), at the depth of
#: the section's outer part within this of the torso's middle (the chest's half-depth, ~0.07 H, and a
#: margin).
SHOULDER_INSET = 0.03
SHOULDER_HALF_DEPTH = 0.08
#: An elbow farther than this from the trunk's axis holds its arm away from the body (the shoulder's
#: half-width and a limb's thickness): that upper arm is left out of the shoulder's section, in
#: :data:`UPPER_ARM_PASSES` passes (each from the shoulder the last one found), beyond this share of
#: the way from the shoulder and within this radius of it (fractions of stature: about the upper arm's
#: diameter, its girth of ~0.17 H over pi, so its radius and a margin).
ARM_AWAY = 0.17
UPPER_ARM_PASSES = 3
UPPER_ARM_FROM = 0.35
UPPER_ARM_RADIUS = 0.05
#: The pelvis's cross-section for :func:`centre_front_to_back`: a slab this thick (fraction of stature,
#: either side of the hips' midpoint), between the two hip joints, and at most this far in front of or
#: behind the midpoint (the hip's depth is about 0.2 H: the hull there, not a hand held before it).
PELVIS_SLAB = 0.015
PELVIS_HALF_DEPTH = 0.12
#: A flexed thigh lies in that section in front of its hip joint (a kick's raised leg, a squat, a run's
#: swing leg): the thigh beyond this share of the way from the hip to the knee, within this radius of
#: its axis (fractions of stature: the thigh's girth at its top, ~0.35 H, over 2 pi), is left out of it.
THIGH_FROM = 1.0 / 3.0
THIGH_RADIUS = 0.06
#: The pelvis's cross-section for :func:`pelvis_lateral`: half-thickness and radius (fractions of stature).
PELVIS_SECTION = 0.03
PELVIS_SECTION_RADIUS = 0.12
#: The shoulder girdle's cross-section for :func:`shoulder_lateral`: its height below the neck's middle
#: (the acromions, 0.818 H, against the neck's ~0.875 H), half-thickness and radius (fractions of stature).
SHOULDER_SECTION_DROP = 0.055
SHOULDER_SECTION = 0.02
SHOULDER_SECTION_RADIUS = 0.08
#: The neck's stretch: places along the trunk whose hull radius is this much (fraction of stature, about
#: 1 cm) above the thinnest count e times less. Over the shared captures this middle lies 20 mm from
#: the ground truth's neck on average, against 25 mm for the thinnest point (nearer on every capture),
#: and it changes by under 1 mm between two thirds and 4/3 of this value.
NECK_SOFTNESS = 0.006
#: How much longer than wide a section must be to say which way the trunk is turned there.
SECTION_ELONGATION = 1.3


@dataclass
class Trunk:
    """The trunk's smoothed curve from the head's end to the pelvis node (voxels), and where the chest is."""

    curve: np.ndarray
    arc: np.ndarray
    chest_s: float  # arc length of the chest: the mean of the arms' attachments, else 35 % of the way
    attach: list  # per hand, the trunk node its arm leaves from

    @property
    def pelvis(self) -> np.ndarray:
        return self.curve[-1]

    @property
    def chest(self) -> np.ndarray:
        return point_at(self.curve, self.arc, self.chest_s)


def trace_trunk(ev: Evidence, head, pelvis, hands: list) -> Trunk:
    """The trunk's curve and the nodes where the arms of ``hands`` leave it."""
    tree = ev.tree
    curve, arc = resample(ev.curve(tree.path(head, pelvis))[0], 1.0, ev.smooth)
    attach = []
    for h in hands:
        on_trunk = set(tree.nodes_on(head, pelvis))
        attach.append([n for n in tree.nodes_on(head, h) if n in on_trunk][-1])
    chest_s = float(np.mean([tree.dist(head, a) for a in attach])) if attach else 0.35 * arc[-1]
    return Trunk(curve, arc, chest_s, attach)


def find_neck(ev: Evidence, trunk: Trunk, H: float) -> tuple[np.ndarray, float]:
    """The neck: the middle of the trunk's thinnest stretch (:func:`neck_arc`) between a quarter of the
    way to the chest and the chest.

    The hull's radius along the trunk is smoothed (the curve has one point per voxel), so that a notch a
    ragged mask cut into the hull is not the neck. Returns the point and its confidence.
    """
    r = gaussian_filter1d(ev.cues.surface.nearest_distance(trunk.curve).astype(float), 0.015 * H, mode="nearest")
    win = (trunk.arc >= 0.25 * trunk.chest_s) & (trunk.arc <= 0.95 * trunk.chest_s)
    if win.any():
        return point_at(trunk.curve, trunk.arc, neck_arc(trunk.arc[win], r[win], H)), 0.9
    return point_at(trunk.curve, trunk.arc, 0.6 * trunk.chest_s), 0.5


def neck_arc(arc: np.ndarray, radius: np.ndarray, H: float) -> float:
    """Where along the trunk (``arc``, voxels) the neck's middle is, from the hull's ``radius`` there.

    A neck's radius is flat over several centimetres, so its single thinnest point wanders from one end
    of that stretch to the other between frames and bodies. The middle is instead the mean place weighted
    by a soft minimum of the radius: ``exp(-(r - min r) / (NECK_SOFTNESS H))``.
    """
    weight = np.exp(-(radius - radius.min()) / (NECK_SOFTNESS * H))
    return float(weight @ arc / weight.sum())


def head_centre(sub: np.ndarray, neck: np.ndarray, top: np.ndarray, H: float) -> tuple[np.ndarray, float]:
    """The head: the centroid of the hull beyond the plane through the neck's middle, across the neck ->
    head-end (``top``) direction, within a head's reach of that axis (so that a hand held to the head or
    the top of a raised shoulder does not count).

    The model's head lies above the skull base, but a plane through the skull base (a little above the
    neck's middle) cuts off the jaw, which hangs below it in front: that centroid sat 17 mm above the true
    one on the clean captures, this one 2 mm. (Both sit ~40 mm behind it, as does the hull's own centroid
    around the true centre: the hull's excess.)
    """
    axis = top - neck
    if np.linalg.norm(axis) > 1e-9:
        axis /= np.linalg.norm(axis)
        end = neck + 0.25 * H * axis  # the cylinder below lies between the neck and here, 0.09 H around
        sub = points_in_box(sub, np.minimum(neck, end) - 0.09 * H - 1.0, np.maximum(neck, end) + 0.09 * H + 1.0)
        rel = sub - neck
        along = rel @ axis
        across = np.linalg.norm(rel - along[:, None] * axis, axis=1)
        m = (along > 0) & (along < 0.25 * H) & (across < 0.09 * H)
    else:
        m = np.zeros(len(sub), bool)
    if m.sum() >= 5:
        return sub[m].mean(axis=0), 0.9
    return top, 0.5


def shoulders(sub: np.ndarray, neck: np.ndarray, pelvis: np.ndarray, right: np.ndarray, H: float, elbows: tuple = (None, None)):
    """Left and right shoulder-joint centres from the hull's cross-section at shoulder height.

    An arm hanging by the body merges with the torso in the hull, so its branch leaves the arm near the
    elbow and says nothing about the shoulder. The section is a thin slab perpendicular to the trunk
    (pelvis -> neck) at the shoulder joints' height; on each side the joint lies a deltoid's thickness
    inside the section's outer edge (capped at the shoulder's half-width, for arms held out sideways), at
    the median depth of the section's outer part on that side, leaving out what lies beyond the chest's
    front or back, and the upper arm of an arm held away from the body (``elbows``: the left and right
    elbows found on the arms' branches, or None; see :func:`_without_upper_arm`). Returns None when the
    slab is empty.
    """
    t = neck - pelvis
    if np.linalg.norm(t) < 1e-9:
        return None
    t = t / np.linalg.norm(t)
    rp = right - (right @ t) * t
    if np.linalg.norm(rp) < 1e-9:
        return None
    rp /= np.linalg.norm(rp)
    fp = np.cross(t, rp)
    centre = neck - SHOULDER_DROP * H * t
    rel = points_in_box(sub, *box_around(centre, [t, rp, fp], [0.025 * H, 0.3 * H, 0.15 * H])) - centre  # the slab below
    h, x, y = rel @ t, rel @ rp, rel @ fp
    slab = (np.abs(h) < 0.025 * H) & (np.abs(y) < 0.15 * H) & (np.abs(x) < 0.3 * H)
    if not slab.any():
        return None
    edge_all = float(np.percentile(np.abs(x[slab]), 98))
    inner = slab & (np.abs(x) < 0.5 * min(edge_all, SHOULDER_HALF_WIDTH * H))
    torso_depth = float(np.median(y[inner])) if inner.any() else 0.0
    out = []
    for sign, elbow in zip((-1.0, 1.0), elbows):  # the person's left is -right
        side = slab & (sign * x > 0)
        if side.sum() < 5:
            return None
        edge = min(float(np.percentile(sign * x[side], 98)), SHOULDER_HALF_WIDTH * H)  # the lateral place, whatever is left out
        shoulder = _shoulder(centre, x, y, side, sign, edge, torso_depth, H, rp, fp)
        if elbow is not None and np.linalg.norm((elbow - centre) - ((elbow - centre) @ t) * t) > ARM_AWAY * H:
            elbow = np.asarray(elbow, float)
            for _ in range(UPPER_ARM_PASSES):
                kept = side & _without_upper_arm(rel + centre, shoulder, elbow, H)
                if kept.sum() < 5:
                    break
                shoulder = _shoulder(centre, x, y, kept, sign, edge, torso_depth, H, rp, fp)
        out.append(shoulder)
    return out


def _without_upper_arm(points: np.ndarray, shoulder: np.ndarray, elbow: np.ndarray, H: float) -> np.ndarray:
    """(N,) True for the ``points`` farther than an upper arm's radius (:data:`UPPER_ARM_RADIUS` H) from the
    upper arm's outer part: the segment from :data:`UPPER_ARM_FROM` of the way from ``shoulder`` to
    ``elbow`` on. An arm held forward or raised crosses the shoulder's section: its points, in front of
    the joint, pulled the joint's depth forward (40-45 mm on a wave, arms raised before the body). The
    part next to the joint stays: that is the shoulder itself."""
    return away_from_bone(points, shoulder, elbow, UPPER_ARM_FROM, UPPER_ARM_RADIUS * H)


def away_from_bone(points: np.ndarray, root: np.ndarray, joint: np.ndarray, start: float, radius: float) -> np.ndarray:
    """(N,) True for the ``points`` farther than ``radius`` from the bone ``root`` -> ``joint`` beyond
    ``start`` (a share of the way from the root); all True for a bone of no length."""
    bone = joint - root
    length2 = float(bone @ bone)
    if length2 < 1e-12:
        return np.ones(len(points), bool)
    rel = points - root
    u = np.clip((rel @ bone) / length2, start, 1.0)
    return np.linalg.norm(rel - u[:, None] * bone, axis=1) > radius


def _shoulder(centre, x, y, side, sign: float, edge: float, torso_depth: float, H: float, rp, fp) -> np.ndarray:
    """One shoulder of the section around ``centre``: inset from the section's outer ``edge`` on that side,
    at the depth of the outer part of the points ``side``."""
    lateral = max(edge - SHOULDER_INSET * H, 0.0)
    # the section's depth on that side, from its outer half but not from what lies beyond the chest's
    # front or back (an arm held forward at shoulder height, waving, is no shoulder)
    near = side & (sign * x > 0.5 * edge) & (np.abs(y - torso_depth) < SHOULDER_HALF_DEPTH * H)
    if not near.any():
        near = side & (sign * x > 0.5 * edge)
    depth = float(np.median(y[near])) if near.any() else 0.0
    return centre + sign * lateral * rp + depth * fp


def centre_front_to_back(
    sub: np.ndarray, mid: np.ndarray, trunk_dir: np.ndarray, lateral: np.ndarray, H: float, thighs: list[tuple[np.ndarray, np.ndarray]] = ()
) -> np.ndarray:
    """The hips' midpoint moved, front to back, to the centre of the hull's cross-section there.

    The thigh branches it comes from lean into the thighs (a walker's swing leg, a kicker's raised one):
    on the clean shared captures the midpoint lay 40-55 mm in front of the true one, while the hull's
    own cross-section centre at that height lies 5-30 mm in front of it. ``thighs``: (hip, knee) of each
    thigh found, whose outer part (:data:`THIGH_FROM`, :data:`THIGH_RADIUS`) is left out of the section,
    as a flexed thigh lies in it in front of the joint. Left-right and up-down stay.
    """
    half_width = float(np.linalg.norm(lateral))
    forward = np.cross(trunk_dir, lateral)
    if half_width < 1e-9 or np.linalg.norm(forward) < 1e-9:
        return mid
    forward /= np.linalg.norm(forward)
    if abs(trunk_dir @ lateral) < 1e-6 * half_width and abs(trunk_dir @ trunk_dir - 1) < 1e-6:  # an orthonormal frame: the slab below lies in its box
        sub = points_in_box(sub, *box_around(mid, [trunk_dir, lateral / half_width, forward], [PELVIS_SLAB * H, half_width, PELVIS_HALF_DEPTH * H]))
    for hip, knee in thighs:
        sub = sub[away_from_bone(sub, hip, knee, THIGH_FROM, THIGH_RADIUS * H)]
    rel = sub - mid
    depth = rel @ forward
    near = (np.abs(rel @ trunk_dir) < PELVIS_SLAB * H) & (np.abs(rel @ lateral) < half_width**2) & (np.abs(depth) < PELVIS_HALF_DEPTH * H)
    if near.sum() < 10:
        return mid
    return mid + float(depth[near].mean()) * forward


def section_long_axis(sub: np.ndarray, centre: np.ndarray, axis: np.ndarray, half_thickness: float, radius: float, elongation: float) -> np.ndarray | None:
    """The long axis (unit, across ``axis``) of the hull's cross-section through ``centre``: the points of
    ``sub`` within ``half_thickness`` of the plane across the unit ``axis`` and within ``radius`` of
    ``centre`` in it. None when the section is nearly round (its long axis less than ``elongation`` times
    its short one) or nearly empty: it says nothing about which way the body is turned."""
    rel = points_in_box(sub, centre - radius - 1.0, centre + radius + 1.0) - centre
    height = rel @ axis
    flat = rel - height[:, None] * axis
    flat = flat[(np.abs(height) < half_thickness) & (np.linalg.norm(flat, axis=1) < radius)]
    if len(flat) < 20:
        return None
    flat -= flat.mean(axis=0)
    spread, axes = np.linalg.eigh(flat.T @ flat / len(flat))
    if spread[2] < elongation**2 * spread[1]:
        return None
    long_axis = axes[:, 2] - (axes[:, 2] @ axis) * axis
    return long_axis / np.linalg.norm(long_axis)


def lateral_from_section(sub: np.ndarray, centre: np.ndarray, trunk_dir: np.ndarray, right: np.ndarray, half_thickness: float, radius: float) -> np.ndarray:
    """The person's right (unit, across the unit ``trunk_dir``) at ``centre``: the long axis of the hull's
    section there (:func:`section_long_axis`, which says nothing when it is nearly round), turned to agree
    with ``right`` (the legs' facing); else ``right`` itself projected across the trunk (zero when it runs
    along the trunk)."""
    across = right - (right @ trunk_dir) * trunk_dir
    if np.linalg.norm(across) < 1e-9:
        return across
    across /= np.linalg.norm(across)
    long_axis = section_long_axis(sub, centre, trunk_dir, half_thickness, radius, SECTION_ELONGATION)
    if long_axis is None:
        return across
    return long_axis if long_axis @ across >= 0 else -long_axis


def pelvis_lateral(sub: np.ndarray, mid: np.ndarray, trunk_dir: np.ndarray, right: np.ndarray, H: float) -> np.ndarray:
    """The person's right across the pelvis (see :func:`lateral_from_section`): the long axis of the hull's
    cross-section at the hips, whose sign the legs' facing ``right`` gives.

    The pelvis is wider than deep (bi-trochanteric breadth ~0.19 H, depth ~0.13 H), so its section says
    which way the hips are turned, where the legs' facing does not: in a fighting stance or a kick the
    knees and feet point 30-40 degrees off the hips. The section is a slab :data:`PELVIS_SECTION` H thick
    either side of ``mid``, within :data:`PELVIS_SECTION_RADIUS` H of it (the hips' half-breadth and a
    margin, leaving out most of a hand held by the hip); a nearly round one (a thigh raised into the
    slab) says nothing.
    """
    return lateral_from_section(sub, mid, trunk_dir, right, PELVIS_SECTION * H, PELVIS_SECTION_RADIUS * H)


def shoulder_lateral(sub: np.ndarray, neck: np.ndarray, pelvis: np.ndarray, right: np.ndarray, H: float) -> np.ndarray:
    """The person's right across the shoulders (see :func:`lateral_from_section`): the long axis of the
    hull's cross-section through the shoulder girdle, whose sign the legs' facing ``right`` gives; zero
    when the neck and pelvis coincide.

    The shoulder girdle is the trunk's widest and flattest part (biacromial breadth ~0.26 H, chest depth
    ~0.13 H), and the shoulders turn against the hips (a fighting stance, a throw, a dance's twist: up to
    60 degrees off the legs' facing on the shared kick). The section is a slab at the acromions' height,
    :data:`SHOULDER_SECTION_DROP` H below the neck's middle, within :data:`SHOULDER_SECTION_RADIUS` H of
    the trunk's axis: inside the girdle, so arms hanging by it or held before the chest stay out.
    """
    trunk_dir = neck - pelvis
    if np.linalg.norm(trunk_dir) < 1e-9:
        return np.zeros(3)
    trunk_dir = trunk_dir / np.linalg.norm(trunk_dir)
    centre = neck - SHOULDER_SECTION_DROP * H * trunk_dir
    return lateral_from_section(sub, centre, trunk_dir, right, SHOULDER_SECTION * H, SHOULDER_SECTION_RADIUS * H)


def rigid_pelvis(est: Estimate, sub: np.ndarray, right: np.ndarray, H: float) -> None:
    """Hips from a rigid trunk and pelvis, in place.

    The thigh-axis extrapolations are noisy (a thigh branch bends into the torso's medial axis, and the
    stature scales their length), the trunk is rigid: the hips' midpoint moves by half the difference
    between it and the point a trunk's length below the shoulders' midpoint. The pelvis is rigid too: the
    hips lie a fixed distance apart across the trunk, to the person's left and right. Where a thigh lies
    folded onto its shank (a deep squat) its branch says little about the hip, and the two extrapolations
    can even cross the midline.
    """
    if not est.found("left_hip", "right_hip", "left_shoulder", "right_shoulder"):
        return
    lh, rh = est["left_hip"], est["right_hip"]
    thighs = [(est[f"{side}_hip"], est[f"{side}_knee"]) for side in ("left", "right") if est.found(f"{side}_knee")]
    hips_mid, shoulders_mid = (lh + rh) / 2, (est["left_shoulder"] + est["right_shoulder"]) / 2
    axis = shoulders_mid - hips_mid
    if np.linalg.norm(axis) <= 1e-9:
        return
    shift = 0.5 * (shoulders_mid - TRUNK * H * axis / np.linalg.norm(axis) - hips_mid)
    mid = (lh + rh) / 2 + shift
    trunk_dir = axis / np.linalg.norm(axis)
    lateral = -pelvis_lateral(sub, mid, trunk_dir, right, H)
    if np.linalg.norm(lateral) > 1e-9:
        lateral *= HIP_HALF_SEPARATION * H / np.linalg.norm(lateral)
        mid = centre_front_to_back(sub, mid, trunk_dir, lateral, H, thighs)
        est.pos[INDEX["left_hip"]], est.pos[INDEX["right_hip"]] = mid + lateral, mid - lateral
    else:
        est.pos[INDEX["left_hip"]] += shift
        est.pos[INDEX["right_hip"]] += shift


def midpoints(est: Estimate, trunk: Trunk) -> None:
    """Chest and pelvis: the midpoints of the shoulders and of the hips, else the trunk's (confidence 0.4)."""
    for mid, (a, b), fallback in (("chest", ("left_shoulder", "right_shoulder"), trunk.chest), ("pelvis", ("left_hip", "right_hip"), trunk.pelvis)):
        if est.found(a) and est.found(b):
            est.set(mid, (est[a] + est[b]) / 2, min(est.confidence(a), est.confidence(b)))
        else:
            est.set(mid, fallback, 0.4)
