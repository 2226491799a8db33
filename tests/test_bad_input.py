"""Bad input never stops a run, and whole-run errors fail fast.

A bad frame (a corrupt image file, a truncated video, an empty silhouette, a frame registration finds
no keypoint in, an unexpected error inside a stage) is recorded in ``log.jsonl`` with its frame, stage
and reason, gets confidence 0 in the per-frame ``keypoints3d.json`` (``--no-track``; tracking fills it
from the fit), is counted in the summary, and makes the exit code 1 while the other frames go on. A run that cannot start at all (no calibration, no cameras, no
capture folder, an output folder that cannot be written) is one line ``hullpose: error: ...`` and exit 2.

All through ``hullpose run`` in this process, on copies of one small capture (6 frames, 4 cameras,
160x120, masks, RGB frames and clean plates).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.cli import EXIT_FRAMES_FAILED, EXIT_OK, EXIT_USAGE, main
from hullpose.io.capture import open_capture
from hullpose.pipeline import PipelineOptions, Reconstructor

FRAMES = 6
BAD = 3  # the damaged frame (not the first: open_capture reads frame 0 to check image sizes)
CAMERAS = ("01", "02", "03", "04")


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("bad_input") / "walk"
    syn.write_capture(root, motion="walk", frames=FRAMES, cameras=len(CAMERAS), size=(160, 120), rgb=True)
    return root


@pytest.fixture
def cap(pristine, tmp_path) -> Path:
    """A private copy of the capture to damage."""
    return Path(shutil.copytree(pristine, tmp_path / "walk"))


def _log(out: Path) -> list[dict]:
    """Every line of ``out/log.jsonl``: the run header, the frames' records, a tracking record."""
    return [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]


def _run(cap: Path, out: Path, capsys, *extra: str, track: bool = False) -> tuple[int, str, list[dict]]:
    """``hullpose run`` (in this process; per frame unless ``track``, so keypoints3d.json holds each
    frame's own keypoints): exit code, printed summary, the frames' log records."""
    rc = main(["run", str(cap), "-o", str(out), "--workers", "1", *extra, *([] if track else ["--no-track"])])
    printed = capsys.readouterr().out
    return rc, printed, [r for r in _log(out) if "frame" in r]


def _assert_failed(out: Path, printed: str, records: list[dict], failed: dict[int, str]) -> None:
    """Exactly the frames of ``failed`` (frame -> stage) failed, each with a reason, confidence 0 in
    keypoints3d.json and counted in the summary; every other frame has keypoints."""
    assert [r["frame"] for r in records] == list(range(FRAMES))  # the run went on to the end
    for r in records:
        if r["frame"] in failed:
            assert (r["status"], r["stage"]) == ("failed", failed[r["frame"]]) and r["reason"], r
            assert r["keypoints"] is None
        else:
            assert r["status"] in ("ok", "partial") and r["keypoints"] is not None, r
    doc = json.loads((out / "keypoints3d.json").read_text())
    for entry in doc["frames"]:
        conf = [p[3] for p in entry["keypoints3d"]]
        assert (max(conf) == 0) == (entry["frame"] in failed), entry["frame"]
    assert f"failed {len(failed)}" in printed
    for stage in set(failed.values()):
        assert f"failed at {stage}:" in printed


def test_a_clean_run_exits_0(cap, tmp_path, capsys):
    rc, printed, records = _run(cap, tmp_path / "out", capsys)
    assert rc == EXIT_OK
    _assert_failed(tmp_path / "out", printed, records, {})


def test_corrupt_image_file(cap, tmp_path, capsys):
    bad = cap / "mask" / "02" / f"{BAD:06d}.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(range(256)) * 4)  # a PNG signature, then garbage
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "mask")
    assert rc == EXIT_FRAMES_FAILED
    _assert_failed(tmp_path / "out", printed, records, {BAD: "silhouettes"})
    assert str(bad) in records[BAD]["reason"] and "unreadable image" in records[BAD]["reason"]


