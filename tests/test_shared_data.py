"""The shared captures (../shared/data, read-only): loading, the real dancer frame's hull, ground-truth keypoints
inside the hulls of the synthetic captures, background subtraction on the RGB and video captures.

Skipped as a whole when the shared data is not there.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

from hullpose.io.capture import open_capture
from hullpose.hull.carving import visual_hull
from hullpose.hull.silhouettes import iou, subtract_background

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"

pytestmark = pytest.mark.skipif(not DATA.is_dir(), reason=f"shared data not found at {DATA}")

# capture: (cameras, frames, (width, height), calibration format, RGB images, video, clean plates) from ../shared/README.md
CAPTURES = {
    "walk": (8, 60, (1600, 1200), "easymocap", False, False, False),
    "jumping_jacks": (8, 60, (1600, 1200), "easymocap", False, False, False),
    "squat": (8, 60, (1600, 1200), "easymocap", False, False, False),
    "kick": (8, 60, (1600, 1200), "easymocap", False, False, False),
    "dance_noisy": (8, 60, (1600, 1200), "easymocap", False, False, False),
    "raise_hands_rgb": (8, 30, (1600, 1200), "easymocap", True, False, True),
    "wave_video": (8, 40, (1600, 1200), "easymocap", True, True, True),
    "walk_left_6cam_distorted": (6, 50, (1280, 960), "easymocap", False, False, False),
    "run_4cam": (4, 50, (1600, 1200), "easymocap", False, False, False),
    "dancer": (8, 1, (780, 582), "projection", True, False, False),
}


def _keypoints(cap, frame: int) -> np.ndarray:
    gt = json.loads((cap.root / "gt" / "keypoints3d.json").read_text())
    (entry,) = [f for f in gt["frames"] if f["frame"] == frame]
    return np.array(entry["keypoints3d"], dtype=float)


@pytest.mark.parametrize("name", list(CAPTURES))
def test_every_shared_capture_loads(name):
    n_cams, n_frames, size, fmt, has_rgb, has_video, has_plates = CAPTURES[name]
    cap = open_capture(DATA / name)  # also reads frame 0 of every camera and checks its size
    try:
        assert cap.calibration_format == fmt
        assert len(cap.cameras) == n_cams
        assert cap.frames == list(range(n_frames)) and cap.frame_report() == []
        assert all(c.size == size for c in cap.cameras)
        assert cap.has_masks
        assert cap.has_images == has_rgb
        assert all(s.video is not None for s in cap.sources) == has_video
        assert cap.has_backgrounds == has_plates
        if has_video:
            assert cap.fps == pytest.approx(30.0, rel=0.01)
        last = cap.read_frame(cap.frames[-1], images=has_video)  # the last frame reads too (videos to the end)
        assert all(m.shape == size[::-1] and m.any() for m in last.masks)
        if fmt == "easymocap":
            gt = json.loads((cap.root / "gt" / "keypoints3d.json").read_text())
            assert len(gt["frames"]) == n_frames and len(gt["frames"][0]["keypoints3d"]) == 18
    finally:
        cap.close()


def test_distorted_capture_has_its_distortion():
    cap = open_capture(DATA / "walk_left_6cam_distorted")
    k1 = np.array([c.dist[0] for c in cap.cameras])
    assert np.all(np.abs(k1 - 0.06) < 0.03)


# --- the real dancer ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def dancer():
    cap = open_capture(DATA / "dancer")
    masks = cap.read_frame(0).masks
    return cap, masks, visual_hull(cap.cameras, masks, grid_height=256)


def test_dancer_carves_to_one_component(dancer):
    _, _, vol = dancer
    assert vol.count > 100_000
    _, n = ndimage.label(vol.occupancy, structure=np.ones((3, 3, 3)))  # 26-connectivity
    assert n == 1
    # cam06 looks almost straight down: the hull is taller than wide, standing on the floor (z ~ 0)
    pts = vol.points()
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    assert 1.3 < hi[2] - lo[2] < 2.2 and abs(lo[2]) < 0.15


def test_dancer_hull_reprojects_onto_each_silhouette(dancer):
    """Reprojection: every occupied voxel centre is projected into each camera and marks its nearest pixel.

    At grid height 256 a voxel (6.9 mm) spans about 1.2 px in these cameras, so centre splats leave no gaps
    inside the silhouette; splatting whole voxel footprints instead would overshoot the silhouette by half a
    voxel on every side (measured: IoU 0.87-0.94 with 3x3x3 sub-voxel splats). Centre carving keeps a voxel
    only when its centre falls inside every silhouette, so the reprojection lies inside each silhouette
    (precision ~1) and the IoU measures how much of each silhouette the other views support.
    Measured: IoU 0.910-0.978 (cam03 and cam04 lowest), precision >= 0.997."""
    cap, masks, vol = dancer
    pts = vol.points()
    for cam, mask in zip(cap.cameras, masks):
        h, w = mask.shape
        uv = np.floor(cam.project(pts) + 0.5).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 1] >= 0) & (uv[:, 0] < w) & (uv[:, 1] < h)
        reproj = np.zeros_like(mask)
        reproj[uv[ok, 1], uv[ok, 0]] = True
        assert iou(reproj, mask) >= 0.85, cam.name
        assert (reproj & mask).sum() / reproj.sum() >= 0.99, cam.name


# --- ground truth inside the hulls ---------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["walk", "walk_left_6cam_distorted", "run_4cam"])
def test_ground_truth_keypoints_lie_inside_the_hull(name):
    cap = open_capture(DATA / name)
    vol = visual_hull(cap.cameras, cap.read_frame(0).masks)  # default grid height
    inside = vol.contains(_keypoints(cap, 0))
    assert inside.all(), f"outside the hull: {np.nonzero(~inside)[0].tolist()}"


def test_noisy_silhouettes_need_min_views():
    """dance_noisy has holes and ragged edges in its masks (frame 0: the right hand lies on the ragged edge of two of
    them): with one disagreeing view allowed, the default-grid hull of frame 0 holds every keypoint."""
    cap = open_capture(DATA / "dance_noisy")
    vol = visual_hull(cap.cameras, cap.read_frame(0).masks, min_views=len(cap.cameras) - 1)
    assert vol.contains(_keypoints(cap, 0)).all()


# --- background subtraction on the RGB captures ----------------------------------------------------------------------
@pytest.mark.parametrize("name, frame, threshold", [("raise_hands_rgb", 15, 0.9), ("wave_video", 20, 0.85)])
def test_background_subtraction_on_shared_rgb(name, frame, threshold):
    """Measured at these frames: raise_hands_rgb 0.916-0.985, wave_video 0.885-0.981 (its camera 4 lowest)."""
    cap = open_capture(DATA / name)
    try:
        for i in (0, 3, len(cap.cameras) - 1):
            fg = subtract_background(cap.read_image(i, frame), cap.read_background(i))
            assert iou(fg, cap.read_mask(i, frame)) >= threshold, cap.cameras[i].name
    finally:
        cap.close()
