"""The kinematic skeleton over the 18 keypoints: joints, bone offsets, forward and inverse kinematics.

Twenty joints: the 18 keypoints and two joints of zero length, ``spine`` (at the pelvis, it turns the
pelvis–chest bone, so that the trunk can bend sideways relative to the hip line) and ``neck_base``
(at the chest, it turns the chest–neck bone relative to the shoulder line). The root is the pelvis.

Conventions, those of ``skeleton.json``:

- Positions are in the capture's world frame and units (+z up for the shared captures).
- Rest pose (every rotation the identity): a T-pose in the world axes, the person's left along +x,
  facing -y, up +z. Each joint's ``offset`` is its position relative to its parent in the parent's
  frame at rest: the bone length times :data:`REST_DIRECTION`.
- A joint's rotation is local, relative to its parent's frame: ``world[j] = world[parent] @ local[j]``,
  ``position[j] = position[parent] + world[parent] @ offset[j]``; the root's position is the pelvis and
  its world rotation its local one. Leaves (head, hands, feet) keep the identity.
- Quaternions are ``(w, x, y, z)``, unit, with ``w >= 0``.

Axis legend: F frames, J = 20 joints, K = 18 keypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hullpose.body.curves import cross
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES

#: Joints in hierarchy order (every parent before its children).
JOINT_NAMES: tuple[str, ...] = (
    "pelvis",
    "left_hip", "left_knee", "left_ankle", "left_foot",
    "right_hip", "right_knee", "right_ankle", "right_foot",
    "spine", "chest",
    "left_shoulder", "left_elbow", "left_hand",
    "right_shoulder", "right_elbow", "right_hand",
    "neck_base", "neck", "head",
)  # fmt: skip
JOINT_INDEX: dict[str, int] = {n: i for i, n in enumerate(JOINT_NAMES)}

_PARENT_NAMES: dict[str, str] = {
    "left_hip": "pelvis", "left_knee": "left_hip", "left_ankle": "left_knee", "left_foot": "left_ankle",
    "right_hip": "pelvis", "right_knee": "right_hip", "right_ankle": "right_knee", "right_foot": "right_ankle",
    "spine": "pelvis", "chest": "spine",
    "left_shoulder": "chest", "left_elbow": "left_shoulder", "left_hand": "left_elbow",
    "right_shoulder": "chest", "right_elbow": "right_shoulder", "right_hand": "right_elbow",
    "neck_base": "chest", "neck": "neck_base", "head": "neck",
}  # fmt: skip
#: Index of each joint's parent (-1 for the root).
PARENT: tuple[int, ...] = tuple(JOINT_INDEX[_PARENT_NAMES[n]] if n in _PARENT_NAMES else -1 for n in JOINT_NAMES)

#: Index into :data:`~hullpose.io.keypoints.KEYPOINT_NAMES` of each joint (-1: spine, neck_base).
KEYPOINT_OF_JOINT: tuple[int, ...] = tuple(INDEX.get(n, -1) for n in JOINT_NAMES)
#: Index into :data:`JOINT_NAMES` of each of the 18 keypoints.
JOINT_OF_KEYPOINT: tuple[int, ...] = tuple(JOINT_INDEX[n] for n in KEYPOINT_NAMES)

_X, _Y, _Z = np.eye(3)
_REST: dict[str, np.ndarray] = {
    "left_hip": _X, "left_knee": -_Z, "left_ankle": -_Z, "left_foot": -_Y,
    "right_hip": -_X, "right_knee": -_Z, "right_ankle": -_Z, "right_foot": -_Y,
    "chest": _Z, "left_shoulder": _X, "left_elbow": _X, "left_hand": _X,
    "right_shoulder": -_X, "right_elbow": -_X, "right_hand": -_X, "neck": _Z, "head": _Z,
}  # fmt: skip
#: (J, 3) unit direction of each joint's offset from its parent at rest (zero for the root, spine, neck_base).
REST_DIRECTION: np.ndarray = np.array([_REST.get(n, np.zeros(3)) for n in JOINT_NAMES])

#: The joints that end a bone with a length (all but the root and the two zero-length joints).
BONE_JOINTS: tuple[int, ...] = tuple(j for j in range(len(JOINT_NAMES)) if REST_DIRECTION[j].any())

#: Joints whose length is the same bone on the left and the right (mirror pairs, by joint index).
MIRROR_JOINT: tuple[int, ...] = tuple(
    JOINT_INDEX[n.replace("left_", "right_")] if n.startswith("left_")
    else JOINT_INDEX[n.replace("right_", "left_")] if n.startswith("right_") else j
    for j, n in enumerate(JOINT_NAMES)
)  # fmt: skip


@dataclass(frozen=True)
class Skeleton:
    """A person's bone lengths over the fixed hierarchy of :data:`JOINT_NAMES`.

    ``lengths`` : (J,) ndarray, the distance of each joint from its parent in the capture's units
    (0 for the root and the two zero-length joints).
    """

    lengths: np.ndarray

    def __post_init__(self) -> None:
        lengths = np.asarray(self.lengths, float)
        if lengths.shape != (len(JOINT_NAMES),) or not np.all(np.isfinite(lengths)) or np.any(lengths < 0):
            raise ValueError(f"a skeleton needs {len(JOINT_NAMES)} finite non-negative lengths, got {self.lengths!r}")
        object.__setattr__(self, "lengths", lengths)

    @property
    def offsets(self) -> np.ndarray:
        """(J, 3) each joint's position relative to its parent, in the parent's frame at rest."""
        return self.lengths[:, None] * REST_DIRECTION

    @classmethod
    def from_offsets(cls, offsets: np.ndarray) -> "Skeleton":
        """The skeleton whose rest offsets are ``offsets`` (J, 3); they must lie along :data:`REST_DIRECTION`."""
        offsets = np.asarray(offsets, float)
        lengths = np.einsum("jk,jk->j", offsets, REST_DIRECTION)
        if offsets.shape != REST_DIRECTION.shape or not np.allclose(offsets, lengths[:, None] * REST_DIRECTION, atol=1e-9):
            raise ValueError("joint offsets must lie along the rest directions of the hullpose skeleton")
        return cls(lengths)


def forward_kinematics(skeleton: Skeleton, root: np.ndarray, rotations: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World positions and rotations of every joint.

    Parameters
    ----------
    root : (F, 3) ndarray
        Pelvis positions.
    rotations : (F, J, 3, 3) ndarray
        Local rotation matrices.

    Returns
    -------
    positions : (F, J, 3) ndarray
    world : (F, J, 3, 3) ndarray
    """
    root = np.asarray(root, float)
    local = np.asarray(rotations, float)
    positions = np.empty(root.shape[:-1] + (len(JOINT_NAMES), 3))
    world = np.empty(local.shape)
    offsets = skeleton.offsets
    for j, p in enumerate(PARENT):
        if p < 0:
            positions[..., j, :] = root
            world[..., j, :, :] = local[..., j, :, :]
            continue
        positions[..., j, :] = positions[..., p, :] + world[..., p, :, :] @ offsets[j]
        world[..., j, :, :] = world[..., p, :, :] @ local[..., j, :, :]
    return positions, world


