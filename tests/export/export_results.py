"""Result folders to export: a synthetic walk's exact keypoints (rigid bones), with and without skeleton.json."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.body.kinematics import Skeleton, bone_lengths_of, inverse_kinematics
from hullpose.io.keypoints import INDEX, write_keypoints
from hullpose.io.skeleton_file import Motion, write_skeleton

FPS = 30.0
FRAMES = list(range(10, 22))
#: (frame row, keypoint) made missing in the gappy result.
GAPS = ((2, INDEX["left_hand"]), (3, INDEX["left_hand"]), (5, INDEX["right_knee"]), (0, INDEX["head"]))


def walk_keypoints() -> np.ndarray:
    """(F, 18, 3) the synthetic walk's keypoints, metres, +z up."""
    return np.array([syn.pose_keypoints(syn.motion_pose("walk", f, FPS))[:, :3] for f in FRAMES])


def write_result(out: Path, points: np.ndarray, gaps=()) -> np.ndarray:
    """keypoints3d.json of ``points`` with confidence 0.9 and the ``gaps`` missing; returns the (F, 18, 4) array."""
    out.mkdir(parents=True, exist_ok=True)
    kp = np.concatenate([points, np.full(points.shape[:2] + (1,), 0.9)], axis=-1)
    for row, k in gaps:
        kp[row, k] = [np.nan, np.nan, np.nan, 0.0]
    write_keypoints(out / "keypoints3d.json", FRAMES, kp, fps=FPS)
    return kp


def write_tracked(out: Path, points: np.ndarray) -> Motion:
    """skeleton.json of ``points`` (median bone lengths, inverse kinematics), as the tracker would write it."""
    skeleton = Skeleton(np.median(bone_lengths_of(points), axis=0))
    motion = Motion(skeleton, np.array(FRAMES), *inverse_kinematics(points), ("tracked",) * len(FRAMES))
    write_skeleton(out / "skeleton.json", motion, fps=FPS)
    return motion


# --- fixtures (imported by the test modules: a conftest.py here would shadow tests/conftest.py's module name) ---
@pytest.fixture(scope="session")
def walk_points() -> np.ndarray:
    return walk_keypoints()


@pytest.fixture
def tracked_result(tmp_path, walk_points) -> tuple[Path, Motion]:
    """A result folder with keypoints3d.json and skeleton.json, no gaps."""
    out = tmp_path / "tracked"
    write_result(out, walk_points)
    return out, write_tracked(out, walk_points)


@pytest.fixture
def gappy_result(tmp_path, walk_points) -> tuple[Path, np.ndarray]:
    """A result folder with keypoints3d.json only (a --no-track run), some keypoints missing."""
    out = tmp_path / "gappy"
    return out, write_result(out, walk_points, GAPS)
