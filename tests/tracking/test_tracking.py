"""Tracking: side labels restored, bones measured once, gaps filled, turns followed, lost tracks restarted.

Sequences are the ground-truth keypoints of the package's synthetic walker (exact, known bones), with
noise and the per-frame method's typical failures added by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.body.kinematics import BONE_JOINTS, JOINT_INDEX, JOINT_NAMES, Skeleton, bone_lengths_of, forward_kinematics, inverse_kinematics, joint_keypoints
from hullpose.io.keypoints import INDEX, MIRROR
from hullpose.tracking import TrackingError, TrackingParams, track
from hullpose.tracking.bones import hold_to_lengths, length_outliers, sequence_lengths
from hullpose.tracking.labels import LABELLINGS
from hullpose.tracking.medial_fit import middle_joint_circle
from hullpose.tracking.online import track_online
from hullpose.tracking.smoothing import penalty_for_cutoff, whittaker

from walker_sequences import FPS, errors, guard, kicked, observed, walk

#: The arms' branches, which the per-frame model sides on their own: elbows and hands.
ARMS = [INDEX[f"{side}_{part}"] for side in ("left", "right") for part in ("elbow", "hand")]


def test_swapped_labels_are_restored():
    truth = walk(45)
    kp = observed(truth, 0.01)
    swaps = {5: 1, 6: 1, 12: 2, 20: 3, 27: 4, 33: 1, 40: 7}  # frame -> labelling (row of LABELLINGS)
    for f, lab in swaps.items():
        kp[f] = kp[f][LABELLINGS[lab]]
    result = track(list(range(45)), kp, FPS)
    assert set(result.relabelled) == set(swaps)
    assert errors(result.keypoints, truth).max() < 0.03
    untouched = track(list(range(45)), observed(truth, 0.01), FPS)
    assert untouched.relabelled == {}


def test_arms_swapped_at_the_end_of_a_sequence_are_swapped_back():
    """A run of swapped frames at a sequence's end has one jump to weigh against relabelling every frame
    of it, where a run in the middle has two: the swap cost must leave a few frames' run worth mending.
    Four frames' arms swapped at a walk's end stayed swapped at the old cost under each of ten noise
    seeds (measured); three of them are run here."""
    truth = walk(45)
    for seed in range(3):
        kp = observed(truth, 0.01, seed=seed)
        kp[-4:, ARMS] = kp[-4:][:, [MIRROR[k] for k in ARMS]]
        result = track(list(range(45)), kp, FPS)
        assert result.relabelled == {f: "arms swapped" for f in range(41, 45)}
        assert errors(result.keypoints, truth).max() < 0.03


def test_each_labelling_swaps_what_its_name_says():
    from hullpose.tracking.labels import LABELLING_NAMES

    swapped = [{n.split("_")[1] for n, k in zip(INDEX, order) if INDEX[n] != k} for order in LABELLINGS]
    arms, legs, trunk = {"elbow", "hand"}, {"knee", "ankle", "foot"}, {"shoulder", "hip"}
    assert dict(zip(LABELLING_NAMES, swapped)) == {
        "as found": set(),
        "arms swapped": arms,
        "legs swapped": legs,
        "arms and legs swapped": arms | legs,
        "shoulders and hips swapped": trunk,
        "arms and shoulders and hips swapped": arms | trunk,
        "legs and shoulders and hips swapped": legs | trunk,
        "all sides swapped": arms | legs | trunk,
    }
    for i in range(8):
        for j in range(8):
            np.testing.assert_array_equal(LABELLINGS[i][LABELLINGS[i ^ j]], LABELLINGS[j])


def test_arms_crossed_over_a_still_trunk_are_uncrossed():
    """The per-frame model assigns each arm's branch to a side on its own: a guard or crossed arms swap
    the elbows and hands but not the shoulders, which come from the trunk. That is restored without
    moving the shoulders."""
    truth = walk(30)
    kp = observed(truth, 0.01, seed=8)
    kp[10:14, ARMS] = kp[10:14][:, [MIRROR[k] for k in ARMS]]
    result = track(list(range(30)), kp, FPS)
    assert set(result.relabelled) == {10, 11, 12, 13} and set(result.relabelled.values()) == {"arms swapped"}
    assert errors(result.keypoints, truth).max() < 0.03


@pytest.mark.parametrize("tracker, worst", [(track, 0.03), (track_online, 0.04)], ids=["offline", "online"])
def test_a_turning_body_keeps_its_sides(tracker, worst):
    truth = walk(60, turn_deg=360.0)  # a full turn in 2 s while walking
    kp = observed(truth, 0.01, seed=1)
    kp[25] = kp[25][LABELLINGS[7]]  # one frame mid-turn with every side swapped
    result = tracker(list(range(60)), kp, FPS)
    assert list(result.relabelled) == [25]
    err = errors(result.keypoints, truth)
    mirrored = errors(result.keypoints[:, list(MIRROR)], truth)
    assert err.max() < worst and np.all(mirrored > err)


def test_bone_lengths_come_out_within_a_centimetre_despite_outliers():
    truth = walk(60)
    kp = observed(truth, 0.015, seed=2)
    rng = np.random.default_rng(3)
    for f in rng.choice(60, size=8, replace=False):  # a hand put on the knee, an elbow thrown off
        kp[f, INDEX["right_hand"], :3] = kp[f, INDEX["right_knee"], :3]
        kp[f, INDEX["left_elbow"], :3] += rng.normal(scale=0.2, size=3)
    result = track(list(range(60)), kp, FPS)
    true_lengths = np.median(bone_lengths_of(truth), axis=0)
    got = result.motion.skeleton.lengths
    for j in BONE_JOINTS:
        assert abs(got[j] - true_lengths[j]) < 0.01, JOINT_NAMES[j]
    spread = bone_lengths_of(result.keypoints[..., :3]).std(axis=0)
    assert spread.max() < 1e-4  # one skeleton: every frame has the same bones
    assert errors(result.keypoints, truth).max() < 0.05


def _arms_folding_into_a_guard(truth: np.ndarray, folded: np.ndarray, cut: float) -> np.ndarray:
    """``truth`` (F, K, 3) with both arms bent to 60 degrees in the ``folded`` frames and their elbows put
    ``cut`` metres inside the bend, towards the hand, as a skeleton's corner lies; straight elsewhere."""
    from scipy.spatial.transform import Rotation

    out = truth.copy()
    for side in ("left", "right"):
        shoulder, elbow, hand = (INDEX[f"{side}_{n}"] for n in ("shoulder", "elbow", "hand"))
        for f in np.flatnonzero(folded):
            upper = out[f, elbow] - out[f, shoulder]
            along = upper / np.linalg.norm(upper) * np.linalg.norm(out[f, hand] - out[f, elbow])  # the forearm held straight
            axis = np.cross(upper, [0.0, 0.0, 1.0])
            out[f, hand] = out[f, elbow] + Rotation.from_rotvec(axis / np.linalg.norm(axis) * np.radians(120)).apply(along)
            inward = (out[f, shoulder] + out[f, hand]) / 2 - out[f, elbow]
            out[f, elbow] += cut * inward / np.linalg.norm(inward)
    return out


