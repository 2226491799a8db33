"""Tracking on whole shared captures (regression guards): the deep squat, whose per-frame method takes a
hand by the knee for a foot for a stretch of frames (10 % of its frames over 100 mm per frame), and kick
seen by six and by four of its cameras.

Tracked, squat must stay within its target (MPJPE 25 mm, no frame over 100 mm, presence 100 %, constant
bones); the README's tracking table has the measured numbers. Skipped without ../shared/data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hullpose.evaluation import evaluate_arrays, ground_truth_of
from hullpose.io.capture import open_capture
from hullpose.pipeline import Reconstructor
from hullpose.tracking import track

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def needs(name: str) -> pytest.MarkDecorator:
    """Skip a test when shared capture ``name`` is not there."""
    return pytest.mark.skipif(not (DATA / name).is_dir(), reason=f"shared data not found at {DATA / name}")


def reconstructed(name: str, exclude: tuple[str, ...] = ()) -> tuple[list[int], list, np.ndarray]:
    """Every frame of shared capture ``name`` without the cameras ``exclude``: its frames, their per-frame
    results and the ground truth's keypoints in them."""
    cap = open_capture(DATA / name, exclude=exclude)
    rec = Reconstructor(cap)
    return cap.frames, [rec.keypoints(f) for f in cap.frames], ground_truth_of(DATA / name, cap.frames)


def camera_names(name: str) -> list[str]:
    """The cameras of shared capture ``name``, in its calibration's order."""
    return [c.name for c in open_capture(DATA / name).cameras]


@needs("squat")
def test_the_deep_squat_is_tracked_within_its_target():
    frames, results, gt = reconstructed("squat")
    per_frame = np.stack([r.keypoints for r in results])
    tracked = track(frames, per_frame, 24.0, medial=[r.medial for r in results]).keypoints
    before, after = evaluate_arrays(per_frame, gt), evaluate_arrays(tracked, gt)
    assert before.over_100 > 0.05  # the stretch the tracking must repair is there
    assert after.mpjpe_mm <= 25.0, f"tracked MPJPE {after.mpjpe_mm:.1f} mm"
    assert after.over_100 == 0 and after.presence == 1.0 and after.swapped == 0
    assert after.bone_spread_mm < 2.0


@needs("kick")
def test_kick_seen_by_six_cameras_has_no_frame_over_100_mm():
    """Six of kick's eight cameras (two opposite ones left out): the per-frame method takes the fists of
    the guard for the head in five of the first nine frames, and the track must not follow them (it did
    at full confidence: 5 % of frames over 100 mm; `benchmarks/bench_subsets.py`)."""
    names = camera_names("kick")
    frames, results, gt = reconstructed("kick", exclude=(names[0], names[4]))
    per_frame = np.stack([r.keypoints for r in results])
    assert sum(any("head ambiguous" in n for n in r.notes) for r in results[:10]) >= 3
    tracked = track(frames, per_frame, None, medial=[r.medial for r in results], hulls=[r.hull for r in results]).keypoints
    before, after = evaluate_arrays(per_frame, gt), evaluate_arrays(tracked, gt)
    assert before.over_100 > 0.05
    assert after.over_100 == 0 and after.swapped == 0, f"{100 * after.over_100:.1f} % of frames over 100 mm"
    assert after.mpjpe_mm < 40.0, f"tracked MPJPE {after.mpjpe_mm:.1f} mm"


@needs("kick")
def test_kick_on_four_cameras_has_the_arms_swapped_back_at_its_end():
    """Four of kick's cameras, every other one (the high ring): the per-frame method swaps the arms in the
    last six frames, where a swapped run has one jump to weigh against relabelling each of its frames.
    At a swap cost of 2 % of the body's size the track kept them (11.7 % of frames over 100 mm)."""
    frames, results, gt = reconstructed("kick", exclude=tuple(camera_names("kick")[0::2]))
    result = track(frames, np.stack([r.keypoints for r in results]), None, medial=[r.medial for r in results], hulls=[r.hull for r in results])
    assert all(result.relabelled.get(f) == "arms swapped" for f in frames[-6:]), result.relabelled
    after = evaluate_arrays(result.keypoints, gt)
    assert after.over_100 == 0 and after.swapped == 0, f"{100 * after.over_100:.1f} % of frames over 100 mm"
    assert after.mpjpe_mm < 50.0, f"tracked MPJPE {after.mpjpe_mm:.1f} mm"
