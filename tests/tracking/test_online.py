"""Online tracking: causal, sides kept, bones measured then held, gaps predicted, lost tracks restarted.
(A full turn is tested with the offline tracker, in ``test_tracking.py``.)

Sequences are the ground-truth keypoints of the package's synthetic walker, with noise and the per-frame
method's typical failures added by hand (as in ``test_tracking.py``).
"""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.body.kinematics import BONE_JOINTS, JOINT_NAMES, bone_lengths_of
from hullpose.io.keypoints import INDEX
from hullpose.tracking import TrackingParams, track
from hullpose.tracking.labels import LABELLINGS
from hullpose.tracking.online import OnlineParams, OnlineTracker, track_online

from walker_sequences import FPS, errors, observed, walk


@pytest.mark.parametrize("lag_s", [0.0, 0.1])
def test_a_frame_s_pose_depends_only_on_the_frames_given_before_it(lag_s):
    truth = walk(50)
    kp = observed(truth, 0.01, seed=1)
    other = kp.copy()
    other[30:, :, :3] += np.random.default_rng(2).normal(scale=0.2, size=(20, 18, 3))  # a different future
    lag = round(lag_s * FPS)
    a = track_online(list(range(50)), kp, FPS, online=OnlineParams(lag_s=lag_s))
    b = track_online(list(range(50)), other, FPS, online=OnlineParams(lag_s=lag_s))
    np.testing.assert_array_equal(a.keypoints[: 30 - lag], b.keypoints[: 30 - lag])
    assert not np.allclose(a.keypoints[30 - lag : 31], b.keypoints[30 - lag : 31])


def test_each_pose_is_given_after_its_lag_and_finish_gives_the_rest():
    truth = walk(12)
    kp = observed(truth, 0.01)
    tracker = OnlineTracker(FPS, online=OnlineParams(lag_s=0.1))  # 3 frames
    given = [[o.frame for o in tracker.update(f, kp[f])] for f in range(12)]
    assert given[:3] == [[], [], []] and given[3:] == [[f] for f in range(9)]
    assert [o.frame for o in tracker.finish()] == [9, 10, 11]
    result = tracker.result()
    assert result.frames == list(range(12)) and result.online_lag_s == 0.1
    assert result.summary()["online"] == {"lag_s": 0.1}


def test_without_a_history_the_same_poses_come_and_memory_stays_bounded():
    """A live session that keeps no history gives the very poses a recording one does, holds only the
    last few given frames whatever its length, and says so when asked for the whole result."""
    truth = walk(90)
    kp = observed(truth, 0.01)
    kp[[20, 50]] = kp[[20, 50]][:, LABELLINGS[1]]  # two frames with the arms swapped
    kept, bounded = OnlineTracker(FPS), OnlineTracker(FPS, history=False)
    for f in range(90):
        a, b = kept.update(f, kp[f]), bounded.update(f, kp[f])
        assert [o.frame for o in a] == [o.frame for o in b]
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x.keypoints, y.keypoints)
        assert len(bounded._out) <= bounded._lag + 1 and not bounded._poses
    assert [o.frame for o in kept.finish()] == [o.frame for o in bounded.finish()] == [87, 88, 89]
    assert len(kept.result().frames) == 90 and set(kept.relabelled) == {20, 50} and not bounded.relabelled
    with pytest.raises(ValueError, match="no history"):
        bounded.result()


@pytest.mark.parametrize("lag_s", [0.0, 0.1])
def test_swapped_labels_are_restored_online(lag_s):
    truth = walk(45)
    kp = observed(truth, 0.01)
    swaps = {5: 1, 6: 1, 12: 2, 20: 3, 27: 4, 33: 1, 40: 7}  # frame -> labelling (row of LABELLINGS)
    for f, lab in swaps.items():
        kp[f] = kp[f][LABELLINGS[lab]]
    result = track_online(list(range(45)), kp, FPS, online=OnlineParams(lag_s=lag_s))
    assert set(result.relabelled) == set(swaps)
    assert errors(result.keypoints, truth).max() < 0.04


