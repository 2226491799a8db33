"""Real video files: containers that claim more frames than decode, a sequential reader that never seeks,
a camera that lacks frames (reported by ``hullpose info``; ``run`` skips them with a note and goes on)."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from conftest import CAPTURE_CAMERAS, CAPTURE_FRAMES, CAPTURE_SIZE
from hullpose.cli import EXIT_FRAMES_FAILED, EXIT_OK, main
from hullpose.errors import MissingFrameError
from hullpose.io.capture import VideoReader, open_capture, read_image
from hullpose.pipeline import PipelineOptions, run_capture

W, H = CAPTURE_SIZE


def _pattern(f: int) -> np.ndarray:
    """A frame whose flat grey level names its index (big flat blocks survive a lossy codec)."""
    img = np.full((H, W, 3), 20 + 20 * f, np.uint8)
    img[: H // 2, : W // 2] = (200, 40, 40)
    return img


def _write_avi(path: Path, frames: list[np.ndarray], fourcc: str = "XVID") -> None:
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*fourcc), 25.0, (frames[0].shape[1], frames[0].shape[0]))
    assert w.isOpened(), f"this OpenCV cannot write {fourcc} AVI"
    for f in frames:
        w.write(cv2.cvtColor(f, cv2.COLOR_RGB2BGR))
    w.release()


def _cut_tail(path: Path, keep: int) -> None:
    """Cut an AVI right after its first ``keep`` video frames (walking the RIFF chunks of its ``movi``
    list), which also cuts off the index after them: the header still claims every frame."""
    data = path.read_bytes()
    pos = data.index(b"movi") + 4
    frames = 0
    while pos + 8 <= len(data) and frames < keep:
        size = int.from_bytes(data[pos + 4 : pos + 8], "little")
        if data[pos + 2 : pos + 4] in (b"dc", b"db"):
            frames += 1
        pos += 8 + size + (size & 1)
    path.write_bytes(data[:pos])


def _grey(img: np.ndarray) -> float:
    return float(img[H // 2 + 4 :, W // 2 + 4 :].mean())


def test_a_cut_avi_claims_more_frames_than_decode(tmp_path):
    path = tmp_path / "v.avi"
    _write_avi(path, [_pattern(f) for f in range(10)])
    _cut_tail(path, 8)
    reader = VideoReader(path)
    assert reader.frame_count == 10  # the container's claim
    n = reader.count_frames()
    assert n == 8
    for f in range(n):  # every frame that decodes is the right one, read in order
        assert abs(_grey(reader.read(f)) - (20 + 20 * f)) < 6
    with pytest.raises(MissingFrameError, match=rf"cannot read frame {n}: it does not decode \(the container says 10 frames, {n} decode\)"):
        reader.read(n)
    assert abs(_grey(reader.read(1)) - 40) < 6  # backwards: reopened, still exact
    reader.close()


def test_reading_never_seeks_and_skips_forward_exactly(tmp_path, monkeypatch):
    path = tmp_path / "v.avi"
    _write_avi(path, [_pattern(f) for f in range(8)])
    calls = []
    real = cv2.VideoCapture

    class Spy:
        def __init__(self, *a):
            self._cap = real(*a)

        def set(self, *a):
            calls.append(a)
            return self._cap.set(*a)

        def __getattr__(self, name):
            return getattr(self._cap, name)

    monkeypatch.setattr(cv2, "VideoCapture", Spy)
    reader = VideoReader(path)
    for f in (0, 1, 2, 5, 7, 3):
        assert abs(_grey(reader.read(f)) - (20 + 20 * f)) < 6
    assert calls == []  # no seek in the container
    reader.close()


def test_a_background_video_shorter_than_it_claims_is_fine(capture_copy):
    plate = read_image(capture_copy / "background" / "01.png")
    for p in (capture_copy / "background").iterdir():
        p.unlink()
    for ci in range(CAPTURE_CAMERAS):
        path = capture_copy / "background" / f"{ci + 1:02d}.avi"
        _write_avi(path, [plate] * 12, "MJPG")
        _cut_tail(path, 9)
    cap = open_capture(capture_copy)
    got = cap.read_background(0)
    assert np.abs(got.astype(int) - plate).mean() < 6.0


@pytest.fixture
def short_video_capture(capture_copy) -> Path:
    """The session capture with its images as XVID AVIs (and no masks), camera 02's cut so its last frame
    does not decode."""
    root = capture_copy
    shutil.rmtree(root / "mask")
    (root / "videos").mkdir()
    for ci in range(CAPTURE_CAMERAS):
        name = f"{ci + 1:02d}"
        frames = [read_image(root / "images" / name / f"{f:06d}.jpg") for f in range(CAPTURE_FRAMES)]
        _write_avi(root / "videos" / f"{name}.avi", frames)
        if name == "02":
            _cut_tail(root / "videos" / f"{name}.avi", CAPTURE_FRAMES - 1)
        for f in (root / "images" / name).iterdir():
            f.unlink()
        (root / "images" / name).rmdir()
    (root / "images").rmdir()
    return root


def test_info_reports_the_frames_a_video_lacks(short_video_capture, capsys):
    assert main(["info", str(short_video_capture)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "frame problems: none" not in out
    assert f"camera 02: 02.avi decodes {CAPTURE_FRAMES - 1} of the {CAPTURE_FRAMES} frames its container says" in out
    assert f"camera 02: 1 frame(s) missing ({CAPTURE_FRAMES - 1})" in out
    assert f"{CAPTURE_FRAMES - 1} of {CAPTURE_FRAMES} fr" in out  # the camera table too


def test_run_skips_a_frame_one_camera_lacks_with_a_note(short_video_capture, tmp_path):
    cap = open_capture(short_video_capture)  # the container's counts are trusted: the last frame is attempted
    assert cap.frames == list(range(CAPTURE_FRAMES))
    results = run_capture(cap, tmp_path / "out", options=PipelineOptions(grid_height=64)).results
    assert [r.status for r in results][-1] == "failed"
    assert all(r.status in ("ok", "partial") for r in results[:-1])
    lines = [json.loads(line) for line in (tmp_path / "out" / "log.jsonl").read_text().splitlines()[1:]]
    records = [r for r in lines if "frame" in r]  # (a tracked run ends with its tracking record)
    last = records[-1]
    assert last["status"] == "failed" and last["stage"] == "silhouettes"
    assert "02.avi" in last["reason"] and "does not decode" in last["reason"]
    assert "skipped: a camera lacks this frame" in last["notes"]
    kp = json.loads((tmp_path / "out" / "keypoints3d.json").read_text())
    assert len(kp["frames"]) == CAPTURE_FRAMES


def test_cli_run_with_a_short_video_goes_on_to_the_end(short_video_capture, tmp_path, capsys):
    out = tmp_path / "o"
    code = main(["run", str(short_video_capture), "-o", str(out), "--workers", "1", "--grid-height", "64"])
    assert code == EXIT_FRAMES_FAILED  # one frame could not be made; every other frame was
    assert f"frames: {CAPTURE_FRAMES} | ok {CAPTURE_FRAMES - 1} | partial 0 | failed 1" in capsys.readouterr().out
