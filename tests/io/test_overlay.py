"""Reprojection of the skeleton onto camera images."""

from __future__ import annotations

import numpy as np

from hullpose.io.cameras import Camera, look_at
from hullpose.io.overlay import draw_keypoints


def test_draw_keypoints_marks_the_projected_points_and_skips_missing_ones():
    R, t = look_at(np.array([0.0, -4.0, 1.0]), np.array([0.0, 0.0, 1.0]))
    cam = Camera("c", np.array([[500.0, 0, 160], [0, 500, 120], [0, 0, 1]]), None, R, t, (320, 240))
    kp = np.zeros((18, 4))
    kp[:, 3] = 0.0
    kp[0] = [0.0, 0.0, 1.0, 1.0]  # the head, straight ahead: the image centre
    kp[1] = [0.5, 0.0, 1.0, 0.0]  # not found: not drawn
    img = np.zeros((240, 320, 3), np.uint8)
    out = draw_keypoints(img, cam, kp)
    assert img.sum() == 0  # the input is not modified
    u, v = cam.project(kp[:1, :3])[0]
    assert out[int(round(v)), int(round(u))].sum() > 0
    u1, v1 = cam.project(kp[1:2, :3])[0]
    assert out[int(round(v1)), int(round(u1))].sum() == 0


def test_a_scaled_camera_projects_to_the_scaled_pixels():
    from hullpose.io.overlay import scaled

    R, t = look_at(np.array([0.5, -4.0, 1.2]), np.array([0.0, 0.0, 1.0]))
    cam = Camera("c", np.array([[900.0, 0, 810], [0, 900, 590], [0, 0, 1]]), [0.05, -0.01, 0, 0, 0], R, t, (1600, 1200))
    small, picture = scaled(cam, np.zeros((1200, 1600, 3), np.uint8), 400)
    assert picture.shape == (300, 400, 3) and small.size == (400, 300)
    points = np.array([[0.3, 0.2, 1.5], [-0.4, 0.1, 0.2]])
    assert np.allclose(small.project(points), cam.project(points) / 4, atol=1e-9)