@pytest.mark.parametrize("labelling", [1, 2, 7], ids=["arms crossed", "legs crossed", "facing wrong"])
def test_a_track_that_starts_on_the_wrong_sides_comes_back_to_them(labelling):
    truth = walk(45)
    kp = observed(truth, 0.01, seed=3)
    kp[:8] = kp[:8][:, LABELLINGS[labelling]]  # the first frames' sides wrong, the rest right
    result = track_online(list(range(45)), kp, FPS)
    err = errors(result.keypoints, truth)
    assert np.all(err[20:] < 0.04), err.round(3)
    assert all(f < 20 for f in result.relabelled), result.relabelled  # later frames keep their own sides


def test_bones_are_measured_until_they_settle_then_held():
    truth = walk(90)
    kp = observed(truth, 0.015, seed=2)
    rng = np.random.default_rng(3)
    for f in rng.choice(90, size=10, replace=False):  # a hand put on the knee, an elbow thrown off
        kp[f, INDEX["right_hand"], :3] = kp[f, INDEX["right_knee"], :3]
        kp[f, INDEX["left_elbow"], :3] += rng.normal(scale=0.2, size=3)
    result = track_online(list(range(90)), kp, FPS, online=OnlineParams(settle_s=1.0))
    true_lengths = np.median(bone_lengths_of(truth), axis=0)
    got = result.motion.skeleton.lengths
    for j in BONE_JOINTS:
        assert abs(got[j] - true_lengths[j]) < 0.01, JOINT_NAMES[j]
    after = bone_lengths_of(result.keypoints[35:, :, :3])  # settled at 1 s (+ the lag)
    assert after.std(axis=0).max() < 1e-6
    np.testing.assert_allclose(after[0, list(BONE_JOINTS)], got[list(BONE_JOINTS)], atol=1e-6)


def test_online_costs_little_accuracy_against_offline_on_a_noisywalk():
    truth = walk(60)
    kp = observed(truth, 0.02, seed=8)
    offline = errors(track(list(range(60)), kp, FPS).keypoints, truth).mean()
    online = errors(track_online(list(range(60)), kp, FPS).keypoints, truth).mean()
    raw = errors(kp, truth).mean()
    assert online < 0.8 * raw and online < offline + 0.005


def test_a_frame_without_evidence_is_predicted_and_flagged():
    truth = walk(40)
    kp = observed(truth, 0.01, seed=4)
    kp[20:22] = np.nan
    kp[20:22, :, 3] = 0
    result = track_online(list(range(40)), kp, FPS, online=OnlineParams(lag_s=0.0))
    assert result.filled == [20, 21]
    states = dict(zip(result.motion.frames.tolist(), result.motion.states))
    assert [states[f] for f in (19, 20, 21, 22)] == ["tracked", "filled", "filled", "tracked"]
    assert np.all(result.keypoints[20:22, :, 3] == TrackingParams().fitted_confidence)
    predicted = errors(result.keypoints[20:22], truth[20:22])
    held = errors(np.repeat(result.keypoints[19:20], 2, axis=0), truth[20:22])
    assert predicted.max() < 0.08 and predicted.mean() < held.mean()  # the motion carried on, not the last pose held


def test_a_long_gap_starts_afresh_and_gives_what_the_lag_held_back():
    truth = walk(60)
    kp = observed(truth, 0.01, seed=5)
    frames = list(range(20)) + list(range(40, 60))  # 0.67 s without frames: longer than a lost track
    result = track_online(frames, kp[frames], FPS)
    assert result.frames == frames and result.untracked == []
    assert errors(result.keypoints, truth[frames]).max() < 0.04