def test_a_limbs_bones_are_measured_where_it_is_straight():
    """Folded arms whose elbows lie inside the bend make both arm bones short; the straight frames give
    them right. With too few straight frames, every frame counts."""
    truth = walk(40)
    lengths = sequence_lengths(truth)
    upper, forearm = (JOINT_INDEX[n] for n in ("left_elbow", "left_hand"))
    folded = np.arange(40) < 24  # a guard for most of the sequence
    guard = _arms_folding_into_a_guard(truth, folded, cut=0.03)
    got = sequence_lengths(guard)
    assert abs(got[upper] - lengths[upper]) < 0.003 and abs(got[forearm] - lengths[forearm]) < 0.003
    all_frames = np.median(bone_lengths_of(guard), axis=0)
    assert all_frames[upper] < lengths[upper] - 0.01 and all_frames[forearm] < lengths[forearm] - 0.01
    nearly_always = _arms_folding_into_a_guard(truth, np.arange(40) < 38, cut=0.03)  # 2 straight frames of 40
    np.testing.assert_allclose(sequence_lengths(nearly_always)[[upper, forearm]], np.median(bone_lengths_of(nearly_always), axis=0)[[upper, forearm]], atol=0.003)


def test_a_pelvis_that_leaves_the_trunk_for_several_frames_is_not_followed():
    """A deep squat on noisy masks: the per-frame pelvis and hips, extrapolated from folded thighs, sit
    15 cm too high for 7 frames under a right chest. The trunk's bone says one of its ends is wrong;
    the pelvis and its hips are then weak evidence, and the track keeps them on the body."""
    truth = walk(40)
    kp = observed(truth, 0.01, seed=9)
    hips = [INDEX["pelvis"], INDEX["left_hip"], INDEX["right_hip"]]
    kp[15:22, hips, 2] += 0.15
    result = track(list(range(40)), kp, FPS)
    pelvis_err = np.linalg.norm(result.keypoints[15:22, INDEX["pelvis"], :3] - truth[15:22, INDEX["pelvis"]], axis=-1)
    assert pelvis_err.max() < 0.03, pelvis_err.round(3)  # 1.4 cm; it had followed them to 8.8 cm
    assert np.all(result.keypoints[15:22, hips, 3] < 0.9)  # taken from the fit, not from that evidence


