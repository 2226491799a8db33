"""The kinematic skeleton: forward and inverse kinematics round trips, the skeleton.json file."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.body.kinematics import (
    JOINT_NAMES,
    PARENT,
    REST_DIRECTION,
    Skeleton,
    bone_lengths_of,
    forward_kinematics,
    inverse_kinematics,
    joint_keypoints,
    matrices_to_quaternions,
    quaternions_to_matrices,
    swing,
)
from hullpose.errors import HullposeError
from hullpose.io.keypoints import INDEX
from hullpose.io.skeleton_file import Motion, read_skeleton, write_skeleton
from scipy.spatial.transform import Rotation

LENGTHS = {
    "left_hip": 0.09, "left_knee": 0.42, "left_ankle": 0.40, "left_foot": 0.08,
    "chest": 0.45, "left_shoulder": 0.17, "left_elbow": 0.28, "left_hand": 0.33, "neck": 0.12, "head": 0.11,
}  # fmt: skip


def _skeleton() -> Skeleton:
    return Skeleton(np.array([LENGTHS.get(n.replace("right_", "left_"), 0.0) for n in JOINT_NAMES]))


def _random_motion(rng, frames: int) -> tuple[np.ndarray, np.ndarray]:
    root = rng.normal(size=(frames, 3))
    rot = Rotation.random(frames * len(JOINT_NAMES), random_state=rng).as_matrix().reshape(frames, -1, 3, 3)
    leaves = [j for j in range(len(JOINT_NAMES)) if j not in PARENT]
    rot[:, leaves] = np.eye(3)
    return root, rot


def test_rest_pose_is_a_t_pose_facing_minus_y():
    pos, _ = forward_kinematics(_skeleton(), np.zeros((1, 3)), np.tile(np.eye(3), (1, len(JOINT_NAMES), 1, 1)))
    kp = joint_keypoints(pos)[0]
    assert kp[INDEX["left_hand"], 0] == pytest.approx(0.17 + 0.28 + 0.33)  # the person's left on +x, arms out
    assert kp[INDEX["head"], 2] == pytest.approx(0.45 + 0.12 + 0.11)
    assert kp[INDEX["right_ankle"], 2] == pytest.approx(-0.82)
    assert kp[INDEX["left_foot"], 1] < kp[INDEX["left_ankle"], 1]  # feet point forward, -y


def test_inverse_kinematics_recovers_the_positions_of_a_random_motion():
    rng = np.random.default_rng(3)
    sk = _skeleton()
    root, rot = _random_motion(rng, 50)
    kp = joint_keypoints(forward_kinematics(sk, root, rot)[0])
    root2, rot2 = inverse_kinematics(kp)
    kp2 = joint_keypoints(forward_kinematics(sk, root2, rot2)[0])
    np.testing.assert_allclose(kp2, kp, atol=1e-9)
    np.testing.assert_allclose(bone_lengths_of(kp2)[0], sk.lengths, atol=1e-9)


def test_inverse_kinematics_keeps_directions_and_imposes_the_lengths():
    rng = np.random.default_rng(4)
    sk = _skeleton()
    kp = joint_keypoints(forward_kinematics(sk, *_random_motion(rng, 20))[0])
    kp2 = joint_keypoints(forward_kinematics(Skeleton(sk.lengths * 1.5), *inverse_kinematics(kp))[0])
    np.testing.assert_allclose(bone_lengths_of(kp2), np.tile(sk.lengths * 1.5, (20, 1)), atol=1e-9)
    hip, knee = INDEX["left_hip"], INDEX["left_knee"]
    d1 = kp[:, knee] - kp[:, hip]
    d2 = kp2[:, knee] - kp2[:, hip]
    np.testing.assert_allclose(d2 / np.linalg.norm(d2, axis=1, keepdims=True), d1 / np.linalg.norm(d1, axis=1, keepdims=True), atol=1e-9)


def test_swing_is_smallest_and_handles_opposite_and_zero():
    a = np.array([0.0, 0.0, 1.0])
    b = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [0.0, 0.0, 0.0]])
    r = swing(a, b)
    np.testing.assert_allclose(r[0] @ a, b[0], atol=1e-12)
    assert Rotation.from_matrix(r[0]).magnitude() == pytest.approx(np.pi / 2)
    np.testing.assert_allclose(r[1] @ a, b[1], atol=1e-12)
    np.testing.assert_allclose(r[2], np.eye(3))


def test_quaternions_round_trip_with_w_first_and_positive():
    rng = np.random.default_rng(5)
    m = Rotation.random(30, random_state=rng).as_matrix()
    q = matrices_to_quaternions(m)
    assert np.all(q[:, 0] >= 0)
    np.testing.assert_allclose(quaternions_to_matrices(q), m, atol=1e-12)
    np.testing.assert_allclose(matrices_to_quaternions(np.eye(3)), [1, 0, 0, 0])


def test_skeleton_rejects_bad_lengths_and_offsets():
    with pytest.raises(ValueError):
        Skeleton(np.ones(5))
    with pytest.raises(ValueError):
        Skeleton.from_offsets(np.ones((len(JOINT_NAMES), 3)))
    np.testing.assert_allclose(Skeleton.from_offsets(_skeleton().offsets).lengths, _skeleton().lengths)
    assert np.allclose(np.linalg.norm(REST_DIRECTION, axis=1)[REST_DIRECTION.any(axis=1)], 1)


def test_skeleton_file_round_trip(tmp_path):
    rng = np.random.default_rng(6)
    sk = _skeleton()
    root, rot = _random_motion(rng, 7)
    motion = Motion(sk, np.arange(10, 17), root, rot, ("tracked",) * 6 + ("filled",))
    path = tmp_path / "skeleton.json"
    write_skeleton(path, motion, units="m", up="+z", fps=30.0)
    back, meta = read_skeleton(path)
    assert meta == {"units": "m", "up": "+z", "fps": 30.0}
    assert back.states == motion.states and list(back.frames) == list(range(10, 17))
    np.testing.assert_allclose(back.keypoints(), motion.keypoints(), atol=1e-12)
    np.testing.assert_allclose(back.skeleton.lengths, sk.lengths)


@pytest.mark.parametrize("text", ["", "[]", '{"format": "other"}', '{"format": "hullpose-skeleton", "version": 1, "joints": []}'])
def test_read_skeleton_refuses_other_files(tmp_path, text):
    path = tmp_path / "skeleton.json"
    path.write_text(text)
    with pytest.raises(HullposeError, match="skeleton"):
        read_skeleton(path)
