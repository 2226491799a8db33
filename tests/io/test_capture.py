"""Capture loader: reading back a synthetic capture, missing/unequal frames, unreadable files, image sizes, videos
and background videos."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import CAPTURE_CAMERAS, CAPTURE_FRAMES, CAPTURE_SIZE
from hullpose.io.capture import VideoReader, open_capture, read_image
from hullpose.errors import CaptureError

W, H = CAPTURE_SIZE


def test_reads_back_the_synthetic_capture(synthetic_capture, capture_cameras):
    cap = open_capture(synthetic_capture)
    assert cap.calibration_format == "easymocap"
    assert cap.cameras.names == [c.name for c in capture_cameras] and len(cap.cameras) == CAPTURE_CAMERAS
    for got, ref in zip(cap.cameras, capture_cameras):
        np.testing.assert_allclose(got.K, ref.K)
        np.testing.assert_allclose(got.R, ref.R, atol=1e-12)
        np.testing.assert_allclose(got.t, ref.t, atol=1e-12)
        assert got.size == CAPTURE_SIZE
    assert cap.frames == list(range(CAPTURE_FRAMES))
    assert cap.frame_report() == []
    assert cap.has_masks and cap.has_images and cap.has_backgrounds
    for i, cam in enumerate(cap.cameras):
        for f in cap.frames:
            m = cap.read_mask(i, f)
            assert m.dtype == bool and m.shape == (H, W)
            raw = cv2.imread(str(synthetic_capture / "mask" / cam.name / f"{f:06d}.png"), cv2.IMREAD_UNCHANGED)
            np.testing.assert_array_equal(m, raw > 127)
            assert 50 < m.sum() < 0.5 * m.size  # a person, not an empty or full mask
        img = cap.read_image(i, 0)
        assert img.shape == (H, W, 3) and img.dtype == np.uint8
        bgr = cv2.imread(str(synthetic_capture / "images" / cam.name / "000000.jpg"))
        np.testing.assert_array_equal(img, bgr[:, :, ::-1])  # RGB, not BGR
        assert cap.read_background(i).shape == (H, W, 3)
    cap.close()


def test_masks_agree_with_the_ground_truth(synthetic_capture):
    """The keypoints written as ground truth project inside the masks the loader returns."""
    cap = open_capture(synthetic_capture)
    gt = json.loads((synthetic_capture / "gt" / "keypoints3d.json").read_text())
    for fr in cap.iter_frames():
        kp = np.array(gt["frames"][fr.frame]["keypoints3d"])
        for cam, m in zip(cap.cameras, fr.masks):
            uv = np.rint(cam.project(kp)).astype(int)
            assert m[uv[:, 1], uv[:, 0]].mean() > 0.8  # a few thin limbs may round off their 1-2 px silhouette


def test_iter_frames_streams_masks_and_images(synthetic_capture):
    cap = open_capture(synthetic_capture)
    frames = list(cap.iter_frames([2, 0], images=True))
    assert [f.frame for f in frames] == [2, 0]
    assert len(frames[0].masks) == CAPTURE_CAMERAS and len(frames[0].images) == CAPTURE_CAMERAS
    only_images = cap.read_frame(1, masks=False, images=True)
    assert only_images.masks is None and only_images.images[0].shape == (H, W, 3)


def test_camera_without_frames_is_left_out_while_enough_remain(capture_copy):
    for cam in ("03", "04"):
        shutil.rmtree(capture_copy / "mask" / cam)
        shutil.rmtree(capture_copy / "images" / cam)
        if cam == "03":
            cap = open_capture(capture_copy)  # 3 cameras remain
            assert cap.cameras.names == ["01", "02", "04"] and [s.name for s in cap.sources] == cap.cameras.names
            assert list(cap.left_out) == ["03"] and "camera 03 is in the calibration but has no frames" in cap.left_out["03"]
            assert cap.frames == list(range(CAPTURE_FRAMES))
    with pytest.raises(CaptureError, match="camera 03 .*no frames.*camera 04 .*no frames.*leaving 2 usable camera"):
        open_capture(capture_copy)
    shutil.rmtree(capture_copy / "mask")
    shutil.rmtree(capture_copy / "images")  # a capture in the wrong layout: one line, not one per camera
    with pytest.raises(CaptureError, match=r"camera 01 .*no frames.*camera 02 .*no frames[^;]*; and 2 other camera\(s\) likewise \(leaving 0"):
        open_capture(capture_copy)


def test_a_video_cut_short_leaves_its_camera_out(capture_copy):
    """A video file truncated mid-way (its index never written, as when a recorder dies) does not open:
    that camera is left out, saying why, and the others are read as before."""
    shutil.rmtree(capture_copy / "images")
    (capture_copy / "videos").mkdir()
    for ci in range(CAPTURE_CAMERAS):
        _write_video(capture_copy / "videos" / f"{ci + 1:02d}.mp4", [_frame_pattern(f, ci) for f in range(CAPTURE_FRAMES)])
    cut = capture_copy / "videos" / "02.mp4"
    cut.write_bytes(cut.read_bytes()[: cut.stat().st_size // 2])
    cap = open_capture(capture_copy)
    assert cap.cameras.names == ["01", "03", "04"] and cap.left_out == {"02": f"{cut}: unreadable video"}
    img = cap.read_image(1, 2)  # camera 03, third frame
    assert abs(float(img[H // 2 + 4 :, W // 2 + 4 :].mean()) - float(_frame_pattern(2, 2)[H // 2 + 4 :, W // 2 + 4 :].mean())) < 4
    cap.close()


def test_a_video_at_another_frame_rate_is_reported(capture_copy):
    shutil.rmtree(capture_copy / "images")
    (capture_copy / "videos").mkdir()
    for ci in range(CAPTURE_CAMERAS):
        fps = 20.0 if ci == 2 else 25.0
        _write_video(capture_copy / "videos" / f"{ci + 1:02d}.mp4", [_frame_pattern(f, ci) for f in range(CAPTURE_FRAMES)], fps=fps)
    cap = open_capture(capture_copy)
    assert cap.fps == pytest.approx(25.0) and [s.video_fps for s in cap.sources] == pytest.approx([25.0, 25.0, 20.0, 25.0])
    assert cap.frame_report() == ["camera 03: 03.mp4 runs at 20 fps, camera 01's at 25: frames are matched by their position in the video, so these drift apart in time"]
    with pytest.raises(CaptureError, match="03.mp4 runs at 20 fps"):
        open_capture(capture_copy, strict_frames=True)
    cap.close()


def test_excluded_cameras_are_not_used(capture_copy):
    cap = open_capture(capture_copy, exclude=["01", "04"])
    assert cap.cameras.names == ["02", "03"] and [s.name for s in cap.sources] == ["02", "03"]
    assert cap.left_out == {"01": "excluded", "04": "excluded"}  # the caller's choice: no minimum applies
    assert cap.read_mask(0, 0).shape == (H, W)
    with pytest.raises(CaptureError, match="cannot exclude camera.*09.*the calibration has 01, 02, 03, 04"):
        open_capture(capture_copy, exclude=["09"])
    with pytest.raises(CaptureError, match="every camera is excluded"):
        open_capture(capture_copy, exclude=["01", "02", "03", "04"])


def test_unequal_frames_are_reported(capture_copy):
    for sub, ext in (("mask", "png"), ("images", "jpg")):
        (capture_copy / sub / "02" / f"{CAPTURE_FRAMES - 1:06d}.{ext}").unlink()
        (capture_copy / sub / "04" / f"000000.{ext}").unlink()
    cap = open_capture(capture_copy)
    assert cap.frames == list(range(1, CAPTURE_FRAMES - 1))
    report = cap.frame_report()
    assert len(report) == 2
    assert report[0].startswith("camera 02: 1 frame(s) missing") and f"({CAPTURE_FRAMES - 1})" in report[0]
    assert report[1].startswith("camera 04: 1 frame(s) missing (0)")
    with pytest.raises(CaptureError, match="unequal frames.*camera 02"):
        open_capture(capture_copy, strict_frames=True)


def test_no_common_frame_raises(capture_copy):
    for sub, ext in (("mask", "png"), ("images", "jpg")):
        for f in range(CAPTURE_FRAMES):
            if f != 0:
                (capture_copy / sub / "01" / f"{f:06d}.{ext}").unlink()
            if f == 0:
                (capture_copy / sub / "02" / f"{f:06d}.{ext}").unlink()
    with pytest.raises(CaptureError, match="no frame is present in every camera"):
        open_capture(capture_copy)


def test_unreadable_image_names_the_file(capture_copy):
    bad = capture_copy / "images" / "02" / "000001.jpg"
    bad.write_bytes(b"not a jpeg at all")
    cap = open_capture(capture_copy)  # frame 0 is fine
    with pytest.raises(CaptureError, match=str(bad)):
        cap.read_image(1, 1)
    with pytest.raises(CaptureError, match=str(bad)):
        cap.read_frame(1, images=True)


def test_unreadable_mask_in_the_first_frame_fails_at_open(capture_copy):
    bad = capture_copy / "mask" / "01" / "000000.png"
    bad.write_bytes(b"")
    with pytest.raises(CaptureError, match=str(bad)):
        open_capture(capture_copy)


def test_image_size_differing_from_the_calibration_raises(capture_copy):
    bad = capture_copy / "mask" / "03" / "000000.png"
    cv2.imwrite(str(bad), np.zeros((H // 2, W // 2), np.uint8))
    with pytest.raises(CaptureError, match=rf"{bad}.*{W // 2}x{H // 2}.*{W}x{H}"):
        open_capture(capture_copy)


def test_later_frame_of_the_wrong_size_raises_when_read(capture_copy):
    bad = capture_copy / "images" / "01" / "000002.jpg"
    cv2.imwrite(str(bad), np.zeros((H + 2, W, 3), np.uint8))
    cap = open_capture(capture_copy)
    with pytest.raises(CaptureError, match=str(bad)):
        cap.read_image(0, 2)


def test_size_is_filled_in_when_the_calibration_has_none(tmp_path, synthetic_capture):
    """A projection-matrix calibration has no image sizes: the first image supplies them."""
    from hullpose.io.calibration import load_calibration, save_calibration
    from hullpose.io.cameras import Camera, CameraGroup

    _, group = load_calibration(synthetic_capture)
    root = tmp_path / "cap"
    shutil.copytree(synthetic_capture / "mask", root / "mask")
    save_calibration(CameraGroup([Camera(c.name, c.K, None, c.R, c.t) for c in group]), root, "projection")
    cap = open_capture(root)
    assert cap.calibration_format == "projection"
    assert all(c.size == CAPTURE_SIZE for c in cap.cameras)
    assert not cap.has_images and not cap.has_backgrounds


def test_not_a_folder_and_no_calibration(tmp_path):
    with pytest.raises(CaptureError, match="not a folder"):
        open_capture(tmp_path / "nope")
    from hullpose.errors import CalibrationError

    with pytest.raises(CalibrationError):
        open_capture(tmp_path)


def test_duplicate_frame_files_raise(capture_copy):
    shutil.copy(capture_copy / "mask" / "01" / "000001.png", capture_copy / "mask" / "01" / "1.png")
    with pytest.raises(CaptureError, match="two files for frame 1"):
        open_capture(capture_copy)


def test_masks_folder_alias_and_other_mask_formats(capture_copy):
    (capture_copy / "mask").rename(capture_copy / "masks")
    # a PBM silhouette as the dancer capture has them
    png = capture_copy / "masks" / "01" / "000000.png"
    m = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE)
    png.unlink()
    cv2.imwrite(str(png.with_suffix(".pbm")), m)
    cap = open_capture(capture_copy)
    np.testing.assert_array_equal(cap.read_mask(0, 0), m > 127)


# --- videos ----------------------------------------------------------------------------------------------
def _frame_pattern(f: int, cam: int) -> np.ndarray:
    """A frame whose mean grey identifies (frame, camera); big flat blocks survive lossy codecs."""
    img = np.zeros((H, W, 3), np.uint8)
    img[:] = 30 + 40 * f + 5 * cam
    img[: H // 2, : W // 2] = (200, 40, 40)  # red in RGB: checks the channel order
    return img


def _write_video(path: Path, frames: list[np.ndarray], fps: float = 25.0) -> None:
    fourcc = cv2.VideoWriter_fourcc(*("mp4v" if path.suffix == ".mp4" else "MJPG"))
    w = cv2.VideoWriter(str(path), fourcc, fps, (frames[0].shape[1], frames[0].shape[0]))
    assert w.isOpened(), f"this OpenCV cannot write {path.suffix}"
    for f in frames:
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()


@pytest.mark.parametrize("suffix", [".mp4", ".avi"])
def test_video_capture_streams_frames(capture_copy, suffix):
    shutil.rmtree(capture_copy / "images")
    (capture_copy / "videos").mkdir()
    names = [f"{i + 1:02d}" for i in range(CAPTURE_CAMERAS)]
    for ci, name in enumerate(names):
        _write_video(capture_copy / "videos" / f"{name}{suffix}", [_frame_pattern(f, ci) for f in range(CAPTURE_FRAMES)])
    cap = open_capture(capture_copy)
    assert cap.fps == pytest.approx(25.0)
    assert cap.has_images and cap.frames == list(range(CAPTURE_FRAMES))
    assert [s.video_frames for s in cap.sources] == [CAPTURE_FRAMES] * CAPTURE_CAMERAS
    # sequential, repeated and backwards reads all give the right frame
    for f in [0, 1, 2, 2, 0, 1]:
        for ci in (0, CAPTURE_CAMERAS - 1):
            img = cap.read_image(ci, f)
            assert img.shape == (H, W, 3)
            expected = _frame_pattern(f, ci)
            assert np.abs(img[H // 2 + 4 :, W // 2 + 4 :].astype(int) - expected[H // 2 + 4 :, W // 2 + 4 :]).mean() < 4
            r, g, b = img[H // 4, W // 4]
            assert r > 150 and g < 90 and b < 90
    frames = list(cap.iter_frames(images=True))
    assert len(frames) == CAPTURE_FRAMES and frames[-1].images[0].shape == (H, W, 3)
    cap.close()


def test_video_reader_past_the_end_raises(tmp_path):
    path = tmp_path / "v.avi"
    _write_video(path, [_frame_pattern(f, 0) for f in range(3)])
    reader = VideoReader(path)
    assert reader.frame_count == 3 and reader.size == (W, H)
    reader.read(2)
    with pytest.raises(CaptureError, match=str(path)):
        reader.read(5)
    reader.close()
    bad = tmp_path / "bad.mp4"
    bad.write_bytes(b"nothing")
    with pytest.raises(CaptureError, match=str(bad)):
        VideoReader(bad)


def test_video_of_the_wrong_size_raises(capture_copy):
    shutil.rmtree(capture_copy / "images")
    (capture_copy / "videos").mkdir()
    for ci in range(CAPTURE_CAMERAS):
        frames = [_frame_pattern(f, ci) for f in range(CAPTURE_FRAMES)]
        if ci == 1:
            frames = [cv2.resize(f, (W // 2, H // 2)) for f in frames]
        _write_video(capture_copy / "videos" / f"{ci + 1:02d}.avi", frames)
    with pytest.raises(CaptureError, match=r"02\.avi.*80x60"):
        open_capture(capture_copy)


def test_background_video_gives_the_median_plate(capture_copy):
    plate = read_image(capture_copy / "background" / "01.png")
    for p in (capture_copy / "background").iterdir():
        p.unlink()
    frames = []
    for f in range(9):
        img = plate.copy()
        if f % 3 == 0:  # someone walks through a third of the frames: the median ignores them
            img[20:100, 40 + 10 * f : 80 + 10 * f] = (250, 250, 20)
        frames.append(img)
    for ci in range(CAPTURE_CAMERAS):
        _write_video(capture_copy / "background" / f"{ci + 1:02d}.avi", frames)
    cap = open_capture(capture_copy)
    assert cap.has_backgrounds
    got = cap.read_background(0)
    assert got.shape == plate.shape
    # MJPEG is lossy but intra-frame: the six identical empty frames decode identically, and the median of
    # the nine frames is exactly that decoded empty frame, with no trace of the passer-by
    clean = VideoReader(capture_copy / "background" / "01.avi").read(1)
    np.testing.assert_array_equal(got, clean)
    assert np.abs(got.astype(int) - plate).mean() < 6.0


def test_missing_background_raises(capture_copy):
    (capture_copy / "background" / "02.png").unlink()
    cap = open_capture(capture_copy)
    assert not cap.has_backgrounds
    with pytest.raises(CaptureError, match="camera 02: no background"):
        cap.read_background(1)
