"""Evidence taken for the other side's keypoint (:mod:`hullpose.tracking.borrowed`)."""

from __future__ import annotations

import numpy as np

from hullpose.io.keypoints import INDEX
from hullpose.tracking.borrowed import borrowed_evidence

L, R = INDEX["left_hand"], INDEX["right_hand"]


def _case(right_at, left_weight):
    """One frame: the left hand's track at the origin, its evidence kept with ``left_weight`` of 1; the
    right hand's evidence at ``right_at``."""
    points = np.full((1, 18, 3), 5.0) + np.arange(18)[None, :, None]  # every keypoint apart
    smoothed = points.copy()
    evidence = np.ones((1, 18))
    weights = np.ones((1, 18))
    smoothed[0, L] = 0.0
    points[0, L] = [0.15, 0.0, 0.0]  # the left hand's own evidence, on its forearm
    points[0, R] = right_at
    weights[0, L] = left_weight
    return borrowed_evidence(points, evidence, smoothed, weights, radius=0.05)


def test_evidence_on_the_other_sides_track_where_its_own_was_rejected_is_borrowed():
    out = _case(right_at=[0.02, 0.0, 0.0], left_weight=0.1)
    assert out[0, R] and out.sum() == 1


def test_hands_held_together_are_not_borrowed():
    """There the left hand's own evidence agrees with its track (kept), so the right hand's stands."""
    assert not _case(right_at=[0.02, 0.0, 0.0], left_weight=0.9).any()


def test_evidence_away_from_the_other_sides_track_is_not_borrowed():
    assert not _case(right_at=[0.08, 0.0, 0.0], left_weight=0.1).any()


def test_the_trunk_is_never_borrowed():
    """The trunk's keypoints have no other side; the shoulders and hips are placed from the trunk."""
    points = np.zeros((1, 18, 3))
    evidence = np.ones((1, 18))
    out = borrowed_evidence(points, evidence, points, np.zeros((1, 18)), radius=0.05)
    roots = [INDEX[n] for n in ("head", "neck", "chest", "pelvis", "left_shoulder", "right_shoulder", "left_hip", "right_hip")]
    assert out.any() and not out[:, roots].any()
