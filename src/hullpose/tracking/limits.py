"""Anatomical joint limits: the tracked poses held to angles a body can take.

The bones' lengths are held already (:func:`~hullpose.tracking.bones.hold_to_lengths`); these limits
are on the angles between them, each on one limb and turning as little of it as it can, every bone
keeping its length:

- knees and elbows fold only so far, to an included angle of ``knee_min_deg`` and ``elbow_min_deg``
  (full flexion; the shared ground truth's deepest squat reaches 20° at the knee, its guard 50° at
  the elbow): the limb below the joint turns about it, the foot with its shank;
- a foot points at most ``ankle_max_deg`` away from the shank's line, knee to ankle carried on (116°
  at most on the shared ground truth, a squat's; a foot folded onto the shin is a wrong foot): the
  foot turns about the ankle.

A knee's hinge (it bends the shank backwards only) is not held: its axis would be read across the
pelvis, and in the frames where a limit matters the pelvis is as wrong as the knee (on a noisy squat,
turning knees to a wrong pelvis's axis took knees 60-75 mm off to 170-280 mm off).

Axis legend: F frames, K = 18 keypoints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from hullpose.body.curves import cross
from hullpose.io.keypoints import INDEX

_SIDES = ("left", "right")


@dataclass(frozen=True)
class JointLimits:
    """Ranges of the tracked skeleton's joints, in degrees (see the module's text)."""

    #: The knee's and the elbow's included angle at full flexion.
    knee_min_deg: float = 15.0
    elbow_min_deg: float = 25.0
    #: How far the ankle-to-foot line turns from the shank's (knee to ankle) line.
    ankle_max_deg: float = 140.0

    def __post_init__(self) -> None:
        for name in ("knee_min_deg", "elbow_min_deg", "ankle_max_deg"):
            if not 0 < getattr(self, name) <= 180:
                raise ValueError(f"joint limit {name} must be in (0, 180] degrees, got {getattr(self, name)}")


def hold_to_limits(poses: np.ndarray, limits: JointLimits = JointLimits()) -> tuple[np.ndarray, np.ndarray]:
    """(F, K, 3) ``poses`` turned into the joints' ranges, and (F, K) True where a keypoint moved.

    Frames with a missing (NaN) keypoint the limit needs are left as they are for that limit.
    """
    out = np.array(poses, float)
    moved = np.zeros(out.shape[:2], bool)
    for side in _SIDES:
        hip, knee, ankle, foot = (INDEX[f"{side}_{n}"] for n in ("hip", "knee", "ankle", "foot"))
        shoulder, elbow, hand = (INDEX[f"{side}_{n}"] for n in ("shoulder", "elbow", "hand"))
        moved[:, [ankle, foot]] |= _fold(out, hip, knee, [ankle, foot], limits.knee_min_deg)[:, None]
        moved[:, hand] |= _fold(out, shoulder, elbow, [hand], limits.elbow_min_deg)
        moved[:, foot] |= _cone(out, knee, ankle, [foot], limits.ankle_max_deg)
    return out, moved


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(F, 3) unit vectors of ``v`` (F, 3) and (F,) their norms (0 where a vector is too short or NaN)."""
    n = np.linalg.norm(v, axis=1)
    ok = np.isfinite(n) & (n > 1e-9)
    return np.where(ok[:, None], v / np.where(ok, n, 1.0)[:, None], 0.0), np.where(ok, n, 0.0)


def _fold(x: np.ndarray, root: int, middle: int, below: list[int], min_deg: float) -> np.ndarray:
    """Unfold, in place, a limb folded past an included angle of ``min_deg`` at ``middle``: the keypoints
    ``below`` it turn about it until the angle is ``min_deg``. Returns (F,) where they did."""
    return _cone(x, root, middle, below, 180.0 - min_deg)


def _cone(x: np.ndarray, base: int, joint: int, below: list[int], max_deg: float) -> np.ndarray:
    """Turn, in place, the keypoints ``below`` ``joint`` (the first of them its bone's far end) about it,
    where that bone points more than ``max_deg`` from the line ``base`` -> ``joint`` carried on, onto that
    bound. Returns (F,) where they turned."""
    ref, nr = _unit(x[:, joint] - x[:, base])
    bone, nb = _unit(x[:, below[0]] - x[:, joint])
    angle = np.arccos(np.clip((ref * bone).sum(axis=1), -1.0, 1.0))
    axis, na = _unit(cross(ref, bone))
    turn = (nr > 0) & (nb > 0) & (na > 0) & (angle > np.radians(max_deg))
    if turn.any():
        rotation = Rotation.from_rotvec(axis[turn] * (np.radians(max_deg) - angle[turn])[:, None])
        for k in below:
            x[turn, k] = x[turn, joint] + rotation.apply(x[turn, k] - x[turn, joint])
    return turn
