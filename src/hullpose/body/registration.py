"""Model registration: the cleaned skeleton graph to the 18-keypoint human model.

Rules 4-6 of the reference method (section 3.2), after rules 1-3 (:mod:`hullpose.skeleton.simplify`),
one step per body part:

4. the head is the end point whose surrounding hull fits a sphere best (:mod:`~hullpose.body.head`);
5. the feet are the two end points farthest from the head along the graph, the hands are ends branching
   off the trunk above them (:mod:`~hullpose.body.extremities`);
6. intermediate joints (elbows, knees, ankles) at curvature extrema of the resampled branches
   (:mod:`~hullpose.body.limbs`).

Beyond the method, so that every keypoint comes out in every frame where the body is visible: joints of
straight limbs by body proportions; hands, feet and head as centroids of the hull around their branch;
the neck at the trunk's thinnest; shoulders from the hull's cross-section, hips from a rigid trunk and
pelvis (:mod:`~hullpose.body.trunk`); left and right the person's own (:mod:`~hullpose.body.sides`);
a confidence in [0, 1] per keypoint that says how it was found.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hullpose.body.cues import HullCues, PartCentroids
from hullpose.body.curves import resample
from hullpose.body.evidence import Estimate, Evidence, RegistrationParams
from hullpose.body.extremities import find_feet, find_hands
from hullpose.body.head import HEAD_MARGIN, extremities, find_head, rough_stature
from hullpose.body.limbs import arm_joints, folded_knee, leg_joints
from hullpose.body.proportions import ANKLE_HEIGHT, FOOT_LENGTH, OWNER_REACH, SHANK, THIGH, UPPER_ARM
from hullpose.body.sides import ARM_JOINTS, LEG_JOINTS, assign_sides, facing, left_then_right
from hullpose.body.trunk import Trunk, find_neck, head_centre, midpoints, rigid_pelvis, shoulder_lateral, shoulders, trace_trunk
from hullpose.hull.volume import Volume
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.skeleton.graph import SkeletonGraph, build_graph
from hullpose.skeleton.simplify import LoopCuts, simplify
from hullpose.skeleton.thinning import Thinned
from hullpose.skeleton.tree import SkeletonTree

__all__ = ["Registration", "RegistrationParams", "register"]


@dataclass
class Registration:
    """The registered model of one frame."""

    keypoints: np.ndarray  # (18, 4) world x, y, z, confidence
    reason: str = ""
    notes: list[str] = field(default_factory=list)
    graph: SkeletonGraph | None = None
    ends: dict[str, object] = field(default_factory=dict)
    stature: float = float("nan")  # estimated standing height, world units


def _no_keypoints() -> np.ndarray:
    kp = np.full((len(KEYPOINT_NAMES), 4), np.nan)
    kp[:, 3] = 0.0
    return kp


def register(
    skeleton: Volume,
    hull: Volume,
    *,
    up: np.ndarray = np.array([0.0, 0.0, 1.0]),
    params: RegistrationParams = RegistrationParams(),
    listed: Thinned | None = None,
) -> Registration:
    """The 18 keypoints of one frame from its skeleton and hull (same grid).

    ``listed``: the voxel lists the thinning of this hull made (:func:`hullpose.skeleton.thinning.thin_listed`),
    which save scanning the grids again for the hull's surface, its subsampled voxels and the skeleton's.

    Returns a :class:`Registration` whose keypoints have confidence 0 (and NaN coordinates) where no
    sound estimate exists; ``reason`` says why.

    When rule 3 had to take a long branch out of a loop (a limb resting on the body), the graph is
    cleaned again with that branch kept from its end nearer the head found the first time.
    """
    scale = hull.shape[int(np.argmax(hull.shape))] / params.reference_grid
    up = np.asarray(up, float) / np.linalg.norm(up)
    sg = build_graph(skeleton.occupancy, None if listed is None else listed.voxels)
    if len(sg.points) == 0:
        return Registration(_no_keypoints(), "the skeleton is empty")
    cues = HullCues.of(hull.occupancy, sg.points, up, None if listed is None else (listed.surface, listed.even))
    fresh = SkeletonGraph(sg.points, sg.neighbours, sg.graph.copy())  # rules 1-3 change the graph in place
    cuts = LoopCuts(params.loop_limb_voxels * scale)
    reg = _register_pass(fresh, hull, up, params, scale, cues, cuts)
    if cuts.long_cuts and reg.ends.get("head") is not None:
        anchor = reg.graph.graph.nodes[reg.ends["head"]]["pos"]
        reg = _register_pass(sg, hull, up, params, scale, cues, LoopCuts(cuts.long_length, anchor))
        reg.notes.append(f"{cuts.long_cuts} long loop branch(es) kept from their end nearer the head")
    return reg


def _register_pass(sg: SkeletonGraph, hull: Volume, up: np.ndarray, params: RegistrationParams, scale: float, cues: HullCues, cuts: LoopCuts) -> Registration:
    """One registration pass (see :func:`register`) on a freshly built skeleton graph, which it cleans in place.

    A first pass that had to take a long branch out of a loop stops once it has the head, which anchors
    the second pass.
    """
    counts = simplify(sg, prune_length=params.prune_voxels * scale, merge_length=params.merge_voxels * scale, radius=cues.radius, cuts=cuts)
    notes = [f"graph: {counts['pruned']} short branches pruned, {counts['merged']} junctions merged, {counts['loops']} loops broken"]
    ev = Evidence(sg, SkeletonTree(sg), cues, up, params, scale)
    if len(ev.ends) < 2:
        return Registration(_no_keypoints(), f"the cleaned skeleton has {len(ev.ends)} end point(s); need head, hands and feet", notes, sg)
    stature0 = rough_stature(ev)
    candidates = extremities(ev, stature0)
    head, margin = find_head(ev, candidates, stature0)
    if cuts.anchor is None and cuts.long_cuts:
        return Registration(_no_keypoints(), "first pass", notes, sg, {"head": head})
    if len(ev.ends) < 3:
        return Registration(_no_keypoints(), "only one end point besides the head: the legs cannot be told apart", notes, sg)
    feet, pelvis = find_feet(ev, head, candidates, stature0)
    hands = find_hands(ev, head, feet, pelvis, stature0)
    if extra := len(ev.ends) - 3 - len(hands):
        notes.append(f"{extra} extra end point(s) ignored")
    ev.tree.keep_only([head, *feet, *hands])
    ev.stature = estimate_stature(ev, head, feet)
    est = Estimate()
    notes += _label(ev, est, head, feet, hands, pelvis)
    if margin < HEAD_MARGIN:
        _doubt_the_trunk_top(est)
        notes.append(f"head ambiguous: another end scores within {margin:.2f} of it")
    kp = _no_keypoints()
    ok = est.conf > 0
    kp[ok, :3] = hull.to_world(est.pos[ok])
    kp[ok, 3] = est.conf[ok]
    missing = [KEYPOINT_NAMES[i] for i in np.flatnonzero(~ok)]
    reason = f"not found: {', '.join(missing)}" if missing else ""
    ends = {"head": head, "feet": feet, "hands": hands, "pelvis": pelvis}
    return Registration(kp, reason, notes, sg, ends, ev.stature * hull.voxel_size)


def estimate_stature(ev: Evidence, head, feet: list) -> float:
    """The standing height (voxels) from the head-to-foot paths, measured on the smoothed curves.

    A raw 26-connected voxel path is longer than the curve it digitises. The path runs from the head end
    (plus the hull's radius there: the end may sit inside the head or, when anchored, at its top) to the
    foot end near the toes: the stature less the ankle's height, plus most of the foot's length.
    """
    head_depth = float(ev.cues.radius[ev.sg.graph.nodes[head]["voxels"][0]])
    path_len = [resample(ev.curve(ev.tree.path(head, f))[0], 1.0, ev.smooth)[1][-1] for f in feet]
    return (float(np.mean(path_len)) + head_depth) / (1 - ANKLE_HEIGHT + 0.7 * FOOT_LENGTH)


def _label(ev: Evidence, est: Estimate, head, feet: list, hands: list, pelvis) -> list[str]:
    """Every keypoint from the labelled tree, into ``est``; returns notes."""
    H, sub = ev.stature, ev.cues.sub
    trunk = trace_trunk(ev, head, pelvis, hands)
    est.set("neck", *find_neck(ev, trunk, H))
    est.set("head", *head_centre(sub, est["neck"], trunk.curve[0], H))
    centroid = PartCentroids(ev.sg, ev.cues, OWNER_REACH * H, H).beyond
    legs = [leg_joints(vox, *ev.curve(vox), centroid, ev.smooth, H, ev.params) for vox in (ev.tree.path(pelvis, f) for f in feet)]
    arms = [arm_joints(vox, *ev.curve(vox), centroid, ev.smooth, H, ev.params) for vox in (ev.tree.path(a, h) for h, a in zip(hands, trunk.attach))]
    forward, facing_conf, note = facing(legs, ev.up, H)
    right = np.cross(forward, ev.up)
    limb_conf = min(facing_conf, 1.0)
    assign_sides(est, left_then_right(legs, trunk.pelvis, right, THIGH * H), LEG_JOINTS, limb_conf)
    assign_sides(est, left_then_right(arms, trunk.chest, right, UPPER_ARM * H), ARM_JOINTS, limb_conf)
    _place_shoulders(est, sub, trunk, right, H, limb_conf)
    rigid_pelvis(est, sub, right, H)
    _fold_knees(est, H)
    midpoints(est, trunk)
    return [note] if note else []


#: The keypoints traced from the head down the trunk, whose confidence an ambiguous head scales by
#: :data:`AMBIGUOUS_HEAD`: where the head was a hand, the neck, chest and shoulders were found on that
#: hand's arm. The tracker then follows the frames around it that are sure of their head.
TRUNK_TOP = ("head", "neck", "chest", "left_shoulder", "right_shoulder")
AMBIGUOUS_HEAD = 1 / 3


def _doubt_the_trunk_top(est: Estimate) -> None:
    """Scale the confidence of :data:`TRUNK_TOP`'s keypoints by :data:`AMBIGUOUS_HEAD`."""
    for name in TRUNK_TOP:
        est.set(name, est[name], est.confidence(name) * AMBIGUOUS_HEAD)


def _place_shoulders(est: Estimate, sub: np.ndarray, trunk: Trunk, right: np.ndarray, H: float, confidence: float) -> None:
    """Shoulders from the torso's cross-section (see :func:`~hullpose.body.trunk.shoulders`), when it has one,
    across the shoulder girdle's own direction (:func:`~hullpose.body.trunk.shoulder_lateral`), without
    the upper arms of the elbows found."""
    across = shoulder_lateral(sub, est["neck"], trunk.pelvis, right, H)
    elbows = tuple(est[f"{side}_elbow"] if est.found(f"{side}_elbow") else None for side in ("left", "right"))
    found = shoulders(sub, est["neck"], trunk.pelvis, across, H, elbows)
    if found is not None:
        for side, p in zip(("left", "right"), found):
            est.set(f"{side}_shoulder", p, 0.7 * confidence)


def _fold_knees(est: Estimate, H: float) -> None:
    """Knees of legs folded beyond a right angle, from the bone lengths (see :func:`~hullpose.body.limbs.folded_knee`)."""
    for side in ("left", "right"):
        hip, knee, ankle = f"{side}_hip", f"{side}_knee", f"{side}_ankle"
        if est.found(hip, knee, ankle):
            placed = folded_knee(est[hip], est[knee], est[ankle], THIGH * H, SHANK * H)
            if placed is not None:
                est.set(knee, placed, min(est.confidence(knee), 0.6))
