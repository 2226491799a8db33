"""Limbs fitted to the hull: each elbow and knee placed where its two bones lie along the medial axis.

Given a limb's root and end (shoulder and hand, hip and ankle) from the track and its two bone lengths, the
middle joint lies on a circle around the root-end line. Of 48 points on that circle, the one is taken whose
two bones run closest to the frame's medial points (the thinned skeleton's voxels; mean distance of 16
points along the bones, each clipped so one far point does not decide), with a pull towards where the
track had it. An elbow the per-frame method put inside the torso, or off the arm where a hand rests on a
knee, comes back onto the arm; a limb whose best bones still lie off the medial axis is left as it was.

Where the track does not trust a limb's end (its evidence contradicted the track: in a deep squat a hand
resting by the knee is taken for a foot, and the arm's keypoints for a stretch of frames come from another
limb), the end itself is searched for first (:func:`search_limb_ends`): among the medial points near
where it is expected, the one whose limb, bones held to their lengths, lies closest to the medial axis
without running along another limb or the trunk; swept forward and backward through the sequence, so
that a limb is followed on the hull from the frames where it was seen.

Axis legend: F frames, K = 18 keypoints, N points on the circle.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from hullpose.body.curves import cross
from hullpose.body.kinematics import JOINT_INDEX
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES

#: (root, middle, end) of each limb.
LIMBS: tuple[tuple[int, int, int], ...] = tuple(
    (INDEX[f"{side}_{a}"], INDEX[f"{side}_{b}"], INDEX[f"{side}_{c}"])
    for side in ("left", "right")
    for a, b, c in (("shoulder", "elbow", "hand"), ("hip", "knee", "ankle"))
)
_CIRCLE = 48
#: Neck, chest and pelvis: the trunk's axis, which no limb runs along.
_TRUNK_AXIS = [INDEX["neck"], INDEX["chest"], INDEX["pelvis"]]
#: Points on each candidate's circle in :func:`search_limb_ends`: :data:`_CANDIDATES` candidates are scored
#: on a coarse circle, the :data:`_REFINED` best of them on the fine one (the middle joint is fitted
#: finely after).
_SEARCH_CIRCLE = 36
_CANDIDATES = 32
_COARSE_CIRCLE = 8
_COARSE_ALONG = np.linspace(0.0, 1.0, 6)[1:-1, None, None]
_REFINED = 4
#: ...together with the candidates within this share of the stature of them (the medial points lie ~2 cm apart).
_NEIGHBOURS = 0.02
#: Two limbs' axes lie at least this far apart on average (share of the stature): two limbs' thickness.
_APART = 0.05
#: Distances from the medial axis are clipped at this share of the stature.
_CLIP = 0.035
_ALONG = np.linspace(0.0, 1.0, 8)[:, None, None]
#: What :func:`_search_end` returns when the track's own limb already lies on the medial axis.
ON_AXIS = "on axis"
#: A hand or an ankle moves at most this fast, statures per second (10 m/s for a 1.7 m person: a punch's,
#: a kick's). A trusted end farther than that from the frame before's is searched for too.
END_SPEED = 6.0


def middle_joint_circles(root: np.ndarray, ends: np.ndarray, upper: float, lower: float, n: int = _CIRCLE) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``ends`` (C, 3): the (n, 3) places a middle joint can take between ``root`` and it with
    bones ``upper`` and ``lower`` long, and (C,) whether the two can meet at all (not, where the limb would
    have to stretch or fold through). Returns ((C', n, 3) circles of the ends that can, (C,) that mask)."""
    d = np.asarray(ends, float).reshape(-1, 3) - root
    dist = np.linalg.norm(d, axis=1)
    ok = (dist > abs(upper - lower)) & (dist < upper + lower) & (dist > 1e-9)
    axis = d[ok] / dist[ok, None]
    centre = (upper**2 - lower**2 + dist[ok] ** 2) / (2 * dist[ok])  # the circle's centre, from the root along the axis
    radius = np.sqrt(np.maximum(upper**2 - centre**2, 0.0))
    helper = np.where(np.abs(axis[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    p = cross(axis, helper)
    p /= np.linalg.norm(p, axis=1, keepdims=True)
    q = cross(axis, p)
    angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)[None, :, None]
    circles = (root + centre[:, None] * axis)[:, None] + radius[:, None, None] * (np.cos(angle) * p[:, None] + np.sin(angle) * q[:, None])
    return circles, ok


def middle_joint_circle(root: np.ndarray, end: np.ndarray, upper: float, lower: float, n: int = _CIRCLE) -> np.ndarray | None:
    """(n, 3) the places a middle joint can take between ``root`` and ``end`` (:func:`middle_joint_circles`),
    or None when the two bones cannot meet."""
    circles, ok = middle_joint_circles(root, np.asarray(end)[None], upper, lower, n)
    return circles[0] if ok[0] else None


def limb_samples(root: np.ndarray, middle: np.ndarray, end: np.ndarray, along: np.ndarray = _ALONG) -> np.ndarray:
    """Points at fractions ``along`` of the bones root -> middle and middle -> end, stacked on the first axis
    (``along`` shaped to broadcast against the middles: (S, 1, 1) for (N, 3) middles)."""
    return np.concatenate([root + along * (middle - root), middle + along * (end - middle)])


def _best_on_circle(tree: cKDTree, root, middle, end, circle: np.ndarray, clip: float, pull: float) -> tuple[np.ndarray, float]:
    """The circle point whose bones lie closest to the medial axis (pulled towards ``middle``), and their
    mean clipped distance from it."""
    samples = limb_samples(root, circle, end)  # (16, N, 3)
    dist, _ = tree.query(samples.reshape(-1, 3))
    off = np.minimum(dist.reshape(samples.shape[:2]), clip).mean(axis=0)
    best = int(np.argmin(off + pull * np.sum((circle - middle) ** 2, axis=1)))
    return circle[best], float(off[best])


def _limb_offsets(
    tree: cKDTree, root: np.ndarray, ends: np.ndarray, upper: float, lower: float, clip: float, n: int, along: np.ndarray = _ALONG
) -> tuple[np.ndarray, np.ndarray]:
    """For each of ``ends`` (C, 3): the mean clipped distance from the medial axis of the best of ``n``
    limbs from ``root`` to it (bones ``upper`` and ``lower`` long, sampled at fractions ``along``; inf
    where they cannot reach), and that limb's middle joint (C, 3)."""
    off, middle = np.full(len(ends), np.inf), np.full(ends.shape, np.nan)
    circles, ok = middle_joint_circles(root, ends, upper, lower, n)  # (C', n, 3)
    if not ok.any():
        return off, middle
    samples = limb_samples(root, circles, ends[ok][:, None], along[:, :, :, None])  # (2S, C', n, 3)
    dist_axis, _ = tree.query(samples.reshape(-1, 3), distance_upper_bound=clip)  # inf beyond: clipped
    cost = np.minimum(dist_axis.reshape(samples.shape[:3]), clip).mean(axis=0)  # (C, n)
    best = np.argmin(cost, axis=1)
    off[ok] = cost[np.arange(len(best)), best]
    middle[ok] = circles[np.arange(len(best)), best]
    return off, middle


def search_limb_ends(
    poses: np.ndarray,
    trusted: np.ndarray,
    medial: list[np.ndarray | None],
    lengths: np.ndarray,
    stature: float,
    *,
    tolerance: float = 0.015,
    directions: tuple[int, ...] = (1, -1),
    rate: float | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hands and ankles the track does not trust (``trusted`` (F, K) False) searched for on the medial axis.

    Candidates are the frame's medial points near where the end is expected: beside the end of the
    frame before (forward sweep) or after (backward sweep) when that one was trusted, found, or its
    tracked limb already lay on the medial axis, else the track's own end (which, where the evidence
    went astray, drifts away with it: in a deep squat's bottom it drifted from the hand onto the
    knee). Each is scored by how close to the medial axis the best limb from the track's root to it
    lies (:func:`_limb_offsets`, bones at the skeleton's ``lengths``), plus the same pull towards
    where it was expected as :func:`fit_to_medial_axis`. The best replaces the end, and its limb's middle
    joint the elbow or knee, when it lies within ``tolerance`` x stature of the axis on average and closer
    than the track's own limb does. So a stretch the track bridged badly (or, at the start or end of a
    sequence, extrapolated) is followed on the hull from the frames where the limb was seen. ``directions``:
    the sweeps, 1 forward and -1 backward (an online track has no frames after). Given the frames'
    ``rate`` (frames a second), a trusted end is searched for too where it lies farther from the frame
    before's anchoring end than an end moves in a frame (:data:`END_SPEED`): there the track followed
    evidence that went astray (in a deep squat under a calibration error, the hand's track jumped 65 cm
    onto the knee in one frame after the search had found the hand on its arm). Returns the poses,
    (F, K) True where a keypoint moved, and (F, K) True at the untrusted ends whose tracked limb already
    lay on the axis (the hull holds the track there, not the evidence).

    A candidate farther than sqrt(clip / pull) from where the end is expected cannot win (its pull alone
    exceeds any clipped distance), so only those nearer are scored.
    """
    out = np.array(poses, float)
    moved = np.zeros(out.shape[:2], bool)
    confirmed = np.zeros(out.shape[:2], bool)
    usable = [f for f, pts in enumerate(medial) if pts is not None and len(pts) >= 2 and np.all(np.isfinite(out[f]))]
    max_step = np.inf if rate is None else END_SPEED * stature / rate
    for r, m, e in LIMBS:
        upper, lower = lengths[JOINT_INDEX[KEYPOINT_NAMES[m]]], lengths[JOINT_INDEX[KEYPOINT_NAMES[e]]]
        failed_unanchored: set[int] = set()  # searched from the track's own end: the same search either way
        on_axis: set[int] = set()  # frames whose tracked limb already lies on the medial axis
        seen = set(usable)
        for step in directions:
            for f in usable[::step]:
                prev = f - step
                anchored = prev in seen and (trusted[prev, e] or moved[prev, e] or prev in on_axis)
                jumped = trusted[f, e] and anchored and np.linalg.norm(out[f, e] - out[prev, e]) > max_step
                if (trusted[f, e] and not jumped) or moved[f, e] or f in on_axis:
                    continue
                if not anchored and f in failed_unanchored:
                    continue
                expected = out[prev if anchored else f, e]
                tree = cKDTree(np.asarray(medial[f], float))  # ~50 us: not kept, a long run would hold one a frame
                found = _search_end(tree, out[f, r], out[f, e], expected, upper, lower, stature, tolerance, _other_bones(out[f], e))
                if found is ON_AXIS:
                    on_axis.add(f)
                    confirmed[f, e] = not trusted[f, e]
                elif found is not None:
                    out[f, e], out[f, m] = found
                    moved[f, [m, e]] = True
                elif not anchored:
                    failed_unanchored.add(f)
    return out, moved, confirmed


def _other_bones(pose: np.ndarray, end: int) -> np.ndarray:
    """Points along the bones of a pose's limbs other than the one ending at keypoint ``end``, and along its trunk."""
    return np.concatenate([limb_samples(*pose[[a, b, c]], _ALONG[:, 0]) for a, b, c in LIMBS if c != end] + [limb_samples(*pose[_TRUNK_AXIS], _ALONG[:, 0])])


def _search_end(tree: cKDTree, root, end, expected, upper: float, lower: float, stature: float, tolerance: float, others: np.ndarray):
    """(end, middle) of the limb from ``root`` whose end is the medial point near ``expected`` that best fits
    (see :func:`search_limb_ends`); :data:`ON_AXIS` when the limb ending at ``end`` already lies within
    ``tolerance`` x stature of the axis, and None when no candidate fits within that or better than it.
    A limb running along one of the track's other limbs or its trunk (``others``: points on their
    bones), nearer on average than two limbs' thickness (:data:`_APART`), is not a candidate: two limbs
    cannot share one stretch of the medial axis (both hands held before the chest), nor can an arm fold
    through the torso. Nor is the track's own limb on the axis when it runs so (a hand drifted onto a
    shank lies on the shank's axis)."""
    clip, pull = _CLIP * stature, 1.0 / stature
    other_tree = cKDTree(others)
    own, own_middle = _limb_offsets(tree, root, end[None], upper, lower, clip, _SEARCH_CIRCLE)
    if own[0] <= tolerance * stature:  # the track's limb already lies on the axis
        if not _runs_along(other_tree, root, own_middle[0], end, stature):
            return ON_AXIS
        own[0] = np.inf  # but on another limb's axis
    near = tree.data[tree.query_ball_point(expected, np.sqrt(clip / pull))]
    if len(near) == 0:
        return None
    # every other candidate (the nearest of them) on a coarse circle; then the few best and the candidates
    # next to them on the fine one
    pulled = pull * np.sum((near - expected) ** 2, axis=1)
    sparse = np.arange(0, len(near), 2)
    sparse = sparse[np.argsort(pulled[sparse])[:_CANDIDATES]]
    coarse, _ = _limb_offsets(tree, root, near[sparse], upper, lower, clip, _COARSE_CIRCLE, _COARSE_ALONG)
    seeds = near[sparse[np.argsort(coarse + pulled[sparse])[:_REFINED]]]
    few = np.flatnonzero(np.min(np.sum((near[:, None] - seeds[None]) ** 2, axis=2), axis=1) <= (_NEIGHBOURS * stature) ** 2)
    off, middle = _limb_offsets(tree, root, near[few], upper, lower, clip, _SEARCH_CIRCLE)
    for i in np.flatnonzero(np.isfinite(off)):
        if _runs_along(other_tree, root, middle[i], near[few[i]], stature):
            off[i] = np.inf
    best = int(np.argmin(off + pulled[few]))
    if off[best] <= tolerance * stature and off[best] < own[0]:
        return near[few[best]], middle[best]
    return None


def _runs_along(other_tree: cKDTree, root: np.ndarray, middle: np.ndarray, end: np.ndarray, stature: float) -> bool:
    """Whether the limb root -> middle -> end runs along the bones in ``other_tree`` (the track's other
    limbs and trunk), nearer on average than two limbs' thickness (:data:`_APART`)."""
    return bool(other_tree.query(limb_samples(root, middle, end, _ALONG[:, 0]))[0].mean() < _APART * stature)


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
    clip, pull = _CLIP * stature, 1.0 / stature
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

