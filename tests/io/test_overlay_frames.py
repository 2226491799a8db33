"""``hullpose overlay``: the skeleton over one camera's images or all cameras tiled, PNG per frame or MP4,
and over the silhouettes when the capture has no images."""

from __future__ import annotations

import json
import shutil

import cv2
import numpy as np
import pytest

from hullpose.cli import EXIT_OK, EXIT_USAGE, main
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import INDEX
from hullpose.io.overlay import SIDE_COLOURS, confidence_colour

from gt_result import write_gt_result  # tests/gt_result.py


@pytest.fixture(scope="module")
def result(synthetic_capture, tmp_path_factory):
    return write_gt_result(synthetic_capture, tmp_path_factory.mktemp("overlay") / "result")


def _png(path) -> np.ndarray:
    img = cv2.imread(str(path))
    assert img is not None, path
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB).astype(int)


def _near(img: np.ndarray, uv, colour, radius: int = 2) -> bool:
    u, v = int(round(uv[0])), int(round(uv[1]))
    patch = img[max(v - radius, 0) : v + radius + 1, max(u - radius, 0) : u + radius + 1]
    return bool((np.abs(patch - np.array(colour)).sum(axis=-1) < 60).any())


def test_one_camera_png_per_frame_with_keypoints_where_they_project(result, synthetic_capture, tmp_path, capsys):
    cap = open_capture(synthetic_capture)
    cam = cap.cameras[1]
    rc = main(["overlay", str(result), str(synthetic_capture), "-o", str(tmp_path), "--camera", cam.name, "--frames", "0:2"])
    assert rc == EXIT_OK and "wrote 2 PNG files" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"{cam.name}_000000.png", f"{cam.name}_000001.png"]
    img = _png(tmp_path / f"{cam.name}_000000.png")
    assert img.shape[:2] == (cam.size[1], cam.size[0])
    kp = np.array(json.loads((result / "keypoints3d.json").read_text())["frames"][0]["keypoints3d"], float)
    knee = cam.project(kp[INDEX["left_knee"], :3][None])[0]
    assert _near(img, knee, confidence_colour(0.9)) or _near(img, knee, SIDE_COLOURS["left"])
    picture = cap.read_image(1, 0).astype(int)
    assert np.abs(img - picture).sum(axis=-1).max() > 100  # something was drawn over the image
    hand = cam.project(kp[INDEX["left_hand"], :3][None])[0]
    later = _png(tmp_path / f"{cam.name}_000001.png")
    assert not _near(later, hand, confidence_colour(0.9), radius=0)  # missing in frame 1: not drawn


def test_all_cameras_tiled_and_a_video(result, synthetic_capture, tmp_path):
    assert main(["overlay", str(result), str(synthetic_capture), "-o", str(tmp_path / "png"), "--frames", "2"]) == EXIT_OK
    tiled = _png(tmp_path / "png" / "frame_000002.png")
    assert tiled.shape[:2] == (2 * 120, 2 * 160)  # 4 cameras of 160x120 in a 2x2 grid
    assert main(["overlay", str(result), str(synthetic_capture), "-o", str(tmp_path / "mp4"), "--video"]) == EXIT_OK
    video = cv2.VideoCapture(str(tmp_path / "mp4" / "overlay.mp4"))
    frames = []
    while True:
        ok, frame = video.read()
        if not ok:
            break
        frames.append(frame)
    video.release()
    assert len(frames) == 3 and frames[0].shape[:2] == (240, 320)
    assert [p.name for p in (tmp_path / "mp4").iterdir()] == ["overlay.mp4"]
    fps = json.loads((result / "keypoints3d.json").read_text())["fps"]
    assert video.open(str(tmp_path / "mp4" / "overlay.mp4")) and video.get(cv2.CAP_PROP_FPS) == pytest.approx(fps, rel=1e-3)
    video.release()
    assert main(["overlay", str(result), str(synthetic_capture), "-o", str(tmp_path / "half"), "--video", "--frames", "0:3:2"]) == EXIT_OK
    half = cv2.VideoCapture(str(tmp_path / "half" / "overlay.mp4"))
    assert half.get(cv2.CAP_PROP_FRAME_COUNT) == 2 and half.get(cv2.CAP_PROP_FPS) == pytest.approx(fps / 2, rel=1e-3)  # real time
    half.release()


def test_silhouettes_when_there_are_no_images(result, capture_copy, tmp_path):
    shutil.rmtree(capture_copy / "images")
    shutil.rmtree(capture_copy / "background")
    cap = open_capture(capture_copy)
    assert not cap.has_images
    name = cap.cameras[0].name
    assert main(["overlay", str(result), str(capture_copy), "-o", str(tmp_path), "--camera", name, "--frames", "0"]) == EXIT_OK
    img = _png(tmp_path / f"{name}_000000.png")
    mask = cap.read_mask(0, 0)
    below = np.zeros_like(mask)
    below[30:] = True  # below the label band (white text on dark grey)
    white, black = (img == 255).all(axis=-1) & below, (img == 0).all(axis=-1) & below
    assert white.sum() > 20 and not (white & ~mask).any()  # the person is the white silhouette
    assert black[~mask & below].mean() > 0.9


def test_unknown_camera_is_one_error_line(result, synthetic_capture, tmp_path, capsys):
    assert main(["overlay", str(result), str(synthetic_capture), "-o", str(tmp_path), "--camera", "nope"]) == EXIT_USAGE
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and "--camera 'nope'" in err[0]