def test_a_failed_frame_is_filled_by_tracking_and_still_fails_the_run(cap, tmp_path, capsys):
    """With tracking (the default) a failed frame between tracked ones gets the fitted pose in
    keypoints3d.json (the tracking record lists it as filled), and still counts as failed."""
    bad = cap / "mask" / "02" / f"{BAD:06d}.png"
    bad.write_bytes(b"not a png")
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "mask", track=True)
    assert rc == EXIT_FRAMES_FAILED and "failed 1" in printed
    assert (records[BAD]["status"], records[BAD]["stage"]) == ("failed", "silhouettes")
    tracking = _log(tmp_path / "out")[-1]["tracking"]
    assert BAD in tracking["filled"] + tracking["untracked"]


def test_corrupt_rgb_frame(cap, tmp_path, capsys):
    bad = cap / "images" / "04" / f"{BAD:06d}.jpg"
    bad.write_bytes(bad.read_bytes()[:40])  # a JPEG cut off inside its header
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "subtract")
    assert rc == EXIT_FRAMES_FAILED
    _assert_failed(tmp_path / "out", printed, records, {BAD: "silhouettes"})
    assert str(bad) in records[BAD]["reason"]


def test_corrupt_frame_among_the_adaptive_models_samples(cap):
    """The adaptive background model learns from frames spread over the capture (here all 6): a corrupt
    one is left out of the learning, so only that frame fails, not every frame after the first."""
    bad = cap / "images" / "04" / f"{BAD:06d}.jpg"
    bad.write_bytes(bad.read_bytes()[:40])
    rec = Reconstructor(open_capture(cap), PipelineOptions(silhouettes="adaptive"))
    masks = rec.silhouettes(0)  # learns the models, reading every frame of every camera
    assert len(masks) == len(CAMERAS) and all(m.shape == (120, 160) for m in masks)
    res = rec.keypoints(BAD)
    assert (res.status, res.stage) == ("failed", "silhouettes") and str(bad) in res.reason


def test_empty_silhouette(cap, tmp_path, capsys):
    mask = cap / "mask" / "03" / f"{BAD:06d}.png"
    cv2.imwrite(str(mask), np.zeros((120, 160), np.uint8))
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "mask")
    assert rc == EXIT_FRAMES_FAILED
    _assert_failed(tmp_path / "out", printed, records, {BAD: "hull"})
    assert "empty" in records[BAD]["reason"]


def test_registration_that_finds_no_keypoint(cap, tmp_path, capsys, box_masks):
    """Frame BAD shows a thin pole in every camera: its skeleton is one line, with no legs to tell apart."""
    cams = open_capture(cap).cameras
    for cam, mask in zip(CAMERAS, box_masks(cams, (-0.05, -0.05, 0.2), (0.05, 0.05, 1.8))):
        cv2.imwrite(str(cap / "mask" / cam / f"{BAD:06d}.png"), mask.astype(np.uint8) * 255)
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "mask")
    assert rc == EXIT_FRAMES_FAILED
    _assert_failed(tmp_path / "out", printed, records, {BAD: "registration"})
    assert "end point" in records[BAD]["reason"]


def _write_videos(cap: Path) -> None:
    """Replace the capture's images and masks by one MJPG video per camera (AVI: a cut-off file still
    opens and plays up to the cut)."""
    (cap / "videos").mkdir()
    for cam in CAMERAS:
        frames = [cv2.imread(str(p)) for p in sorted((cap / "images" / cam).glob("*.jpg"))]
        h, w = frames[0].shape[:2]
        writer = cv2.VideoWriter(str(cap / "videos" / f"{cam}.avi"), cv2.VideoWriter_fourcc(*"MJPG"), 30.0, (w, h))
        assert writer.isOpened(), "this OpenCV cannot write MJPG AVI"
        for f in frames:
            writer.write(f)
        writer.release()
    shutil.rmtree(cap / "images")
    shutil.rmtree(cap / "mask")


