"""Rule 5, feet and hands: the two ends farthest from the head that part latest, then the arms' ends.

The method takes the two end points farthest from the head. With a leg raised or an arm held out a hand
can be farther than a foot, so among the farthest extremities we take the pair whose paths from the head
part latest (at the pelvis, not the chest), each going on for at least a leg's length's share after
parting (so two fingers of one hand are not a pair), and that stands lowest. Parting later than the
crotch earns nothing more: in a deep squat a knee's tip is an end point, and the foot below it parts
from it at the knee, later than the two feet part at the pelvis. Standing lowest counts most from an
ankle's height up: on four cameras the hull grows phantom legs, whose ends hang above the floor
(:func:`floor_penalty`).
"""

from __future__ import annotations

import math

import numpy as np

from hullpose.body.evidence import Evidence
from hullpose.body.proportions import ANKLE_HEIGHT, ANKLE_RADIUS, SHANK

#: The crown-to-crotch depth (crotch height 0.48 H), in rough-stature units; any value from 0.4 to 0.55
#: gives the same keypoints on every shared capture.
CROTCH_DEPTH = 0.52
#: Feet stand on the floor, hands rarely reach it: each voxel of an end's height above the hull's lowest
#: point costs this much, against 1.5 per voxel of later parting (:func:`pair_score`)...
FLOOR_SLOPE = 0.5
#: ...and above an ankle's height (:data:`~hullpose.body.proportions.ANKLE_HEIGHT`) this much more...
FLOOR_WEIGHT = 4.0
#: ...fading on this scale (rough-stature units; about knee height): how high a kicked foot or a raised
#: hand is says little about which of them is a foot.
FLOOR_REACH = 0.25


def pair_score(ev: Evidence, head, a, b, lift: dict, stature0: float) -> tuple[float, object]:
    """How foot-like the pair of end nodes (a, b) is (higher is better), and the node where they part."""
    tree = ev.tree
    pa, pb = tree.nodes_on(head, a), tree.nodes_on(head, b)
    split = [x for x, y in zip(pa, pb) if x == y][-1]
    d_split = tree.dist(head, split)
    legs_long = min(tree.dist(split, a), tree.dist(split, b)) > 0.25 * stature0
    # the paths' lengths from the head, with the part down to the parting counted at most to the crotch
    depth = min(d_split, CROTCH_DEPTH * stature0)
    score = 1.5 * depth + 0.25 * (tree.dist(split, a) + tree.dist(split, b)) + (0 if legs_long else -10 * stature0)
    return score - floor_penalty(lift[a], stature0) - floor_penalty(lift[b], stature0), split


def floor_penalty(lift: float, stature0: float) -> float:
    """What an end ``lift`` voxels above the hull's lowest point loses as a foot (voxels of
    :func:`pair_score`): :data:`FLOOR_SLOPE` a voxel, and above an ankle's height :data:`FLOOR_WEIGHT`
    a voxel more, fading on the scale of :data:`FLOOR_REACH` x ``stature0``.

    Feet stand on the floor and hands rarely reach it, so the pair nearest the floor wins where the
    geodesic cues are close (hands by the knees in a deep squat). Within an ankle's height every end
    stands on it (a foot's toe and heel, a noisy mask's spurs), and the geodesic cues choose. On four
    cameras the height decides: where the legs' silhouettes cross, the hull grows phantom legs (a real
    leg's place seen by one pair of cameras, the other's by the other pair), whose paths part from a
    real leg's halfway down the thigh, later than the two real legs part at the pelvis, and whose ends
    hang 0.1-0.2 H above the floor (the cameras look down on the feet). At a fixed 0.5 per voxel the
    phantom and one real foot were taken for the feet in over half of a 4-camera walk's frames (per
    frame 140 mm MPJPE, now 34).
    """
    lift = max(lift, 0.0)
    reach = FLOOR_REACH * stature0
    above = max(lift - ANKLE_HEIGHT * stature0, 0.0)
    return FLOOR_SLOPE * lift + (FLOOR_WEIGHT * reach * -math.expm1(-above / reach) if reach > 0 else 0.0)