def test_missing_frames_between_tracked_ones_are_filled_and_flagged():
    truth = walk(40)
    kp = observed(truth, 0.01, seed=4)
    kp[10:13] = np.nan
    kp[10:13, :, 3] = 0
    kp[20, INDEX["left_hand"]] = [np.nan, np.nan, np.nan, 0]  # one keypoint missing
    result = track(list(range(40)), kp, FPS)
    assert result.filled == [10, 11, 12]
    states = dict(zip(result.motion.frames.tolist(), result.motion.states))
    assert [states[f] for f in (9, 10, 11, 12, 13)] == ["tracked", "filled", "filled", "filled", "tracked"]
    assert np.all(result.keypoints[10:13, :, 3] == TrackingParams().fitted_confidence)
    assert result.keypoints[20, INDEX["left_hand"], 3] == TrackingParams().fitted_confidence
    assert result.keypoints[21, INDEX["left_hand"], 3] == pytest.approx(0.9)
    assert errors(result.keypoints[10:13], truth[10:13]).max() < 0.04


def test_no_pose_before_the_first_evidence():
    truth = walk(20)
    kp = observed(truth, 0.01)
    kp[:3] = np.nan
    kp[:3, :, 3] = 0
    result = track(list(range(20)), kp, FPS)
    assert result.untracked == [0, 1, 2] and list(result.motion.frames) == list(range(3, 20))
    assert np.all(np.isnan(result.keypoints[:3, :, :3])) and np.all(result.keypoints[:3, :, 3] == 0)


def test_a_jump_in_the_evidence_is_followed():
    truth = walk(60)
    truth[30:] += [0.0, 1.5, 0.0]  # the evidence jumps 1.5 m and stays there
    result = track(list(range(60)), observed(truth, 0.01, seed=5), FPS)
    err = errors(result.keypoints, truth)
    assert np.median(err[:25]) < 0.02 and np.median(err[36:]) < 0.02  # back on the evidence within 0.2 s


@pytest.mark.parametrize("tracker", [track, track_online], ids=["offline", "online"])
def test_a_kicked_foot_is_not_cut_short(tracker):
    """A foot at a kick's peak moves 34 cm a frame (the shared kick's reaches 30); smoothed in the room it
    was taken for an outlier and cut 10 cm short (12.8 online). Smoothed as its offset from the ankle,
    it keeps up."""
    truth = kicked(40, peak=20, width=3.0)
    result = tracker(list(range(40)), observed(truth, 0.01, seed=4), FPS)
    foot = np.linalg.norm(result.keypoints[:, INDEX["right_foot"], :3] - truth[:, INDEX["right_foot"]], axis=-1)
    assert foot.max() < 0.065, foot.max().round(3)  # 4.0 cm offline, 5.3 online


