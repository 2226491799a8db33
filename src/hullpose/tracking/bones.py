"""One set of bone lengths per sequence, and poses held to it.

The person's bones are measured once, robustly, from the frames where both ends of a bone were found:
the median over frames, pooled over the left and right bone (one body, the same bones on both sides), an
arm's and a leg's over the frames where the limb is straight. Poses are then projected onto those
lengths by iterated distance constraints (position-based projection), with the pelvis and chest held at
the middles of the hips and shoulders, each keypoint moving in inverse proportion to how much its
evidence is trusted, so a well-found hand keeps its place and the elbow before it gives way; inverse
kinematics then turns the pose into joint rotations, which reproduce it.

Axis legend: F frames, K = 18 keypoints, J = 20 joints.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numba import njit

from hullpose.body.kinematics import BONE_JOINTS, JOINT_INDEX, JOINT_NAMES, KEYPOINT_OF_JOINT, MIRROR_JOINT, bone_start
from hullpose.io.keypoints import INDEX


#: Keypoints of the trunk: a suspect one does not make the limbs hanging from it suspect.
_TRUNK = frozenset(INDEX[n] for n in ("head", "neck", "chest", "pelvis"))
#: Where the limbs hang from the trunk: placed from the trunk's own cues (its cross-sections, a rigid
#: pelvis), so a limb's wrong bone says nothing about them.
_LIMB_ROOTS = frozenset(INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("shoulder", "hip"))
_PELVIS = INDEX["pelvis"]
_HIPS = (INDEX["left_hip"], INDEX["right_hip"])


def _bone_samples(points: np.ndarray, j: int) -> np.ndarray:
    """The lengths of joint ``j``'s bone in every frame where both of its ends are finite."""
    a, b = bone_start(j), KEYPOINT_OF_JOINT[j]
    d = np.linalg.norm(points[:, b] - points[:, a], axis=1)
    return d[np.isfinite(d)]


#: A limb whose included angle at the middle joint is at least this (degrees) counts as straight.
STRAIGHT_DEG = 140.0
#: Its bones are measured on the straight frames alone where they give at least this share of the samples
#: (and 5): a folded limb's middle joint, the skeleton's corner, lies inside the bend, so both bones come
#: out short (kick's guard: upper arm and forearm 230 and 341 mm over all frames, 251 and 354 straight;
#: the ground truth's 259 and 365), while the straight frames' bones add up to the reach.
MIN_STRAIGHT_SHARE = 0.1
#: (root, middle, end) keypoint names of the two-bone limbs.
_TWO_BONE_LIMBS = (("shoulder", "elbow", "hand"), ("hip", "knee", "ankle"))


