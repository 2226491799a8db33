"""Evidence that belongs to the other side's keypoint: one place of the hull is not two limbs' ends.

The per-frame method can lose a limb's end (an arm folded into the torso has no branch of its own) and
then take the other limb's end for it: in a boxer's guard both hand ends were found on the left arm, the
left hand on its forearm and the "right hand" where the left hand is. Continuity keeps the left hand's
track in its place and rejects its evidence, but the right hand's evidence is self-consistent over those
frames, and the track followed it to the left hand. Such evidence is recognised by where it lies: on the
other side's track, where that side's own evidence was rejected (so the place is that keypoint's, and its
own evidence went astray). Hands really held together still count: there each hand's own evidence agrees
with its track.

Axis legend: F frames, K = 18 keypoints.
"""

from __future__ import annotations

import numpy as np

from hullpose.io.keypoints import INDEX, MIRROR

#: The limbs' keypoints whose evidence may be the other side's (the trunk's are placed from the trunk).
_LIMB_KEYPOINTS = np.array(
    [INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("elbow", "hand", "knee", "ankle", "foot")]
)


def borrowed_evidence(points: np.ndarray, evidence: np.ndarray, smoothed: np.ndarray, weights: np.ndarray, radius: float) -> np.ndarray:
    """(F, K) True where a limb keypoint's evidence ``points`` (F, K, 3) lies within ``radius`` of the
    other side's track (``smoothed`` (F, K, 3)) while that side's own evidence was rejected there: the
    track (its final ``weights``, F, K) kept less than half of its prior weight ``evidence`` (F, K).

    The tracker's ``radius`` is its outlier scale (the residual at which evidence counts half): evidence
    that near a track explains it as well as that keypoint's own evidence would have to. Only frames
    between two of the keypoint's own are marked (:func:`_between_own_evidence`)."""
    out = np.zeros(evidence.shape, bool)
    k = _LIMB_KEYPOINTS
    other = np.asarray(MIRROR)[k]
    rejected = (evidence[:, other] > 0) & (weights[:, other] < 0.5 * evidence[:, other])
    near = np.linalg.norm(points[:, k] - smoothed[:, other], axis=-1) < radius
    out[:, k] = (evidence[:, k] > 0) & rejected & near
    return out & _between_own_evidence(evidence > 0, out)


def _between_own_evidence(has: np.ndarray, candidate: np.ndarray) -> np.ndarray:
    """(F, K) where a keypoint has evidence of its own (``has`` and not ``candidate``) both in an earlier
    and in a later frame: there its track bridges the frames; at either end of a sequence (or of an
    online window) it would only extrapolate, which the bones must not hold to."""
    own = has & ~candidate
    before = np.zeros_like(own)
    before[1:] = np.logical_or.accumulate(own, axis=0)[:-1]
    after = np.zeros_like(own)
    after[:-1] = np.logical_or.accumulate(own[::-1], axis=0)[::-1][1:]
    return before & after