@pytest.mark.parametrize("tracker, worst", [(track, 0.06), (track_online, 0.075)], ids=["offline", "online"])
def test_a_hand_taken_for_the_other_is_not_followed(tracker, worst):
    """In a guard the per-frame method can lose an arm and find both hand ends on the other: for 4 frames
    the left hand's evidence sits on its forearm and the right hand's where the left hand is, with a
    right elbow that makes its bones the right length. The right hand's evidence lies on the left
    hand's track where the left hand's own was rejected, so it is the left hand's, and the right hand
    is bridged from its neighbours (it had followed to 11.5 cm off, offline and online)."""
    truth = guard(30)
    kp = observed(truth, 0.01, seed=5)
    right_hand, right_elbow, right_shoulder = INDEX["right_hand"], INDEX["right_elbow"], INDEX["right_shoulder"]
    left_hand, left_elbow = INDEX["left_hand"], INDEX["left_elbow"]
    upper = np.linalg.norm(truth[0, right_elbow] - truth[0, right_shoulder])
    lower = np.linalg.norm(truth[0, right_hand] - truth[0, right_elbow])
    for f in range(10, 14):
        kp[f, right_hand, :3] = truth[f, left_hand] + [0.005, 0.0, 0.0]
        circle = middle_joint_circle(truth[f, right_shoulder], truth[f, left_hand], upper, lower)
        kp[f, right_elbow, :3] = circle[np.argmax(circle[:, 1])]  # the most forward elbow that reaches it
        kp[f, left_hand, :3] = 0.5 * (truth[f, left_hand] + truth[f, left_elbow])
    result = tracker(list(range(30)), kp, FPS)
    hand = np.linalg.norm(result.keypoints[10:14, right_hand, :3] - truth[10:14, right_hand], axis=-1)
    assert hand.max() < worst, hand.round(3)  # 5.2 cm offline, 6.8 online
    assert np.all(result.keypoints[10:14, right_hand, 3] < 0.9)  # from the fit, not from that evidence


def test_a_lost_track_starts_again_from_the_evidence():
    truth = walk(60)
    kp = observed(truth, 0.01, seed=6)
    rng = np.random.default_rng(7)
    kp[20:45, :, :3] = truth[20:45] + rng.uniform(-0.6, 0.6, size=(25, 18, 3))  # 0.8 s of nonsense
    result = track(list(range(60)), kp, FPS)
    assert len(result.reinitialised) == 1 and 18 <= result.reinitialised[0] <= 22
    states = dict(zip(result.motion.frames.tolist(), result.motion.states))
    assert states[result.reinitialised[0]] == "reinitialised"
    err = errors(result.keypoints, truth)
    assert np.median(err[:15]) < 0.02 and np.median(err[50:]) < 0.02


def test_frames_with_a_step_are_tracked_on_their_own_grid():
    truth = walk(40)[::2]
    result = track(list(range(0, 40, 2)), observed(truth, 0.01), FPS)
    assert list(result.motion.frames) == list(range(0, 40, 2)) and result.filled == []
    assert errors(result.keypoints, truth).max() < 0.03


def test_too_little_evidence_is_a_tracking_error():
    kp = np.zeros((5, 18, 4))
    with pytest.raises(TrackingError):
        track(list(range(5)), kp, FPS)
    one = observed(walk(3), 0.01)
    one[1:] = np.nan
    one[1:, :, 3] = 0
    with pytest.raises(TrackingError, match="fewer than 2 frames"):
        track([0, 1, 2], one, FPS)
    with pytest.raises(ValueError):
        track([0, 2, 1], np.zeros((3, 18, 4)), FPS)


def test_smoothing_response_is_one_half_at_the_cutoff():
    lam = penalty_for_cutoff(6.0, FPS)
    t = np.arange(600) / FPS
    for hz in (1.0, 6.0, 13.0):
        w = 2 * np.pi * hz / FPS
        expected = 1 / (1 + lam * (2 - 2 * np.cos(w)) ** 2)
        y = np.sin(2 * np.pi * hz * t)[:, None]
        out = whittaker(y, np.ones(len(t)), lam)[100:-100, 0]
        assert np.sqrt(2 * np.mean(out**2)) == pytest.approx(expected, abs=0.02), hz
        if hz == 6.0:
            assert expected == pytest.approx(0.5)
        if hz == 1.0:
            assert expected > 0.99  # slow motion passes: no lag, no cut


def test_holding_to_lengths_moves_the_weak_end():
    truth = walk(5)
    lengths = sequence_lengths(truth)
    pose = truth.copy()
    hand, elbow = INDEX["left_hand"], INDEX["left_elbow"]
    pose[:, hand] += [0.0, 0.0, 0.06]  # the forearm 6 cm too long or bent
    weights = np.ones(pose.shape[:2])
    weights[:, elbow] = 0.05  # the elbow's evidence is weak, the hand's strong
    held = hold_to_lengths(pose, weights, lengths)
    np.testing.assert_allclose(np.median(bone_lengths_of(held), axis=0), lengths, atol=1e-3)  # inverse kinematics then makes them exact
    moved_hand = np.linalg.norm(held[:, hand] - pose[:, hand], axis=1)
    moved_elbow = np.linalg.norm(held[:, elbow] - pose[:, elbow], axis=1)
    assert np.all(moved_elbow > 3 * moved_hand)