def sequence_lengths(points: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """(J,) each bone's length over a sequence: the median, pooled over its left and right sides, of the
    frames where the limb is straight when there are enough of them (:data:`MIN_STRAIGHT_SHARE`).

    ``points`` (F, K, 3) has NaN where a keypoint is missing; ``weights`` (F, K), when given, leaves out the
    ends whose weight is below one half (rejected evidence). Raises ValueError for a bone never seen."""
    pts = np.array(points, float)
    if weights is not None:
        pts[np.asarray(weights) < 0.5] = np.nan
    lengths = np.zeros(len(JOINT_NAMES))
    straight = _straight_frames(pts)
    for j in BONE_JOINTS:
        sides = sorted({j, MIRROR_JOINT[j]})
        samples = np.concatenate([_bone_samples(pts, jj) for jj in sides])
        if samples.size == 0:
            raise ValueError(f"the {JOINT_NAMES[j]} bone is not seen in any frame")
        if j in straight:
            kept = np.concatenate([_bone_samples(pts[straight[jj]], jj) for jj in sides])
            if kept.size >= max(5, MIN_STRAIGHT_SHARE * samples.size):
                samples = kept
        lengths[j] = float(np.median(samples))
    return lengths


def known_bones(bones: Sequence[float]) -> tuple[float, ...]:
    """Given bone lengths checked: one per joint, positive where the joint ends a bone (the root's, the
    spine's and the neck base's are not used). Raises ValueError naming what is wrong."""
    values = tuple(float(b) for b in bones)
    if len(values) != len(JOINT_NAMES):
        raise ValueError(f"bone lengths: {len(values)} given, one per joint needed ({len(JOINT_NAMES)})")
    short = [JOINT_NAMES[j] for j in BONE_JOINTS if not values[j] > 0]
    if short:
        raise ValueError(f"bone lengths must be positive: {', '.join(short)}")
    return values


def _straight_frames(points: np.ndarray) -> dict[int, np.ndarray]:
    """For each bone of a two-bone limb (by joint), (F,) the frames of ``points`` (F, K, 3) where that limb
    is straight (:data:`STRAIGHT_DEG`)."""
    out = {}
    for side in ("left", "right"):
        for names in _TWO_BONE_LIMBS:
            root, middle, end = (points[:, INDEX[f"{side}_{n}"]] for n in names)
            upper, lower = root - middle, end - middle
            with np.errstate(invalid="ignore", divide="ignore"):
                cos = np.einsum("fc,fc->f", upper, lower) / (np.linalg.norm(upper, axis=1) * np.linalg.norm(lower, axis=1))
            is_straight = cos <= np.cos(np.radians(STRAIGHT_DEG))  # False where a keypoint is missing (NaN)
            for name in names[1:]:
                out[JOINT_INDEX[f"{side}_{name}"]] = is_straight
    return out


def stature_of(lengths: np.ndarray) -> float:
    """The standing height a skeleton's bones add up to, roughly: ankle to head centre plus the foot's drop."""
    chain = ("left_knee", "left_ankle", "chest", "neck", "head")
    return float(sum(lengths[JOINT_INDEX[n]] for n in chain) + 0.5 * lengths[JOINT_INDEX["left_foot"]])


def length_outliers(points: np.ndarray, lengths: np.ndarray, tolerance: float) -> np.ndarray:
    """(F, K) True for both ends of a bone that is off the sequence's length by more than ``tolerance``
    (keypoint units), and for every keypoint further down the same limb; but not for the limbs' roots
    (shoulders, hips), which come from the trunk's own cues, nor for the trunk's keypoints, when the
    bone is a limb's.

    A bone of the wrong length says that one of its ends is wrong, not which: an elbow the per-frame
    method put inside the chest makes a right hand's forearm too short, and blaming the hand alone
    leaves the wrong elbow trusted (on kick's guard a wrong hand that happened to fit it was followed
    instead of the right ones); and a wrongly placed elbow makes the hand after it suspect too (on a
    squat's hands resting on the knees, both are wrong). The trunk's own bones (pelvis to chest, chest
    to neck, neck to head) blame both of their ends too, and a suspect pelvis its hips, which are placed
    around it: in a deep squat on noisy masks the pelvis, extrapolated from folded thighs, sat 150-180
    mm too high for 7 frames under a right chest, and only the chest had been blamed.
    """
    out = np.zeros(points.shape[:2], bool)
    pelvis_suspect = np.zeros(points.shape[0], bool)
    for j in BONE_JOINTS:  # parents first, so a suspect joint passes it on down its limb
        a, b = bone_start(j), KEYPOINT_OF_JOINT[j]
        d = np.linalg.norm(points[:, b] - points[:, a], axis=1)
        wrong = np.abs(d - lengths[j]) > tolerance
        out[:, b] |= wrong
        if a in _TRUNK and b in _TRUNK:
            out[:, a] |= wrong
            if a == _PELVIS:
                pelvis_suspect |= wrong
        elif a not in _TRUNK:
            if a not in _LIMB_ROOTS:
                out[:, a] |= wrong
            out[:, b] |= out[:, a]
    out[:, list(_HIPS)] |= pelvis_suspect[:, None]  # the hips only: the legs below them have their own bones
    return out


def _constraints(lengths: np.ndarray) -> list[tuple[int, int, float]]:
    """(keypoint a, keypoint b, distance) pairs that hold a pose to the skeleton: every bone."""
    return [(bone_start(j), KEYPOINT_OF_JOINT[j], float(lengths[j])) for j in BONE_JOINTS]


#: (left, right, middle) keypoints of the two girdles: the pelvis is the hips' midpoint and the chest the
#: shoulders', as the skeleton's rigid hip and shoulder lines put them. A distance across the hips would
#: say the same, but near a straight line it barely changes when the middle leaves it (5 mm off the line
#: changes it by 0.1 mm), so it held poorly: inverse kinematics then straightened the line and carried
#: every limb with it, the well-found hands and ankles too (kick's limbs 5-6 mm on average).
_MIDPOINTS = tuple(
    (INDEX[f"left_{part}"], INDEX[f"right_{part}"], INDEX[middle]) for part, middle in (("hip", "pelvis"), ("shoulder", "chest"))
)


def hold_to_lengths(points: np.ndarray, weights: np.ndarray, lengths: np.ndarray, iterations: int = 40) -> np.ndarray:
    """(F, K, 3) poses moved onto the skeleton's bone lengths, least where the evidence is trusted most.

    Gauss-Seidel sweeps over the distance constraints and the girdles' midpoints (:data:`_MIDPOINTS`):
    each moves the keypoints it holds in inverse proportion to their ``weights`` (F, K; floored so every
    keypoint can move).
    """
    pairs = _constraints(lengths)
    a = np.array([p[0] for p in pairs], np.int64)
    b = np.array([p[1] for p in pairs], np.int64)
    dist = np.array([p[2] for p in pairs], float)
    mid = np.array(_MIDPOINTS, np.int64)
    inv = 1.0 / np.maximum(np.asarray(weights, float), 1e-3)
    return _hold_kernel(np.array(points, float), np.ascontiguousarray(inv), a, b, dist, mid, iterations)


# numba: one frame at a time (online tracking) the numpy version spent ~16 ms in per-constraint overhead.
@njit(cache=True)
def _hold_kernel(x, inv, a, b, dist, mid, iterations):  # pragma: no cover - numba
    """:func:`hold_to_lengths` in place on ``x`` (F, K, 3): frames are independent, constraints in order."""
    for f in range(x.shape[0]):
        for _ in range(iterations):
            for c in range(a.size):
                i, j = a[c], b[c]
                d0, d1, d2 = x[f, j, 0] - x[f, i, 0], x[f, j, 1] - x[f, i, 1], x[f, j, 2] - x[f, i, 2]
                n = np.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
                k = (n - dist[c]) / max(n, 1e-12)
                share = inv[f, i] / (inv[f, i] + inv[f, j])
                x[f, i, 0] += share * k * d0
                x[f, i, 1] += share * k * d1
                x[f, i, 2] += share * k * d2
                x[f, j, 0] -= (1 - share) * k * d0
                x[f, j, 1] -= (1 - share) * k * d1
                x[f, j, 2] -= (1 - share) * k * d2
            for c in range(mid.shape[0]):
                # left + right - 2 middle = 0, by the weighted least-squares move: left and right by
                # -inv * lam each, the middle by +2 inv * lam
                l, r, m = mid[c, 0], mid[c, 1], mid[c, 2]
                total = inv[f, l] + inv[f, r] + 4.0 * inv[f, m]
                for e in range(3):
                    lam = (x[f, l, e] + x[f, r, e] - 2.0 * x[f, m, e]) / total
                    x[f, l, e] -= inv[f, l] * lam
                    x[f, r, e] -= inv[f, r] * lam
                    x[f, m, e] += 2.0 * inv[f, m] * lam
    return x