def joint_keypoints(positions: np.ndarray) -> np.ndarray:
    """(F, 18, 3) the 18 keypoints of joint positions (F, J, 3)."""
    return np.asarray(positions)[..., list(JOINT_OF_KEYPOINT), :]


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def _frame(x_hint: np.ndarray, z_hint: np.ndarray) -> np.ndarray:
    """(F, 3, 3) right-handed frames (columns x, y, z) with x along ``x_hint`` and z the part of ``z_hint``
    orthogonal to it."""
    x = _unit(x_hint)
    z = _unit(z_hint - np.einsum("fk,fk->f", z_hint, x)[:, None] * x)
    y = cross(z, x)
    return np.stack([x, y, z], axis=-1)


def swing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(F, 3, 3) the smallest rotations taking unit vector ``a`` (3,) onto the directions ``b`` (F, 3).

    Opposite directions turn by 180 degrees about an axis perpendicular to ``a``; a zero ``b`` gives the identity.
    """
    b = _unit(np.asarray(b, float))
    axis = cross(a, b)
    s = np.linalg.norm(axis, axis=-1)
    c = b @ a
    angle = np.arctan2(s, c)
    perpendicular = cross(a, _X if abs(a[0]) < 0.9 else _Y)
    axis = np.where((s > 1e-12)[:, None], axis / np.maximum(s, 1e-300)[:, None], _unit(perpendicular)[None])
    angle = np.where(np.linalg.norm(b, axis=-1) > 0, angle, 0.0)
    return Rotation.from_rotvec(axis * angle[:, None]).as_matrix().reshape(-1, 3, 3)


def inverse_kinematics(keypoints: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Root positions and local rotations that point every bone of the skeleton along ``keypoints``' bones.

    The bone directions are those of the keypoints; the lengths are the skeleton's, so
    ``forward_kinematics(skeleton, *inverse_kinematics(kp))`` gives back ``kp`` exactly when ``kp`` has the
    skeleton's bone lengths. The pelvis is oriented by its hip line and the spine, the chest by its shoulder
    line and the neck; every other joint turns its one bone by the smallest rotation from the rest pose
    (so a limb's twist about its own axis is not observed, and is none).

    Parameters
    ----------
    keypoints : (F, 18, 3) ndarray
        Finite positions.

    Returns
    -------
    root : (F, 3) ndarray
    rotations : (F, J, 3, 3) ndarray
    """
    kp = np.asarray(keypoints, float)
    if kp.ndim != 3 or kp.shape[1:] != (len(KEYPOINT_NAMES), 3) or not np.all(np.isfinite(kp)):
        raise ValueError(f"inverse kinematics needs finite (F, 18, 3) keypoints, got shape {kp.shape}")
    at = {n: kp[:, INDEX[n]] for n in KEYPOINT_NAMES}
    f = len(kp)
    local = np.tile(np.eye(3), (f, len(JOINT_NAMES), 1, 1))
    world = local.copy()

    def set_world(joint: str, rot: np.ndarray) -> None:
        j = JOINT_INDEX[joint]
        world[:, j] = rot
        p = PARENT[j]
        local[:, j] = rot if p < 0 else np.swapaxes(world[:, p], -1, -2) @ rot

    def aim(joint: str, child: str, origin: str) -> None:
        """Turn ``joint`` so that its child's rest direction points from ``origin`` to ``child``."""
        j = JOINT_INDEX[joint]
        parent_world = world[:, PARENT[j]]
        d = np.einsum("fkl,fk->fl", parent_world, at[child] - at[origin])  # the direction in the parent's frame
        local[:, j] = swing(REST_DIRECTION[JOINT_INDEX[child]], d)
        world[:, j] = parent_world @ local[:, j]

    set_world("pelvis", _frame(at["left_hip"] - at["right_hip"], at["chest"] - at["pelvis"]))
    for side in ("left", "right"):
        aim(f"{side}_hip", f"{side}_knee", f"{side}_hip")
        aim(f"{side}_knee", f"{side}_ankle", f"{side}_knee")
        aim(f"{side}_ankle", f"{side}_foot", f"{side}_ankle")
    aim("spine", "chest", "pelvis")
    set_world("chest", _frame(at["left_shoulder"] - at["right_shoulder"], at["neck"] - at["chest"]))
    for side in ("left", "right"):
        aim(f"{side}_shoulder", f"{side}_elbow", f"{side}_shoulder")
        aim(f"{side}_elbow", f"{side}_hand", f"{side}_elbow")
    aim("neck_base", "neck", "chest")
    aim("neck", "head", "neck")
    return kp[:, INDEX["pelvis"]].copy(), local