def test_a_lost_track_starts_again_from_the_evidence_online():
    truth = walk(60)
    kp = observed(truth, 0.01, seed=6)
    rng = np.random.default_rng(7)
    kp[20:45, :, :3] = truth[20:45] + rng.uniform(-0.6, 0.6, size=(25, 18, 3))  # 0.8 s of nonsense
    result = track_online(list(range(60)), kp, FPS)
    assert 1 <= len(result.reinitialised) <= 2 and all(20 + 15 <= f <= 45 for f in result.reinitialised)  # lost after 0.5 s
    err = errors(result.keypoints, truth)
    assert np.median(err[:15]) < 0.02 and np.median(err[52:]) < 0.02


def test_no_pose_until_every_bone_was_seen():
    truth = walk(20)
    kp = observed(truth, 0.01)
    kp[:4, INDEX["left_foot"]] = [np.nan, np.nan, np.nan, 0]
    kp[:4, INDEX["right_foot"]] = [np.nan, np.nan, np.nan, 0]  # no foot bone seen in the first frames
    result = track_online(list(range(20)), kp, FPS, online=OnlineParams(lag_s=0.0))
    assert result.untracked == [0, 1, 2, 3] and list(result.motion.frames) == list(range(4, 20))
    assert np.all(result.keypoints[:4, :, 3] == 0)


def test_the_medial_axis_puts_a_thrown_elbow_back_online():
    truth = walk(30)
    kp = observed(truth, 0.005, seed=9)
    bent = list(range(30))
    kp[bent, INDEX["left_elbow"], :3] += [0.06, 0.0, 0.0]  # an elbow put outside the arm in every frame
    along = np.linspace(0, 1, 25)[:, None]
    medial = []
    for pose in truth:
        bones = [(INDEX["left_shoulder"], INDEX["left_elbow"]), (INDEX["left_elbow"], INDEX["left_hand"])]
        medial.append(np.concatenate([pose[a] + along * (pose[b] - pose[a]) for a, b in bones]))
    online = OnlineParams(lag_s=0.0)
    without = track_online(list(range(30)), kp, FPS, online=online)
    with_axis = track_online(list(range(30)), kp, FPS, online=online, medial=medial)
    err = lambda r: np.linalg.norm(r.keypoints[bent, INDEX["left_elbow"], :3] - truth[bent, INDEX["left_elbow"]], axis=-1)  # noqa: E731
    assert err(without).mean() > 0.04 and err(with_axis).mean() < 0.6 * err(without).mean()  # offline: the same


def test_bad_settings_and_frames_are_refused():
    with pytest.raises(ValueError, match="shorter than the smoothing window"):
        OnlineParams(lag_s=1.0, window_s=1.0)
    with pytest.raises(ValueError, match="counts as lost"):
        OnlineTracker(FPS, TrackingParams(lost_after_s=0.2), OnlineParams(lag_s=0.3))
    tracker = OnlineTracker(FPS, step=2)
    kp = observed(walk(3), 0.0)
    tracker.update(4, kp[0])
    with pytest.raises(ValueError, match="increasing order"):
        tracker.update(4, kp[1])
    with pytest.raises(ValueError, match="step of 2"):
        tracker.update(5, kp[1])
    with pytest.raises(ValueError, match=r"\(18, 4\)"):
        tracker.update(6, kp[1, :, :3])


def test_known_bones_are_held_from_the_first_frame():
    truth = walk(60)
    kp = observed(truth, 0.03, seed=4)
    true_lengths = np.median(bone_lengths_of(truth), axis=0)
    measured = track_online(list(range(60)), kp, FPS)
    known = track_online(list(range(60)), kp, FPS, TrackingParams(bones=tuple(true_lengths)))
    bones = list(BONE_JOINTS)
    spread = lambda r: bone_lengths_of(r.keypoints[:, :, :3])[:, bones].std(axis=0).max()
    assert spread(measured) > 1e-3  # while they settle, measured bones change
    assert spread(known) < 1e-6
    np.testing.assert_allclose(bone_lengths_of(known.keypoints[:1, :, :3])[0, bones], true_lengths[bones], atol=1e-6)
    assert known.summary()["bones"] == "given" and measured.summary()["bones"] == "measured"
