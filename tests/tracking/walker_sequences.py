"""Test sequences for tracking: the package's synthetic walker's ground-truth keypoints (exact, known
bones), with noise, and the per-frame error of a result against them."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from hullpose.io.keypoints import INDEX
from hullpose.synthetic import motion_pose, pose_keypoints

FPS = 30.0


def walk(frames: int, turn_deg: float = 0.0) -> np.ndarray:
    """(F, 18, 3) a walk whose heading turns by ``turn_deg`` over the sequence."""
    out = []
    for f in range(frames):
        pose = motion_pose("walk", f, FPS)
        pose["root_yaw"] = pose.get("root_yaw", 0.0) + turn_deg * f / max(frames - 1, 1)
        out.append(pose_keypoints(pose))
    return np.array(out)


def observed(truth: np.ndarray, noise: float, seed: int = 0) -> np.ndarray:
    """(F, 18, 4) ``truth`` with Gaussian noise of ``noise`` (metres) and confidence 0.9."""
    rng = np.random.default_rng(seed)
    return np.concatenate([truth + rng.normal(scale=noise, size=truth.shape), np.full(truth.shape[:2] + (1,), 0.9)], axis=-1)


def errors(tracked: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """(F,) mean keypoint error per frame, metres."""
    return np.linalg.norm(tracked[..., :3] - truth, axis=-1).mean(axis=1)


def guard(frames: int) -> np.ndarray:
    """(F, 18, 3) a walk with both arms held up in a boxer's guard: elbows below and before the shoulders,
    hands before the chin 12 cm apart (the walker heads along +y, its left is -x)."""
    truth = walk(frames)
    for side, inward in (("left", 1.0), ("right", -1.0)):
        shoulder = truth[:, INDEX[f"{side}_shoulder"]]
        truth[:, INDEX[f"{side}_elbow"]] = shoulder + [0.0, 0.12, -0.24]
        truth[:, INDEX[f"{side}_hand"]] = shoulder + [inward * 0.115, 0.28, 0.05]
    return truth


def kicked(frames: int, peak: int, width: float) -> np.ndarray:
    """(F, 18, 3) a walk whose right leg kicks forward: swung 100 degrees up about the hip and back, a
    Gaussian pulse in time of ``width`` frames around frame ``peak``."""
    truth = walk(frames)
    hip = INDEX["right_hip"]
    leg = [INDEX[f"right_{p}"] for p in ("knee", "ankle", "foot")]
    theta = np.radians(100.0) * np.exp(-0.5 * ((np.arange(frames) - peak) / width) ** 2)
    for f in range(frames):
        lateral = truth[f, INDEX["left_hip"]] - truth[f, hip]
        swing = Rotation.from_rotvec(-theta[f] * lateral / np.linalg.norm(lateral))
        truth[f, leg] = truth[f, hip] + swing.apply(truth[f, leg] - truth[f, hip])
    return truth