def test_held_girdles_keep_their_middles_so_inverse_kinematics_leaves_the_limbs_where_they_were_held():
    truth = walk(5)
    lengths = sequence_lengths(truth)
    pose = truth.copy()
    pose[:, INDEX["pelvis"]] += [0.0, -0.02, 0.0]  # the pelvis 2 cm in front of the hips' line
    pose[:, INDEX["chest"]] += [0.0, 0.015, 0.01]  # the chest off the shoulders' line
    weights = np.ones(pose.shape[:2])
    weights[:, [INDEX["pelvis"], INDEX["chest"]]] = 0.2
    held = hold_to_lengths(pose, weights, lengths)
    for left, right, middle in (("left_hip", "right_hip", "pelvis"), ("left_shoulder", "right_shoulder", "chest")):
        np.testing.assert_allclose(held[:, INDEX[middle]], (held[:, INDEX[left]] + held[:, INDEX[right]]) / 2, atol=1e-6)
    again = joint_keypoints(forward_kinematics(Skeleton(lengths), *inverse_kinematics(held))[0])
    np.testing.assert_allclose(again, held, atol=5e-4)  # a hand or an ankle is not carried off by a girdle
    ends = [INDEX[n] for n in ("left_hand", "right_hand", "left_ankle", "right_ankle")]
    assert np.abs(held[:, ends] - truth[:, ends]).max() < 0.006  # the weak middles gave way, not the limbs' ends


def test_a_bone_of_the_wrong_length_makes_both_its_ends_suspect_but_not_the_trunk_or_a_limb_root():
    truth = walk(3)
    lengths = sequence_lengths(truth)
    pose = truth.copy()
    pose[0, INDEX["right_elbow"]] += [0.0, 0.0, 0.15]  # an elbow drawn up into the chest: both arm bones wrong
    pose[1, INDEX["left_hand"]] += [0.0, 0.0, 0.15]  # a hand off its forearm
    pose[2, INDEX["left_shoulder"]] += [0.0, 0.0, 0.15]  # a shoulder off the chest
    out = length_outliers(pose, lengths, 0.05)
    suspect = [{k for k in range(18) if out[f, k]} for f in range(3)]
    assert suspect[0] == {INDEX["right_elbow"], INDEX["right_hand"]}  # the shoulder comes from the trunk's section
    assert suspect[1] == {INDEX["left_elbow"], INDEX["left_hand"]}  # which end is wrong, a bone cannot say
    assert suspect[2] == {INDEX["left_shoulder"], INDEX["left_elbow"], INDEX["left_hand"]}  # the chest is not blamed for a limb
    assert not length_outliers(truth, lengths, 0.05).any()


@pytest.mark.parametrize("n", [3, 4, 5, 9])
def test_whittaker_solves_the_penalised_least_squares_problem(n):
    rng = np.random.default_rng(n)
    y, w = rng.normal(size=(n, 2)), rng.uniform(0.1, 1.0, size=n)
    d = np.zeros((n - 2, n))
    for r in range(n - 2):
        d[r, r : r + 3] = [1.0, -2.0, 1.0]
    dense = np.linalg.solve(np.diag(w) + 0.7 * d.T @ d, w[:, None] * y)
    np.testing.assert_allclose(whittaker(y, w, 0.7), dense, atol=1e-9)


def test_frames_without_ankles_track_without_warnings():
    import warnings

    truth = walk(12)
    kp = observed(truth, 0.005)
    kp[:4, [INDEX["left_ankle"], INDEX["right_ankle"]], 3] = 0.0  # both ankles lost in the first frames
    kp[:4, [INDEX["left_ankle"], INDEX["right_ankle"]], :3] = np.nan
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        tracked = track(list(range(12)), kp, FPS)
    assert np.isfinite(tracked.keypoints[..., :3]).all()


