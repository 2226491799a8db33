"""Arms held inside the hull: an elbow the per-frame method put in the chest comes back into the arm."""

from __future__ import annotations

import numpy as np

from hullpose.body.kinematics import JOINT_INDEX
from hullpose.hull.sketch import sketch_of
from hullpose.hull.volume import Volume
from hullpose.io.keypoints import INDEX
from hullpose.tracking.hull_fit import bones_inside, elbows_inside_hull
from hullpose.tracking.medial_fit import middle_joint_circle

VOXEL = 0.01
ORIGIN = np.array([-0.6, -0.6, 0.6])
SHOULDER, ELBOW, HAND = np.array([-0.18, 0.0, 1.4]), np.array([-0.25, 0.05, 1.14]), np.array([-0.05, -0.15, 1.3])


def _capsules(segments, radius: float) -> Volume:
    """A hull of capsules of ``radius`` around the segments (a, b), on a 1 cm grid."""
    shape = (120, 120, 120)
    centres = ORIGIN + VOXEL * np.indices(shape).reshape(3, -1).T
    occ = np.zeros(len(centres), bool)
    for a, b in segments:
        t = np.clip((centres - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        occ |= np.linalg.norm(centres - (a + t[:, None] * (b - a)), axis=1) < radius
    return Volume(occ.reshape(shape), ORIGIN, VOXEL)


def _lengths() -> np.ndarray:
    lengths = np.ones(20)
    lengths[JOINT_INDEX["right_elbow"]] = np.linalg.norm(ELBOW - SHOULDER)
    lengths[JOINT_INDEX["right_hand"]] = np.linalg.norm(HAND - ELBOW)
    return lengths


def _scene():
    """One frame: the track with the right elbow in the chest (the hand right), and its per-frame evidence."""
    poses = np.zeros((1, 18, 3))
    poses[0, :, :] = [0.3, 0.3, 1.0]  # every other keypoint well away from the arm
    poses[0, INDEX["pelvis"]], poses[0, INDEX["neck"]] = [0.0, 0.0, 1.0], [0.0, 0.0, 1.5]  # the trunk's axis
    poses[0, INDEX["chest"]] = [0.0, 0.0, 1.4]
    poses[0, INDEX["right_shoulder"]], poses[0, INDEX["right_hand"]] = SHOULDER, HAND
    poses[0, INDEX["right_elbow"]] = [-0.05, 0.0, 1.3]  # inside the chest
    trusted = np.ones((1, 18), bool)
    trusted[0, INDEX["right_hand"]] = False
    return poses, poses.copy(), np.full((1, 18), 0.8), trusted, np.zeros((1, 18), bool)


def test_an_elbow_in_the_chest_comes_back_into_the_arm():
    arm = _capsules([(SHOULDER, ELBOW), (ELBOW, HAND)], 0.04)
    poses, points, conf, trusted, settled = _scene()
    out, placed = elbows_inside_hull(poses, points, conf, trusted, settled, [sketch_of(arm)], _lengths())
    elbow = INDEX["right_elbow"]
    assert placed[0, elbow] and placed.sum() == 1
    assert np.linalg.norm(out[0, elbow] - ELBOW) < 0.04
    others = [k for k in range(18) if k != elbow]
    np.testing.assert_array_equal(out[0, others], points[0, others])


def test_an_arm_against_the_torso_is_placed_outside_it():
    """The torso is hull too, so the circle's inside part reaches into the chest: the elbow is the point
    of it farthest from the trunk's axis, on the arm."""
    body = _capsules([(np.array([0.0, 0, 1.0]), np.array([0.0, 0, 1.5])), (SHOULDER, ELBOW), (ELBOW, HAND)], 0.04)
    torso = _capsules([(np.array([0.0, 0, 1.0]), np.array([0.0, 0, 1.45]))], 0.13)
    hull = Volume(body.occupancy | torso.occupancy, ORIGIN, VOXEL)
    poses, points, conf, trusted, settled = _scene()
    out, placed = elbows_inside_hull(poses, points, conf, trusted, settled, [sketch_of(hull)], _lengths())
    assert placed[0, INDEX["right_elbow"]]
    assert np.linalg.norm(out[0, INDEX["right_elbow"]] - ELBOW) < 0.05


def test_an_elbow_is_not_placed_across_the_bodys_midplane():
    """The upper arm is missing from the hull (only the shoulder and the hand are there); the circle's
    bones that stay inside run through the torso to the other arm, raised across the chest. An elbow
    does not cross the midplane, so it is not taken from the other arm."""
    torso = _capsules([(np.array([0.0, 0, 1.0]), np.array([0.0, 0, 1.45]))], 0.13)
    ends = _capsules([(SHOULDER, SHOULDER + [0.0, 0.0, 0.01]), (HAND, HAND + [0.0, 0.0, 0.01])], 0.06)
    other_arm = _capsules([(np.array([0.05, 0.12, 1.3]), np.array([0.35, 0.3, 1.45]))], 0.06)
    hull = Volume(torso.occupancy | ends.occupancy | other_arm.occupancy, ORIGIN, VOXEL)
    poses, points, conf, trusted, settled = _scene()
    out, placed = elbows_inside_hull(poses, points, conf, trusted, settled, [sketch_of(hull)], _lengths())
    elbow = out[0, INDEX["right_elbow"]]
    midplane_normal = SHOULDER - poses[0, INDEX["chest"]]
    assert not placed[0, INDEX["right_elbow"]] or (elbow - poses[0, INDEX["chest"]]) @ midplane_normal > 0
    # what the rule turns down: inside the hull, across the midplane, and farther from the trunk's axis
    sketch = sketch_of(hull)
    lengths = _lengths()
    circle = middle_joint_circle(SHOULDER, HAND, lengths[JOINT_INDEX["right_elbow"]], lengths[JOINT_INDEX["right_hand"]], 24)
    inside = bones_inside(sketch, sketch.occupancy(), SHOULDER, circle, HAND)
    across = (circle - poses[0, INDEX["chest"]]) @ midplane_normal <= 0
    off_axis = np.linalg.norm(circle[:, :2], axis=1)
    assert (inside & across).any() and off_axis[inside & across].max() > off_axis[inside & ~across].max(initial=0.0)


def test_the_hull_says_nothing_when_the_whole_circle_or_none_of_it_is_inside():
    poses, points, conf, trusted, settled = _scene()
    blob = _capsules([(SHOULDER, HAND)], 0.35)  # an arm lost in a big blob: every elbow fits
    nothing = _capsules([(SHOULDER + 0.5, HAND + 0.5)], 0.04)  # no hull where the arm is
    for hull in (blob, nothing):
        out, placed = elbows_inside_hull(poses, points, conf, trusted, settled, [sketch_of(hull)], _lengths())
        assert not placed.any() and np.array_equal(out, points)


def test_a_trusted_or_settled_arm_is_left_alone():
    arm = _capsules([(SHOULDER, ELBOW), (ELBOW, HAND)], 0.04)
    poses, points, conf, trusted, settled = _scene()
    settled_hand = settled.copy()
    settled_hand[0, INDEX["right_hand"]] = True
    for t, s, hulls in ((np.ones_like(trusted), settled, [sketch_of(arm)]), (trusted, settled_hand, [sketch_of(arm)]), (trusted, settled, [None])):
        out, placed = elbows_inside_hull(poses, points, conf, t, s, hulls, _lengths())
        assert not placed.any() and np.array_equal(out, points)
