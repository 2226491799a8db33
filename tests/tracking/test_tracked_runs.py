"""Tracking at the end of whole runs of synthetic captures: a full turn keeps its sides, bones stay put."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.evaluation import evaluate_files
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import read_keypoints
from hullpose.io.skeleton_file import read_skeleton
from hullpose.pipeline import run_capture


@pytest.fixture(scope="module")
def spin(tmp_path_factory):
    """A full turn in 2 s, stepping in place, seen by 8 cameras; tracked and per-frame results."""
    root = tmp_path_factory.mktemp("spin") / "capture"
    syn.write_capture(root, motion="spin", frames=30, fps=15.0, cameras=8, size=(320, 240), rgb=False)
    cap = open_capture(root)
    cap.fps = 15.0
    tracked = run_capture(cap, root.parent / "tracked", workers=1)
    per_frame = run_capture(cap, root.parent / "per_frame", workers=1, track=False)
    return root, tracked, per_frame


def test_a_full_turn_keeps_its_sides(spin):
    root, run, _ = spin
    ev = evaluate_files(root.parent / "tracked" / "keypoints3d.json", root / "gt" / "keypoints3d.json")
    assert ev.swapped == 0.0 and ev.presence == 1.0 and ev.over_100 == 0.0
    assert ev.mpjpe_mm < 45.0
    assert run.tracked is not None and run.tracked.reinitialised == []


def test_tracking_keeps_the_bones_and_cuts_the_jitter(spin):
    root, _, _ = spin
    gt = root / "gt" / "keypoints3d.json"
    tracked = evaluate_files(root.parent / "tracked" / "keypoints3d.json", gt)
    per_frame = evaluate_files(root.parent / "per_frame" / "keypoints3d.json", gt)
    assert tracked.bone_spread_mm < 0.01 < 10.0 < per_frame.bone_spread_mm
    assert tracked.accel_mm < 0.9 * per_frame.accel_mm


def test_skeleton_file_gives_back_the_keypoints(spin):
    root, _, _ = spin
    motion, meta = read_skeleton(root.parent / "tracked" / "skeleton.json")
    frames, kp, _ = read_keypoints(root.parent / "tracked" / "keypoints3d.json")
    assert list(motion.frames) == frames and meta["fps"] == 15.0
    np.testing.assert_allclose(motion.keypoints(), kp[..., :3], atol=2e-6)  # the file's 6 decimals
    assert not (root.parent / "per_frame" / "skeleton.json").exists()
