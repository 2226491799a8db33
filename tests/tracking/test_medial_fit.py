"""Elbows and knees fitted to the medial axis: known circles, a displaced elbow brought back onto its arm."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.io.keypoints import INDEX
from hullpose.skeleton.medial import medial_points
from hullpose.hull.volume import Volume
from hullpose.synthetic import motion_pose, pose_keypoints
from hullpose.tracking.medial_fit import fit_to_medial_axis, middle_joint_circle
from hullpose.tracking.bones import sequence_lengths, stature_of


def test_circle_of_a_right_angle_elbow():
    root, end = np.zeros(3), np.array([0.3, 0.0, 0.0])
    circle = middle_joint_circle(root, end, 0.3 / np.sqrt(2), 0.3 / np.sqrt(2))
    np.testing.assert_allclose(np.linalg.norm(circle - root, axis=1), 0.3 / np.sqrt(2))
    np.testing.assert_allclose(np.linalg.norm(circle - end, axis=1), 0.3 / np.sqrt(2))
    np.testing.assert_allclose(circle[:, 0], 0.15)  # all in the plane halfway
    assert middle_joint_circle(root, end, 0.1, 0.1) is None  # too short to reach
    assert middle_joint_circle(root, root, 0.2, 0.2) is None


def _bone_points(kp: np.ndarray, step: float = 0.01) -> np.ndarray:
    """Points every ``step`` along every limb bone of a pose: a stand-in for its medial axis."""
    pts = []
    for side in ("left", "right"):
        for a, b in (("shoulder", "elbow"), ("elbow", "hand"), ("hip", "knee"), ("knee", "ankle")):
            p, q = kp[INDEX[f"{side}_{a}"]], kp[INDEX[f"{side}_{b}"]]
            n = int(np.linalg.norm(q - p) / step) + 1
            pts.append(p + np.linspace(0, 1, n)[:, None] * (q - p))
    return np.concatenate(pts).astype(np.float32)


def test_a_displaced_elbow_comes_back_onto_its_arm():
    truth = np.array([pose_keypoints(motion_pose("raise_arms", f, 30.0)) for f in (20, 30, 40)])
    lengths = sequence_lengths(truth)
    medial = [_bone_points(k) for k in truth]
    poses = truth.copy()
    elbow = INDEX["left_elbow"]
    poses[:, elbow] += [0.0, 0.08, -0.05]  # 9 cm off the arm
    fitted, moved = fit_to_medial_axis(poses, medial, lengths, stature_of(lengths))
    assert moved[:, elbow].all()
    assert np.linalg.norm(fitted[:, elbow] - truth[:, elbow], axis=1).max() < 0.02
    middles = [INDEX[f"{s}_{j}"] for s in ("left", "right") for j in ("elbow", "knee")]
    ends = [k for k in range(18) if k not in middles]
    np.testing.assert_array_equal(fitted[:, ends], poses[:, ends])  # only elbows and knees move
    np.testing.assert_allclose(fitted[:, middles], truth[:, middles], atol=0.02)  # the others stay on their axes


def test_a_limb_far_from_any_medial_point_is_left_alone():
    truth = np.array([pose_keypoints(motion_pose("walk", 5, 30.0))])
    lengths = sequence_lengths(truth)
    far = _bone_points(truth[0]) + np.float32(1.0)  # the axis a metre away: no evidence for these bones
    fitted, moved = fit_to_medial_axis(truth, [far], lengths, stature_of(lengths))
    assert not moved.any() and np.array_equal(fitted, truth)
    fitted, moved = fit_to_medial_axis(truth, [None], lengths, stature_of(lengths))
    assert not moved.any()


def test_medial_points_thin_out_a_skeleton_to_one_per_cell():
    occ = np.zeros((30, 10, 10), bool)
    occ[:, 5, 5] = True  # a straight line of 30 voxels
    vol = Volume(occ, np.array([1.0, 2.0, 3.0]), 0.01)
    pts = medial_points(np.argwhere(occ), vol)
    assert pts.dtype == np.float32 and len(pts) == 10
    np.testing.assert_allclose(np.diff(pts[:, 0]), 0.03, atol=1e-6)
    assert medial_points(np.zeros((0, 3), int), vol).shape == (0, 3)
