"""Fixtures of the export tests (helpers in export_results.py)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from export_results import GAPS, write_result, write_tracked, walk_keypoints

from hullpose.io.skeleton_file import Motion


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