def bone_lengths_of(keypoints: np.ndarray) -> np.ndarray:
    """(F, J) the length of every joint's bone in keypoints (F, 18, 3) (0 for the root and zero-length joints;
    the chest's bone runs from the pelvis, the neck's from the chest)."""
    kp = np.asarray(keypoints, float)
    out = np.zeros(kp.shape[:-2] + (len(JOINT_NAMES),))
    for j in BONE_JOINTS:
        start = bone_start(j)
        out[..., j] = np.linalg.norm(kp[..., KEYPOINT_OF_JOINT[j], :] - kp[..., start, :], axis=-1)
    return out


def bone_start(j: int) -> int:
    """The keypoint a joint's bone starts from: its nearest ancestor that is a keypoint."""
    p = PARENT[j]
    while KEYPOINT_OF_JOINT[p] < 0:
        p = PARENT[p]
    return KEYPOINT_OF_JOINT[p]


def matrices_to_quaternions(rotations: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z), w >= 0, of rotation matrices (..., 3, 3)."""
    m = np.asarray(rotations, float)
    q = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat(scalar_first=True)
    q *= np.where(q[:, :1] < 0, -1.0, 1.0)
    return q.reshape(m.shape[:-2] + (4,))


def quaternions_to_matrices(quaternions: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices of quaternions (..., 4) given as (w, x, y, z); normalised first."""
    q = np.asarray(quaternions, float)
    return Rotation.from_quat(q.reshape(-1, 4), scalar_first=True).as_matrix().reshape(q.shape[:-1] + (3, 3))
