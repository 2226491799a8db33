"""Accuracy metrics with hand-computed answers."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose.errors import HullposeError
from hullpose.evaluation import GROUND_TRUTH, evaluate_arrays, evaluate_files, ground_truth_of, symmetric_offsets, without_offsets
from hullpose.io.keypoints import INDEX, KEYPOINT_NAMES, MIRROR, read_keypoints, write_keypoints


def _gt(frames=2):
    rng = np.random.default_rng(0)
    return rng.normal(size=(frames, 18, 3))


def test_perfect_prediction_scores_zero_error_full_pck():
    gt = _gt()
    pred = np.concatenate([gt, np.ones((*gt.shape[:2], 1))], axis=-1)
    ev = evaluate_arrays(pred, gt)
    assert ev.mpjpe_mm == pytest.approx(0.0)
    assert ev.pck50 == 1.0 and ev.presence == 1.0 and ev.swapped == 0.0


def test_known_offsets_give_known_mpjpe_and_pck():
    gt = _gt(1)
    pred = np.concatenate([gt, np.ones((1, 18, 1))], axis=-1)
    pred[0, :9, 0] += 0.030  # 30 mm
    pred[0, 9:, 0] += 0.080  # 80 mm
    ev = evaluate_arrays(pred, gt)
    assert ev.mpjpe_mm == pytest.approx(55.0)
    assert ev.pck50 == pytest.approx(0.5)
    assert ev.pck100 == pytest.approx(1.0)


def test_missing_keypoints_count_against_pck_and_presence_not_mpjpe():
    gt = _gt(1)
    pred = np.concatenate([gt, np.ones((1, 18, 1))], axis=-1)
    pred[0, 0] = [np.nan, np.nan, np.nan, 0.0]
    ev = evaluate_arrays(pred, gt)
    assert ev.presence == pytest.approx(17 / 18)
    assert ev.pck50 == pytest.approx(17 / 18)
    assert ev.mpjpe_mm == pytest.approx(0.0)
    assert np.isnan(ev.per_keypoint_mm["head"])


def test_mirrored_sides_are_detected_as_swapped():
    gt = _gt(3) * 0.3
    gt[..., 0] += np.where(np.array([n.startswith("left_") for n in KEYPOINT_NAMES]), -0.5, 0.0)[None, :]
    pred = np.concatenate([gt, np.ones((3, 18, 1))], axis=-1)
    pred[1] = pred[1, list(MIRROR)]
    ev = evaluate_arrays(pred, gt)
    assert ev.swapped == pytest.approx(1 / 3)


def test_files_round_trip_and_evaluate(tmp_path):
    gt = _gt(2)
    pred = np.concatenate([gt + 0.01, np.ones((2, 18, 1))], axis=-1)
    pred[1, INDEX["head"], 3] = 0
    write_keypoints(tmp_path / "r.json", [4, 5], pred, fps=30.0)
    write_keypoints(tmp_path / "g.json", [5, 4, 9], np.concatenate([gt[[1, 0, 0]], np.ones((3, 18, 1))], axis=-1))
    frames, kp, header = read_keypoints(tmp_path / "r.json")
    assert frames == [4, 5] and header["fps"] == 30.0 and kp[1, INDEX["head"], 3] == 0
    ev = evaluate_files(tmp_path / "r.json", tmp_path / "g.json")
    assert ev.frames == 2
    assert ev.mpjpe_mm == pytest.approx(10 * np.sqrt(3), rel=1e-3)


def test_a_captures_ground_truth_is_read_for_the_frames_asked(tmp_path):
    gt = _gt(3)
    (tmp_path / GROUND_TRUTH).parent.mkdir()
    write_keypoints(tmp_path / GROUND_TRUTH, [7, 3, 5], np.concatenate([gt, np.ones((3, 18, 1))], axis=-1))
    got = ground_truth_of(tmp_path, [5, 7])
    assert got.shape == (2, 18, 3)
    np.testing.assert_allclose(got, gt[[2, 0]], atol=1e-6)
    with pytest.raises(HullposeError, match="no frame 4"):
        ground_truth_of(tmp_path, [3, 4])
    with pytest.raises(HullposeError, match="no ground truth"):
        ground_truth_of(tmp_path / "elsewhere", [3])


def test_offsets_are_given_in_the_persons_own_axes():
    """A head 40 mm in front of the truth and a foot 20 mm to the person's right and 10 mm up: the same
    offsets whichever way the person faces (their hips give left), and with another up axis."""
    for heading in (0.0, 90.0, 200.0):
        c, s = np.cos(np.radians(heading)), np.sin(np.radians(heading))
        facing, left = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
        gt = _gt(3)
        gt[:, INDEX["left_hip"]] = gt[:, INDEX["pelvis"]] + 0.1 * left
        gt[:, INDEX["right_hip"]] = gt[:, INDEX["pelvis"]] - 0.1 * left + [0, 0, 0.03]  # a tilted pelvis still says left
        pred = np.concatenate([gt.copy(), np.ones((3, 18, 1))], axis=-1)
        pred[:, INDEX["head"], :3] += 0.040 * facing
        pred[:, INDEX["right_foot"], :3] += -0.020 * left + [0, 0, 0.010]
        ev = evaluate_arrays(pred, gt)
        np.testing.assert_allclose(ev.per_keypoint_offset_mm["head"], (40, 0, 0), atol=1e-6)
        np.testing.assert_allclose(ev.per_keypoint_offset_mm["right_foot"], (0, -20, 10), atol=1e-6)
        np.testing.assert_allclose(ev.per_keypoint_offset_mm["neck"], (0, 0, 0), atol=1e-6)
    to_y_up = np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]])  # a rotation: z up becomes y up
    turned = np.concatenate([pred[..., :3] @ to_y_up.T, pred[..., 3:]], axis=-1)
    yup = evaluate_arrays(turned, gt @ to_y_up.T, up=np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(yup.per_keypoint_offset_mm["head"], (40, 0, 0), atol=1e-6)
    np.testing.assert_allclose(yup.per_keypoint_offset_mm["right_foot"], (0, -20, 10), atol=1e-6)
    assert "mean offset mm:" in ev.table() and "forward" in ev.table()


def test_constant_offsets_pooled_by_side_and_taken_away_leave_only_the_rest():
    """Hips set 20 mm too close together (outward -20 on both sides), a head 40 mm behind, and noise:
    pooled by side the offsets are the same on both hips, and taken away they leave the noise alone,
    whichever way the person faces."""
    rng = np.random.default_rng(3)
    for heading in (0.0, 130.0):
        c, s = np.cos(np.radians(heading)), np.sin(np.radians(heading))
        facing, left = np.array([c, s, 0.0]), np.array([-s, c, 0.0])
        gt = _gt(40)
        gt[:, INDEX["left_hip"]] = gt[:, INDEX["pelvis"]] + 0.1 * left
        gt[:, INDEX["right_hip"]] = gt[:, INDEX["pelvis"]] - 0.1 * left
        noise = rng.normal(scale=0.005, size=gt.shape)
        pred = np.concatenate([gt + noise, np.ones((40, 18, 1))], axis=-1)
        pred[:, INDEX["left_hip"], :3] -= 0.020 * left
        pred[:, INDEX["right_hip"], :3] += 0.024 * left
        pred[:, INDEX["head"], :3] -= 0.040 * facing
        pooled = symmetric_offsets(evaluate_arrays(pred, gt).per_keypoint_offset_mm)
        np.testing.assert_allclose(pooled["left_hip"], pooled["right_hip"])
        np.testing.assert_allclose(pooled["left_hip"][1], -22, atol=2)
        np.testing.assert_allclose(pooled["head"][0], -40, atol=2)
        rest = evaluate_arrays(without_offsets(pred, gt, pooled), gt)
        noise_only = evaluate_arrays(np.concatenate([gt + noise, np.ones((40, 18, 1))], axis=-1), gt)
        assert rest.per_keypoint_mm["head"] == pytest.approx(noise_only.per_keypoint_mm["head"], abs=1.0)
        assert rest.per_keypoint_mm["left_hip"] < noise_only.per_keypoint_mm["left_hip"] + 3  # 2 mm of each hip's offset is not shared
        assert evaluate_arrays(pred, gt).per_keypoint_mm["head"] > 35


def test_sequence_metrics_have_known_answers():
    gt = np.zeros((5, 18, 3))
    gt[:, :, 0] = np.arange(5)[:, None] * 0.01  # moving at constant speed: no acceleration
    gt[:, :, 1] = np.arange(18)[None, :] * 0.1  # every bone 0.1 m or more long
    pred = np.concatenate([gt.copy(), np.ones((5, 18, 1))], axis=-1)
    pred[2, :, 0] += 0.004  # one frame 4 mm off: second differences -4, +8, -4 mm
    ev = evaluate_arrays(pred, gt)
    assert ev.accel_mm == pytest.approx((4 + 8 + 4) / 3)
    assert ev.over_100 == 0.0 and ev.bone_spread_mm == pytest.approx(0.0, abs=1e-9)
    pred[4, :, 2] += 0.2  # the last frame 200 mm off, each of its bones unchanged
    pred[3, INDEX["left_hand"], 2] += 0.1  # one frame's left hand 100 mm up: its forearm longer
    ev = evaluate_arrays(pred, gt)
    assert ev.over_100 == pytest.approx(1 / 5)
    elbow_to_hand = np.hypot(0.1, 0.1) * 1000  # left_elbow (5) to left_hand (6) is 0.1 m along y
    lengths = np.array([100.0] * 4 + [elbow_to_hand])
    assert ev.bone_spread_mm == pytest.approx(lengths.std(), rel=1e-6)
    assert np.isnan(evaluate_arrays(pred, gt, frames=[0, 2, 4, 6, 8]).accel_mm)  # no three frames in a row


def test_per_keypoint_table_has_a_row_per_keypoint_and_a_column_per_capture():
    from hullpose.evaluation import per_keypoint_table
    from hullpose.io.keypoints import KEYPOINT_NAMES

    per = {"walk": {k: float(i) for i, k in enumerate(KEYPOINT_NAMES)}, "kick": {k: 2.6 * i for i, k in enumerate(KEYPOINT_NAMES)}}
    lines = per_keypoint_table(per).splitlines()
    assert lines[0] == "| keypoint | walk | kick |" and len(lines) == 2 + len(KEYPOINT_NAMES)
    assert lines[2] == "| head | 0 | 0 |" and lines[-1] == f"| right_foot | 17 | {2.6 * 17:.0f} |"