@pytest.mark.parametrize("tracker, worst", [(track, 0.05), (track_online, 0.14)], ids=["offline", "online"])
def test_a_run_of_heads_found_on_a_hand_is_not_followed_when_doubted(tracker, worst):
    """In a guard seen by six cameras the per-frame method took the fists for the head in five of nine
    frames, with the neck and chest traced from there. Those frames' heads are ambiguous, so the trunk's
    top comes with a third of its confidence (:data:`hullpose.body.registration.AMBIGUOUS_HEAD`), and
    the track keeps to the frames sure of their head (3.8 cm off at most offline, 11.9 online); at full
    confidence it followed the fists, 32 cm from the head."""
    from hullpose.body.registration import AMBIGUOUS_HEAD, TRUNK_TOP

    truth = guard(30)
    kp = observed(truth, 0.01, seed=6)
    top = [INDEX[n] for n in TRUNK_TOP]
    wrong = [10, 11, 12, 13, 15]
    fists = 0.5 * (truth[:, INDEX["left_hand"]] + truth[:, INDEX["right_hand"]])
    for f in wrong:
        kp[f, INDEX["head"], :3] = fists[f]
        kp[f, INDEX["neck"], :3] = fists[f] - [0.0, 0.05, 0.12]
        kp[f, INDEX["chest"], :3] += [0.0, 0.06, -0.08]

    def head_error(keypoints):
        result = tracker(list(range(30)), keypoints, FPS)
        return np.linalg.norm(result.keypoints[wrong, INDEX["head"], :3] - truth[wrong, INDEX["head"]], axis=-1).max()

    doubted = kp.copy()
    doubted[np.ix_(wrong, top, [3])] *= AMBIGUOUS_HEAD
    assert head_error(doubted) < worst and head_error(kp) > 0.2


def test_smoothing_passes_slow_motion_at_a_low_frame_rate():
    """At 10 fps a 6 Hz cut-off is past the Nyquist frequency: the penalty still passes motion at half the
    cut-off (a kick's 3 Hz) as it does at 30 fps, rather than damping it; it is continuous in the rate."""
    def response(hz, fps):
        w = 2 * np.pi * hz / fps
        return 1 / (1 + penalty_for_cutoff(6.0, fps) * (2 - 2 * np.cos(w)) ** 2)

    assert response(3.0, 10.0) > 0.9 and abs(response(3.0, 10.0) - response(3.0, 30.0)) < 0.05
    assert penalty_for_cutoff(6.0, 24.0 - 1e-9) == pytest.approx(penalty_for_cutoff(6.0, 24.0 + 1e-9), rel=1e-6)
    rates = np.linspace(8.0, 120.0, 200)
    assert np.all(np.diff([penalty_for_cutoff(6.0, r) for r in rates]) > 0)  # more smoothing the denser the samples


def test_a_fast_kick_at_10_fps_is_not_cut_short():
    truth = kicked(40, peak=20, width=3.0)[::3]  # 30 fps sampled at 10
    result = track(list(range(0, 40, 3)), observed(truth, 0.01, seed=4), 30.0)
    foot = np.linalg.norm(result.keypoints[:, INDEX["right_foot"], :3] - truth[:, INDEX["right_foot"]], axis=-1)
    assert foot.max() < 0.08, foot.max().round(3)


def test_known_bones_are_held_instead_of_measured():
    truth = walk(40)
    kp = observed(truth, 0.02, seed=5)
    true_lengths = np.median(bone_lengths_of(truth), axis=0)
    longer = tuple(true_lengths * 1.05)  # a calibration take's bones: whatever they are, they are held
    result = track(list(range(40)), kp, FPS, TrackingParams(bones=longer))
    np.testing.assert_allclose(result.motion.skeleton.lengths, longer)
    got = bone_lengths_of(result.keypoints[:, :, :3])[:, list(BONE_JOINTS)]
    np.testing.assert_allclose(got, np.broadcast_to(np.array(longer)[list(BONE_JOINTS)], got.shape), atol=1e-6)
    assert result.summary()["bones"] == "given"


def test_known_bones_must_be_one_positive_length_per_bone():
    with pytest.raises(ValueError, match="one per joint"):
        TrackingParams(bones=(0.3, 0.4))
    lengths = [0.0] * len(JOINT_NAMES)
    with pytest.raises(ValueError, match="must be positive: left_hip"):
        TrackingParams(bones=tuple(lengths))
