"""perturb_cameras: a calibration wrong by a given RMS reprojection error, reproducibly."""

from __future__ import annotations

import numpy as np
import pytest

from hullpose import synthetic as syn


@pytest.mark.parametrize("rms", [0.5, 2.0])
def test_perturbed_cameras_reproject_the_asked_error(rms):
    cams = syn.ring_cameras(6, size=(640, 480))
    pts = syn.pose_keypoints(syn.motion_pose("walk", 5, 30.0))
    moved = syn.perturb_cameras(cams, pts, rms_px=rms, seed=3)
    for a, b in zip(cams, moved):
        assert syn.reprojection_rms(a, b, pts) == pytest.approx(rms, rel=0.02)
        assert not np.allclose(a.R, b.R) and not np.allclose(a.t, b.t)
        np.testing.assert_array_equal(a.K, b.K)
    again = syn.perturb_cameras(cams, pts, rms_px=rms, seed=3)
    assert all(np.array_equal(a.R, b.R) for a, b in zip(moved, again))  # seeded
