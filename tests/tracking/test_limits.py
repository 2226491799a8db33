"""Anatomical joint limits of the tracked skeleton (:mod:`hullpose.tracking.limits`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hullpose.io.keypoints import INDEX, read_keypoints
from hullpose.tracking import TrackingParams, track
from hullpose.tracking.limits import JointLimits, hold_to_limits
from hullpose.tracking.online import track_online
from tests.tracking.walker_sequences import FPS, observed, walk

DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"


def _angle(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(F,) degrees between the vectors a and b (F, 3)."""
    cos = (a * b).sum(axis=-1) / np.linalg.norm(a, axis=-1) / np.linalg.norm(b, axis=-1)
    return np.degrees(np.arccos(np.clip(cos, -1, 1)))


def _at(pose: np.ndarray, *names: str) -> list[np.ndarray]:
    return [pose[:, INDEX[n]] for n in names]


def _folded_leg() -> np.ndarray:
    """One frame of the walker with its left shank folded onto its thigh (5° at the knee)."""
    pose = walk(1)
    hip, knee, ankle, foot = _at(pose, "left_hip", "left_knee", "left_ankle", "left_foot")
    thigh = hip - knee
    turn = np.cross(thigh[0], ankle[0] - knee[0])
    turn /= np.linalg.norm(turn)
    along = thigh[0] / np.linalg.norm(thigh[0])
    shank = np.linalg.norm(ankle[0] - knee[0])
    new_ankle = knee[0] + shank * (np.cos(np.radians(5)) * along + np.sin(np.radians(5)) * np.cross(turn, along))
    pose[0, INDEX["left_foot"]] = new_ankle + (foot[0] - ankle[0])
    pose[0, INDEX["left_ankle"]] = new_ankle
    return pose


def test_a_knee_folded_past_full_flexion_is_unfolded_with_its_foot():
    pose = _folded_leg()
    held, moved = hold_to_limits(pose)
    hip, knee, ankle, foot = _at(held, "left_hip", "left_knee", "left_ankle", "left_foot")
    assert _angle(hip - knee, ankle - knee)[0] == pytest.approx(JointLimits().knee_min_deg, abs=1e-6)
    for name in ("left_hip", "left_knee"):
        np.testing.assert_array_equal(held[0, INDEX[name]], pose[0, INDEX[name]])
    b_ankle, b_foot = _at(pose, "left_ankle", "left_foot")
    assert np.linalg.norm(ankle - knee) == pytest.approx(np.linalg.norm(b_ankle - knee))  # the shank keeps its length
    assert np.linalg.norm(foot - ankle) == pytest.approx(np.linalg.norm(b_foot - b_ankle))  # the foot turns with it
    assert set(np.flatnonzero(moved[0])) == {INDEX["left_ankle"], INDEX["left_foot"]}


def test_an_elbow_folded_too_far_and_a_foot_folded_onto_the_shin_are_turned_to_their_bounds():
    pose = walk(1)
    shoulder, elbow, hand = _at(pose, "right_shoulder", "right_elbow", "right_hand")
    pose[0, INDEX["right_hand"]] = elbow[0] + np.linalg.norm(hand[0] - elbow[0]) * (shoulder[0] - elbow[0]) / np.linalg.norm(shoulder[0] - elbow[0]) + [0.0, 0.01, 0.0]
    knee, ankle, foot = _at(pose, "left_knee", "left_ankle", "left_foot")
    pose[0, INDEX["left_foot"]] = ankle[0] + np.linalg.norm(foot[0] - ankle[0]) * (knee[0] - ankle[0]) / np.linalg.norm(knee[0] - ankle[0]) + [0.01, 0.0, 0.0]
    held, moved = hold_to_limits(pose)
    s, e, h = _at(held, "right_shoulder", "right_elbow", "right_hand")
    assert _angle(s - e, h - e)[0] == pytest.approx(JointLimits().elbow_min_deg, abs=1e-6)
    k, a, f = _at(held, "left_knee", "left_ankle", "left_foot")
    assert _angle(a - k, f - a)[0] == pytest.approx(JointLimits().ankle_max_deg, abs=1e-6)
    assert np.linalg.norm(f - a) == pytest.approx(np.linalg.norm(pose[0, INDEX["left_foot"]] - ankle[0]))
    assert set(np.flatnonzero(moved[0])) == {INDEX["right_hand"], INDEX["left_foot"]}


def test_poses_within_the_ranges_and_missing_keypoints_are_left_alone():
    pose = walk(30)
    held, moved = hold_to_limits(pose)
    np.testing.assert_array_equal(held, pose)
    assert not moved.any()
    gappy = _folded_leg()
    gappy[0, INDEX["left_knee"]] = np.nan
    held, moved = hold_to_limits(gappy)
    np.testing.assert_array_equal(np.isnan(held), np.isnan(gappy))
    assert not moved[0, [INDEX["left_ankle"], INDEX["left_foot"]]].any()  # no knee: no fold to measure


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="ankle_max_deg"):
        JointLimits(ankle_max_deg=0.0)


@pytest.mark.skipif(not DATA.is_dir(), reason=f"shared data not found at {DATA}")
def test_the_shared_ground_truth_lies_within_the_ranges():
    """The limits are anatomical: no frame of any real motion clip behind the shared captures crosses one."""
    for gt in sorted(DATA.glob("*/gt/keypoints3d.json")):
        _, points, _ = read_keypoints(gt)
        _, moved = hold_to_limits(points[..., :3])
        assert not moved.any(), gt.parent.parent.name


@pytest.mark.parametrize("tracker", [track, track_online], ids=["offline", "online"])
def test_tracking_holds_the_poses_to_the_ranges(tracker):
    """A walk whose left foot evidence folds onto the shin for a stretch: the tracked feet stay within the
    ankle's range, offline and online, and without limits they do not."""
    truth = walk(40)
    kp = observed(truth, 0.005)
    knee, ankle, foot = (INDEX[n] for n in ("left_knee", "left_ankle", "left_foot"))
    for f in range(15, 25):  # the foot's evidence on the shin, a stretch too long to be an outlier
        up = (kp[f, knee, :3] - kp[f, ankle, :3]) / np.linalg.norm(kp[f, knee, :3] - kp[f, ankle, :3])
        kp[f, foot, :3] = kp[f, ankle, :3] + np.linalg.norm(truth[f, foot] - truth[f, ankle]) * up
    held = tracker(list(range(40)), kp, FPS).keypoints[..., :3]
    loose = tracker(list(range(40)), kp, FPS, TrackingParams(limits=None)).keypoints[..., :3]
    held, loose = held[np.isfinite(held).all(axis=(1, 2))], loose[np.isfinite(loose).all(axis=(1, 2))]
    limit = JointLimits().ankle_max_deg + 1e-6
    assert (_angle(held[:, ankle] - held[:, knee], held[:, foot] - held[:, ankle]) <= limit).all()
    assert (_angle(loose[:, ankle] - loose[:, knee], loose[:, foot] - loose[:, ankle]) > limit).any()
