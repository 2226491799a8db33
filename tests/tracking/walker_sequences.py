"""Test sequences for tracking: the package's synthetic walker's ground-truth keypoints (exact, known
bones), with noise, and the per-frame error of a result against them."""

from __future__ import annotations

import numpy as np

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
