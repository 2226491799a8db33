"""Limbs fitted to the medial axis: known circles, a displaced elbow brought back onto its arm, a hand the
track lost found again, an arm taken for a leg for a stretch of frames repaired by tracking."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.io.keypoints import INDEX
from hullpose.skeleton.medial import medial_points
from hullpose.hull.volume import Volume
from hullpose.synthetic import motion_pose, pose_keypoints
from hullpose.tracking import track
from hullpose.tracking.medial_fit import fit_to_medial_axis, middle_joint_circle, search_limb_ends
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


def _raise_arms(frames) -> np.ndarray:
    return np.array([pose_keypoints(motion_pose("raise_arms", f, 30.0)) for f in frames])


def test_an_untrusted_hand_is_found_on_its_arm():
    truth = _raise_arms((30, 31, 32))
    lengths = sequence_lengths(truth)
    medial = [_bone_points(k) for k in truth]
    hand, elbow = INDEX["left_hand"], INDEX["left_elbow"]
    poses = truth.copy()
    poses[:, hand] += [0.12, -0.08, -0.06]  # 16 cm off: the fine fit alone cannot bring it back
    poses[:, elbow] += [0.05, 0.0, -0.05]
    trusted = np.ones(poses.shape[:2], bool)
    trusted[:, hand] = False
    found, moved, _ = search_limb_ends(poses, trusted, medial, lengths, stature_of(lengths))
    assert moved[:, hand].all() and moved[:, elbow].all()
    assert np.linalg.norm(found[:, hand] - truth[:, hand], axis=1).max() < 0.03
    assert np.linalg.norm(found[:, elbow] - truth[:, elbow], axis=1).max() < 0.04
    others = [k for k in range(18) if k not in (hand, elbow)]
    np.testing.assert_array_equal(found[:, others], poses[:, others])
    # a trusted hand is not searched for, and without medial points there is nothing to search
    for kept, axes in ((np.ones_like(trusted), medial), (trusted, [None] * 3)):
        same, none, _ = search_limb_ends(poses, kept, axes, lengths, stature_of(lengths))
        assert not none.any() and np.array_equal(same, poses)


def test_a_search_starts_from_the_frame_before_when_its_limb_lies_on_the_axis():
    """The hull shows the arm and, as in a deep squat's bottom, a second arm-like stretch of medial axis
    from the same shoulder (here the arm turned 25 degrees about the vertical). The track's hand, not
    trusted, lies on the arm in the first frame and drifts onto that stretch after it. The first frame's
    limb already lies on the axis, so it anchors the next frame's search: the hand is found on its arm in
    every frame (searched from the drifted track alone, it was found on the other stretch)."""
    from scipy.spatial.transform import Rotation

    truth = _raise_arms((30, 31, 32, 33))
    lengths = sequence_lengths(truth)
    shoulder, elbow, hand = INDEX["left_shoulder"], INDEX["left_elbow"], INDEX["left_hand"]
    turn = Rotation.from_euler("z", 25, degrees=True)
    other = truth.copy()
    other[:, [elbow, hand]] = truth[:, [shoulder]] + turn.apply((truth[:, [elbow, hand]] - truth[:, [shoulder]]).reshape(-1, 3)).reshape(-1, 2, 3)
    medial = []
    for k, o in zip(truth, other):
        arm = o[[shoulder, elbow, hand]]
        steps = np.linspace(0, 1, 30)[:, None]
        medial.append(np.concatenate([_bone_points(k), arm[0] + steps * (arm[1] - arm[0]), arm[1] + steps * (arm[2] - arm[1])]).astype(np.float32))
    poses = truth.copy()
    poses[1:, [elbow, hand]] = other[1:, [elbow, hand]] + [0.0, 0.0, 0.02]
    trusted = np.ones(poses.shape[:2], bool)
    trusted[:, hand] = False
    found, moved, on_axis = search_limb_ends(poses, trusted, medial, lengths, stature_of(lengths))
    assert not moved[0, hand] and moved[1:, hand].all()
    assert on_axis[0, hand] and not on_axis[1:].any() and not on_axis[0, elbow]  # the hull holds the first frame's hand
    assert np.linalg.norm(found[:, hand] - truth[:, hand], axis=1).max() < 0.03
    assert np.linalg.norm(other[1, hand] - truth[1, hand]) > 0.15  # the other stretch's end is far


def test_a_hand_whose_arm_lies_along_the_trunk_is_searched_for_from_the_frame_before():
    """In the first frame the track's hand is trusted, on its arm; in the second it drifted onto the
    trunk, its arm folded from the shoulder through the torso along the trunk's own medial axis. That
    limb lies on the axis, but on the trunk's, so it does not keep the hand there (as in a deep squat
    under calibration error, where a hand kept on the shank for a frame anchored the frames after): the
    hand is searched for from the frame before and found on its arm."""
    truth = np.array([pose_keypoints(motion_pose("stand", f, 30.0)) for f in (0, 1)])
    lengths = sequence_lengths(truth)
    shoulder, elbow, hand = INDEX["left_shoulder"], INDEX["left_elbow"], INDEX["left_hand"]
    upper, lower = (np.linalg.norm(truth[1, a] - truth[1, b]) for a, b in ((elbow, shoulder), (hand, elbow)))
    neck, pelvis = truth[1, INDEX["neck"]], truth[1, INDEX["pelvis"]]
    down = (pelvis - neck) / np.linalg.norm(pelvis - neck)
    along = neck + np.linspace(0.0, 1.0, 2000)[:, None] * (pelvis - neck)  # the trunk's axis
    wrong_elbow = along[np.argmin(np.abs(np.linalg.norm(along - truth[1, shoulder], axis=1) - upper))]
    wrong_hand = wrong_elbow + lower * down
    steps = np.linspace(0, 1, 40)[:, None]
    trunk_axis = neck + steps * (wrong_hand - neck)
    to_elbow = truth[1, shoulder] + steps * (wrong_elbow - truth[1, shoulder])
    medial = [np.concatenate([_bone_points(k), trunk_axis, to_elbow]).astype(np.float32) for k in truth]
    poses = truth.copy()
    poses[1, elbow], poses[1, hand] = wrong_elbow, wrong_hand
    trusted = np.ones(poses.shape[:2], bool)
    trusted[1, hand] = False
    found, moved, _ = search_limb_ends(poses, trusted, medial, lengths, stature_of(lengths))
    assert np.linalg.norm(wrong_hand - truth[1, hand]) > 0.2
    assert not moved[0].any() and moved[1, hand]
    assert np.linalg.norm(found[1, hand] - truth[1, hand]) < 0.03


def test_a_trusted_hand_that_jumped_away_from_the_frame_before_is_searched_for():
    """The track trusts its hand in every frame, but after the first it jumped 40 cm off the arm, into
    empty space: farther than a hand moves in a frame at 30 fps (END_SPEED). It is searched for from
    the frame before and found on its arm; at 5 fps a jump that long is a hand's reach, and it stays."""
    from hullpose.tracking.medial_fit import END_SPEED

    truth = _raise_arms((30, 31, 32, 33))
    lengths = sequence_lengths(truth)
    stature = stature_of(lengths)
    medial = [_bone_points(k) for k in truth]
    hand = INDEX["left_hand"]
    poses = truth.copy()
    poses[1:, hand] += [0.35, 0.2, 0.0]
    trusted = np.ones(poses.shape[:2], bool)
    assert END_SPEED * stature / 30.0 < 0.4 < END_SPEED * stature / 5.0
    found, moved, _ = search_limb_ends(poses, trusted, medial, lengths, stature, rate=30.0)
    assert not moved[0].any() and moved[1:, hand].all()
    assert np.linalg.norm(found[:, hand] - truth[:, hand], axis=1).max() < 0.03
    kept, none, _ = search_limb_ends(poses, trusted, medial, lengths, stature, rate=5.0)
    assert not none.any() and np.array_equal(kept, poses)