def test_truncated_video(cap, tmp_path, capsys):
    _write_videos(cap)
    video = cap / "videos" / "02.avi"
    data = video.read_bytes()
    video.write_bytes(data[: len(data) * BAD // FRAMES])  # about the first BAD frames are left
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "subtract")
    assert rc == EXIT_FRAMES_FAILED
    lost = [r["frame"] for r in records if r["status"] == "failed"]
    assert lost and lost == list(range(lost[0], FRAMES)) and lost[0] >= 1  # the frames after the cut
    _assert_failed(tmp_path / "out", printed, records, {f: "silhouettes" for f in lost})
    assert all("02.avi" in r["reason"] and "cannot read frame" in r["reason"] for r in records if r["frame"] in lost)


def test_unexpected_error_in_a_stage(cap, tmp_path, capsys, monkeypatch):
    """An exception that is not hullpose's own (a bug met by odd input) fails that frame only."""
    import hullpose.pipeline as pipeline

    thin = pipeline.thin_listed
    calls = []

    def thin_failing_once(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise ValueError("odd input")
        return thin(*args, **kwargs)

    monkeypatch.setattr(pipeline, "thin_listed", thin_failing_once)
    rc, printed, records = _run(cap, tmp_path / "out", capsys, "--silhouettes", "mask")
    assert rc == EXIT_FRAMES_FAILED
    _assert_failed(tmp_path / "out", printed, records, {1: "thinning"})
    assert records[1]["reason"] == "unexpected ValueError: odd input"


# --- whole-run errors: one line, exit 2, before any frame -------------------------------------------------------
def _no_calibration(cap: Path, tmp_path: Path) -> tuple[list[str], str]:
    (cap / "intri.yml").unlink()
    (cap / "extri.yml").unlink()
    return [str(cap), "-o", str(tmp_path / "out")], "no calibration found"


def _no_cameras(cap: Path, tmp_path: Path) -> tuple[list[str], str]:
    for name in ("intri.yml", "extri.yml"):
        (cap / name).write_text("%YAML:1.0\n---\nnames: []\n")
    return [str(cap), "-o", str(tmp_path / "out")], "'names' is empty"


def _no_capture_folder(cap: Path, tmp_path: Path) -> tuple[list[str], str]:
    return [str(tmp_path / "nowhere"), "-o", str(tmp_path / "out")], "nowhere: not a folder"


def _capture_is_a_file(cap: Path, tmp_path: Path) -> tuple[list[str], str]:
    (tmp_path / "capture.zip").write_bytes(b"PK")
    return [str(tmp_path / "capture.zip"), "-o", str(tmp_path / "out")], "capture.zip: not a folder"


def _output_is_a_file(cap: Path, tmp_path: Path) -> tuple[list[str], str]:
    (tmp_path / "out").write_text("in the way")
    return [str(cap), "-o", str(tmp_path / "out")], "cannot write the output folder"


def _output_under_a_file(cap: Path, tmp_path: Path) -> tuple[list[str], str]:
    (tmp_path / "file").write_text("in the way")
    return [str(cap), "-o", str(tmp_path / "file" / "out")], "cannot write the output folder"


@pytest.mark.parametrize(
    "damage",
    [_no_calibration, _no_cameras, _no_capture_folder, _capture_is_a_file, _output_is_a_file, _output_under_a_file],
    ids=lambda f: f.__name__.strip("_"),
)
def test_whole_run_errors_fail_fast_with_one_line(cap, tmp_path, capsys, damage):
    argv, expected = damage(cap, tmp_path)
    assert main(["run", *argv, "--workers", "1"]) == EXIT_USAGE
    captured = capsys.readouterr()
    lines = [line for line in captured.err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("hullpose: error: ") and expected in lines[0], captured.err
    assert "Traceback" not in captured.err
    assert not (tmp_path / "out" / "log.jsonl").exists() and not (tmp_path / "out" / "keypoints3d.json").exists()
