"""Accuracy of the whole per-frame pipeline on a few frames of the shared captures (regression guard).

Each case is a frame where an earlier version of a registration rule went wrong:

* wave_video: loops of the hull near the chest, where cutting the loop's shortest branch instead of its
  thinnest routed the trunk through a detour (stature 2.2 m, hips half a metre off);
* kick 30: a split toe of the raised foot taken as the second hand;
* raise_hands_rgb 9, wave_video 12, 33: hands level with the head, or a ridge on the torso, taken as the head;
* dance_noisy 0, 18, 40: ragged masks carved slots into the hull (110-340 mm before their closing).

The bounds are loose (the README's table has the measured numbers); they fail when a rule breaks, not
when a joint moves by a centimetre. Skipped without ../shared/data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hullpose.io.capture import open_capture
from hullpose.io.keypoints import INDEX, read_keypoints
from hullpose.pipeline import Reconstructor

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared data not found at {DATA}")

CASES = [("walk", 0), ("walk", 30), ("wave_video", 3), ("wave_video", 9), ("wave_video", 12), ("wave_video", 30), ("wave_video", 33), ("kick", 30), ("raise_hands_rgb", 9), ("run_4cam", 0)]
CASES += [("dance_noisy", 0), ("dance_noisy", 18), ("dance_noisy", 40)]


@pytest.fixture(scope="module")
def reconstructors():
    return {}


def _frame(reconstructors, name: str, frame: int):
    if name not in reconstructors:
        reconstructors[name] = Reconstructor(open_capture(DATA / name))
    result = reconstructors[name].keypoints(frame)
    frames, gt, _ = read_keypoints(DATA / name / "gt" / "keypoints3d.json")
    return result, gt[list(frames).index(frame)]


@pytest.mark.parametrize("name,frame", CASES)
def test_frame_is_registered_within_bounds(reconstructors, name, frame):
    result, gt = _frame(reconstructors, name, frame)
    assert result.status == "ok", result.reason
    err = np.linalg.norm(result.keypoints[:, :3] - gt[:, :3], axis=1) * 1000  # metres -> mm
    assert err.mean() < 80, f"MPJPE {err.mean():.0f} mm"
    for part in ("head", "left_hand", "right_hand", "left_foot", "right_foot", "pelvis"):
        assert err[INDEX[part]] < 200, f"{part}: {err[INDEX[part]]:.0f} mm"  # a wrong end is 300+ mm off


def test_only_ragged_masks_are_closed(reconstructors):
    noisy, _ = _frame(reconstructors, "dance_noisy", 0)
    clean, _ = _frame(reconstructors, "walk", 0)
    assert any(n.startswith("ragged silhouettes closed") for n in noisy.notes)
    assert not any(n.startswith("ragged") for n in clean.notes)


@pytest.mark.parametrize("name,frame", [("wave_video", 4), ("wave_video", 36), ("raise_hands_rgb", 25)])
def test_shoulders_are_not_pulled_forward_by_raised_arms(reconstructors, name, frame):
    """Arms raised before the body cross the shoulders' section: measured 48-60 mm off when their points
    counted, 14-34 mm with the upper arms left out."""
    result, gt = _frame(reconstructors, name, frame)
    for side in ("left_shoulder", "right_shoulder"):
        err = np.linalg.norm(result.keypoints[INDEX[side], :3] - gt[INDEX[side], :3]) * 1000
        assert err < 42, f"{side}: {err:.0f} mm"


@pytest.mark.parametrize("name,frame", [("walk_left_6cam_distorted", 0), ("walk_left_6cam_distorted", 24), ("kick", 52)])
def test_the_neck_is_not_at_an_end_of_its_flat_stretch(reconstructors, name, frame):
    """Where the neck's radius is flat, its thinnest voxel lay 21-26 mm from the ground truth's height,
    at the stretch's upper or lower end; the stretch's middle is 0-14 mm from it."""
    result, gt = _frame(reconstructors, name, frame)
    dz = (result.keypoints[INDEX["neck"], 2] - gt[INDEX["neck"], 2]) * 1000
    assert abs(dz) < 18, f"neck {dz:+.0f} mm in height"
