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

from hullpose.evaluation import evaluate_arrays
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import read_keypoints
from hullpose.pipeline import Reconstructor
from hullpose.tracking import track

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"

pytestmark = pytest.mark.skipif(not (DATA / "squat").is_dir(), reason=f"shared data not found at {DATA}")


def test_the_deep_squat_is_tracked_within_its_target():
    cap = open_capture(DATA / "squat")
    rec = Reconstructor(cap)
    results = [rec.keypoints(f) for f in cap.frames]
    per_frame = np.stack([r.keypoints for r in results])
    tracked = track(cap.frames, per_frame, 24.0, medial=[r.medial for r in results]).keypoints
    frames, gt, _ = read_keypoints(DATA / "squat" / "gt" / "keypoints3d.json")
    gt = gt[[list(frames).index(f) for f in cap.frames]]
    before, after = evaluate_arrays(per_frame, gt), evaluate_arrays(tracked, gt)
    assert before.over_100 > 0.05  # the stretch the tracking must repair is there
    assert after.mpjpe_mm <= 25.0, f"tracked MPJPE {after.mpjpe_mm:.1f} mm"
    assert after.over_100 == 0 and after.presence == 1.0 and after.swapped == 0
    assert after.bone_spread_mm < 2.0


@pytest.mark.skipif(not (DATA / "kick").is_dir(), reason=f"shared data not found at {DATA}")
def test_kick_seen_by_six_cameras_has_no_frame_over_100_mm():
    """Six of kick's eight cameras (two opposite ones left out): the per-frame method takes the fists of
    the guard for the head in five of the first nine frames, and the track must not follow them (it did
    at full confidence: 5 % of frames over 100 mm; `benchmarks/bench_subsets.py`)."""
    names = [c.name for c in open_capture(DATA / "kick").cameras]
    cap = open_capture(DATA / "kick", exclude=(names[0], names[4]))
    rec = Reconstructor(cap)
    results = [rec.keypoints(f) for f in cap.frames]
    per_frame = np.stack([r.keypoints for r in results])
    assert sum(any("head ambiguous" in n for n in r.notes) for r in results[:10]) >= 3
    tracked = track(cap.frames, per_frame, None, medial=[r.medial for r in results], hulls=[r.hull for r in results]).keypoints
    frames, gt, _ = read_keypoints(DATA / "kick" / "gt" / "keypoints3d.json")
    gt = gt[[list(frames).index(f) for f in cap.frames]]
    before, after = evaluate_arrays(per_frame, gt), evaluate_arrays(tracked, gt)
    assert before.over_100 > 0.05
    assert after.over_100 == 0 and after.swapped == 0, f"{100 * after.over_100:.1f} % of frames over 100 mm"
    assert after.mpjpe_mm < 40.0, f"tracked MPJPE {after.mpjpe_mm:.1f} mm"


@pytest.mark.skipif(not (DATA / "kick").is_dir(), reason=f"shared data not found at {DATA}")
def test_kick_on_four_cameras_has_the_arms_swapped_back_at_its_end():
    """Four of kick's cameras, every other one (the high ring): the per-frame method swaps the arms in the
    last six frames, where a swapped run has one jump to weigh against relabelling each of its frames.
    At a swap cost of 2 % of the body's size the track kept them (11.7 % of frames over 100 mm)."""
    names = [c.name for c in open_capture(DATA / "kick").cameras]
    cap = open_capture(DATA / "kick", exclude=tuple(names[0::2]))
    rec = Reconstructor(cap)
    results = [rec.keypoints(f) for f in cap.frames]
    result = track(cap.frames, np.stack([r.keypoints for r in results]), None, medial=[r.medial for r in results], hulls=[r.hull for r in results])
    assert all(result.relabelled.get(f) == "arms swapped" for f in cap.frames[-6:]), result.relabelled
    frames, gt, _ = read_keypoints(DATA / "kick" / "gt" / "keypoints3d.json")
    after = evaluate_arrays(result.keypoints, gt[[list(frames).index(f) for f in cap.frames]])
    assert after.over_100 == 0 and after.swapped == 0, f"{100 * after.over_100:.1f} % of frames over 100 mm"
    assert after.mpjpe_mm < 50.0, f"tracked MPJPE {after.mpjpe_mm:.1f} mm"