def limb_radius(ev: Evidence, head, n, stature0: float) -> float:
    """The upper quartile of the hull radius (voxels) over the last shank's length (``SHANK * stature0``) of
    the path from the head to end node n: the shank and the foot if n is a foot (a quartile, not the
    largest: a prop's seat or a knee resting on it may take up part of that length)."""
    vox = ev.tree.path(head, n)
    _, arc = ev.curve(vox)
    return float(np.percentile(ev.cues.radius[np.asarray(vox)[arc[-1] - arc <= SHANK * stature0]], 75))


#: A foot's :func:`limb_radius` is at least this share of an ankle's radius (``ANKLE_RADIUS * stature0``).
#: Measured on every 2nd frame of the shared captures: real feet 0.61 at least (1st percentile 0.64, median
#: 0.76), 4 cm stool legs 0.32 (grid 128 and 256).
THIN_LIMB = 0.45


def thick_enough(ev: Evidence, head, n, stature0: float) -> bool:
    """Whether end node n's last shank's length is as thick as a leg. The hull holds the body, so a foot's
    hull is about an ankle thick (:data:`ANKLE_RADIUS`), less what the digitising and the skeleton's running
    off-centre take (the rough stature is also rough): :data:`THIN_LIMB`. A prop's leg reaching the floor (a
    stool's, a chair's, a tripod's) is thinner. On a grid where that bound is under a voxel (grid height 64:
    radii of 0 or 1 voxel) the radius cannot tell them: every end is thick enough."""
    least = THIN_LIMB * ANKLE_RADIUS * stature0
    return least < 1.0 or limb_radius(ev, head, n, stature0) >= least


def find_feet(ev: Evidence, head, ends: list, stature0: float) -> tuple[list, object]:
    """Rule 5: the two feet's end nodes (of the extremities ``ends``, else of all ends) and the pelvis node
    where their paths from the head part. Ends thinner than an ankle (:func:`thick_enough`: a prop's legs)
    are left out while two others remain."""
    others = [n for n in ev.ends if n != head]
    pool = [n for n in ends if n != head]
    pool = pool if len(pool) >= 2 else others
    thick = [n for n in pool if thick_enough(ev, head, n, stature0)]
    pool = sorted(thick if len(thick) >= 2 else pool, key=lambda n: ev.tree.dist(head, n), reverse=True)[:8]
    lift = {n: float(ev.end_point(n) @ ev.up) - ev.cues.floor for n in pool}
    best, best_score = None, -np.inf
    for i, a in enumerate(pool):
        for b in pool[i + 1 :]:
            score, split = pair_score(ev, head, a, b, lift, stature0)
            if score > best_score:
                best, best_score = (a, b, split), score
    return [best[0], best[1]], best[2]


def is_arm_like(ev: Evidence, n, head, pelvis, trunk_nodes: set, stature0: float) -> bool:
    """Whether end node n's branch leaves the trunk above the pelvis (not a toe or a skirt's edge hanging
    off the pelvis) and runs on for at least a forearm and hand from there (not a bump on the torso)."""
    tree = ev.tree
    attach = [m for m in tree.nodes_on(head, n) if m in trunk_nodes][-1]
    above = tree.dist(head, attach) < tree.dist(head, pelvis) - 0.1 * stature0
    return above and tree.dist(attach, n) > 0.15 * stature0


def find_hands(ev: Evidence, head, feet: list, pelvis, stature0: float) -> list:
    """Up to two hands' end nodes: arm-like ends first, farthest from the pelvis first; the others only
    when no arm is left. A second hand hangs off the trunk on its own branch, not a finger of the first."""
    tree = ev.tree
    rest = [n for n in ev.ends if n != head and n not in feet]
    trunk_nodes = set(tree.nodes_on(head, pelvis))
    hands: list = []
    order = sorted(rest, key=lambda n: (is_arm_like(ev, n, head, pelvis, trunk_nodes, stature0), tree.dist(pelvis, n)), reverse=True)
    for n in order:
        if not hands or set(tree.nodes_on(hands[0], n)) & trunk_nodes:
            hands.append(n)
        if len(hands) == 2:
            break
    return hands