def test_a_hand_is_not_moved_onto_an_axis_that_does_not_fit_its_arm():
    truth = _raise_arms((30,))
    lengths = sequence_lengths(truth)
    hand = INDEX["left_hand"]
    trusted = np.ones(truth.shape[:2], bool)
    trusted[:, hand] = False
    far = _bone_points(truth[0]) + np.float32(1.0)  # the axis a metre away
    found, moved, _ = search_limb_ends(truth, trusted, [far], lengths, stature_of(lengths))
    assert not moved.any() and np.array_equal(found, truth)


def test_an_arm_taken_for_a_leg_is_repaired_by_tracking():
    """For the first 13 frames (0.43 s, the arms rising fast) the per-frame method puts the left arm's elbow
    and hand on the left leg's knee and ankle, as in a deep squat with the hands by the knees; the hull's
    medial axis still shows the arm. Without it the track can only extrapolate back from where the arm is
    seen."""
    frames = list(range(15, 55))
    truth = _raise_arms(frames)
    rng = np.random.default_rng(3)
    kp = np.concatenate([truth + rng.normal(scale=0.008, size=truth.shape), np.full(truth.shape[:2] + (1,), 0.8)], axis=-1)
    wrong = slice(0, 13)
    kp[wrong, INDEX["left_elbow"], :3] = truth[wrong, INDEX["left_knee"]]
    kp[wrong, INDEX["left_hand"], :3] = truth[wrong, INDEX["left_ankle"]]
    medial = [_bone_points(k) for k in truth]
    hand = INDEX["left_hand"]
    without = track(frames, kp, 30.0).keypoints
    with_axis = track(frames, kp, 30.0, medial=medial).keypoints
    err_without = np.linalg.norm(without[wrong, hand, :3] - truth[wrong, hand], axis=1)
    err_with = np.linalg.norm(with_axis[wrong, hand, :3] - truth[wrong, hand], axis=1)
    assert err_without.max() > 0.15  # smoothing alone bridges the stretch badly
    assert err_with.max() < 0.05


def test_a_limb_is_not_found_along_another_limbs_axis():
    """A medial line a limb could lie along is taken, unless another limb of the track already runs along it."""
    from scipy.spatial import cKDTree

    from hullpose.tracking.medial_fit import _search_end

    stature = 1.7
    t = np.linspace(0.0, 0.3, 16)[:, None]
    axis = np.concatenate([t * [1.0, 0.0, 0.0], [0.3, 0.0, 0.0] + t[1:] * [0.0, 1.0, 0.0]])  # an arm bent at a right angle, 2 cm apart
    root, end, expected = axis[0], np.array([0.45, 0.2, 0.0]), np.array([0.35, 0.25, 0.0])
    tree = cKDTree(axis)
    found = _search_end(tree, root, end, expected, 0.3, 0.3, stature, 0.015, axis + [0.0, 0.0, 1.0])  # the others far off
    assert found is not None
    hand, elbow = found
    np.testing.assert_allclose(hand, [0.3, 0.3, 0.0], atol=0.025)
    np.testing.assert_allclose(elbow, [0.3, 0.0, 0.0], atol=0.03)
    assert _search_end(tree, root, end, expected, 0.3, 0.3, stature, 0.015, axis) is None  # another limb lies there
