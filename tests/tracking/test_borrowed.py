"""Evidence taken for the other side's keypoint (:mod:`hullpose.tracking.borrowed`)."""

from __future__ import annotations

import numpy as np

from hullpose.io.keypoints import INDEX
from hullpose.tracking.borrowed import borrowed_evidence

L, R = INDEX["left_hand"], INDEX["right_hand"]


def _case(right_at, left_weight, frames: int = 3, at: int = 1):
    """``frames`` frames, every keypoint apart and its evidence kept; in frame ``at`` the left hand's track
    at the origin, its own evidence on its forearm kept with ``left_weight`` of 1, and the right hand's
    evidence at ``right_at``. Returns (F, K) borrowed."""
    points = np.full((frames, 18, 3), 5.0) + np.arange(18)[None, :, None]
    smoothed = points.copy()
    evidence = np.ones((frames, 18))
    weights = np.ones((frames, 18))
    smoothed[at, L] = 0.0
    points[at, L] = [0.15, 0.0, 0.0]
    points[at, R] = right_at
    weights[at, L] = left_weight
    return borrowed_evidence(points, evidence, smoothed, weights, radius=0.05)


def test_evidence_on_the_other_sides_track_where_its_own_was_rejected_is_borrowed():
    out = _case(right_at=[0.02, 0.0, 0.0], left_weight=0.1)
    assert out[1, R] and out.sum() == 1


def test_hands_held_together_are_not_borrowed():
    """There the left hand's own evidence agrees with its track (kept), so the right hand's stands."""
    assert not _case(right_at=[0.02, 0.0, 0.0], left_weight=0.9).any()


def test_evidence_away_from_the_other_sides_track_is_not_borrowed():
    assert not _case(right_at=[0.08, 0.0, 0.0], left_weight=0.1).any()


def test_only_frames_the_track_can_bridge_are_borrowed():
    """At a sequence's first or last frame the track would extrapolate the keypoint, not bridge it."""
    assert not _case(right_at=[0.02, 0.0, 0.0], left_weight=0.1, at=0).any()
    assert not _case(right_at=[0.02, 0.0, 0.0], left_weight=0.1, at=2).any()


def test_the_trunk_is_never_borrowed():
    """The trunk's keypoints have no other side; the shoulders and hips are placed from the trunk."""
    points = np.zeros((3, 18, 3))
    evidence = np.ones((3, 18))
    weights = np.ones((3, 18))
    weights[1] = 0.0  # every keypoint's evidence rejected in the middle frame, and all at one place
    out = borrowed_evidence(points, evidence, points, weights, radius=0.05)
    roots = [INDEX[n] for n in ("head", "neck", "chest", "pelvis", "left_shoulder", "right_shoulder", "left_hip", "right_hip")]
    assert out[1].any() and not out[:, roots].any()
