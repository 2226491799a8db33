"""``hullpose eval --plot``: per-keypoint errors and their picture."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from hullpose.cli import EXIT_OK, main
from hullpose.evaluation import keypoint_errors
from hullpose.io.keypoints import INDEX

from gt_result import write_gt_result


@pytest.fixture(scope="module")
def shifted(synthetic_capture, tmp_path_factory):
    return write_gt_result(synthetic_capture, tmp_path_factory.mktemp("plot") / "result", shift_mm=40.0)


def test_keypoint_errors_per_frame(shifted, synthetic_capture):
    frames, err = keypoint_errors(shifted / "keypoints3d.json", synthetic_capture / "gt" / "keypoints3d.json")
    hand = INDEX["left_hand"]
    assert frames == [0, 1, 2] and err.shape == (3, 18)
    assert np.isnan(err[1, hand]) and np.allclose(err[[0, 2], hand], 40.0, atol=0.01)
    others = np.delete(err, hand, axis=1)
    assert np.all(others < 0.01)


def test_eval_plot_writes_a_picture(shifted, synthetic_capture, tmp_path, capsys):
    plot = tmp_path / "errors.png"
    assert main(["eval", str(shifted), str(synthetic_capture), "--plot", str(plot)]) == EXIT_OK
    assert f"wrote {plot}" in capsys.readouterr().out
    img = cv2.imread(str(plot))
    assert img is not None and img.shape[0] > 400 and img.shape[1] > 600
    ink = (img < 200).any(axis=-1)
    assert 0.02 < ink.mean() < 0.6  # axes, lines, bars and labels, not a blank or solid picture
    assert len({tuple(c) for c in img.reshape(-1, 3)[::5] // 32}) > 15  # the keypoints' colours
