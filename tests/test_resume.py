"""Nothing lost, and resumable runs: ``log.jsonl`` keeps every finished frame's keypoints, and
``hullpose run --resume`` carries a killed run on to the very keypoints file an uninterrupted run writes.

One synthetic capture (16 frames at 320x240, ~50 ms a frame, so a run lasts about a second and a kill
after the second record lands mid-run) with one frame that fails (an empty mask), so a failed record is
among those kept. The uninterrupted reference run is made once, in this process.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.cli import EXIT_FRAMES_FAILED, EXIT_OK, EXIT_USAGE, main
from hullpose.errors import ResumeError
from hullpose.io.runlog import keypoints_from_log, keypoints_to_log, read_log
from hullpose.pipeline import FrameResult

FRAMES = 16
BROKEN_FRAME = 1  # among the first two records, which every resume below keeps


def _records(out: Path) -> list[dict]:
    """The frame records of ``out/log.jsonl`` (after its run header), complete lines only."""
    return read_log(out / "log.jsonl")[1]


def _run(capture: Path, out: Path, *extra: str) -> int:
    """``hullpose run`` in this process, frames one after another."""
    return main(["run", str(capture), "-o", str(out), "--workers", "1", *extra])


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("resume") / "walk"
    syn.write_capture(root, motion="walk", frames=FRAMES, cameras=4, size=(320, 240), rgb=False)
    mask = root / "mask" / "01" / f"{BROKEN_FRAME:06d}.png"
    cv2.imwrite(str(mask), np.zeros_like(cv2.imread(str(mask), cv2.IMREAD_GRAYSCALE)))  # an empty silhouette
    return root


@pytest.fixture(scope="module")
def reference(capture) -> Path:
    """The output folder of an uninterrupted run."""
    out = capture.parent / "reference"
    assert _run(capture, out) in (EXIT_OK, EXIT_FRAMES_FAILED)
    return out


@pytest.fixture(scope="module")
def per_frame(capture) -> Path:
    """The output folder of an uninterrupted ``--no-track`` run: keypoints as each frame made them."""
    out = capture.parent / "per_frame"
    assert _run(capture, out, "--no-track") in (EXIT_OK, EXIT_FRAMES_FAILED)
    return out


def _truncated_copy(reference: Path, dst: Path, keep: int) -> bytes:
    """``dst/log.jsonl``: the reference log's header and first ``keep`` records plus half of the next line
    (a run killed mid-write); returns the complete lines' bytes."""
    lines = (reference / "log.jsonl").read_bytes().splitlines(keepends=True)
    dst.mkdir()
    head = b"".join(lines[: 1 + keep])
    (dst / "log.jsonl").write_bytes(head + lines[1 + keep][: len(lines[1 + keep]) // 2])
    return head


def test_reference_is_meaningful(reference):
    records = _records(reference)
    assert [r["frame"] for r in records] == list(range(FRAMES))
    assert records[BROKEN_FRAME]["status"] == "failed" and records[BROKEN_FRAME]["keypoints"] is None
    assert sum(r["status"] != "failed" for r in records) >= FRAMES - 1
    assert {"frame", "stage", "status", "reason", "notes", "timings_ms", "keypoints"} <= set(records[0])


def test_log_keypoints_round_trip_exactly(per_frame, reference):
    """Each record's keypoints rebuild the array bit for bit; written rounded, they are a per-frame run's
    keypoints3d.json (and the tracked run logs the same per-frame keypoints)."""
    doc = json.loads((per_frame / "keypoints3d.json").read_text())
    assert _records(per_frame) == [{**r, "timings_ms": q["timings_ms"]} for r, q in zip(_records(reference), _records(per_frame))]
    for rec, entry in zip(_records(per_frame), doc["frames"]):
        kp = keypoints_from_log(rec["keypoints"])
        if kp is None:
            assert all(p == [None, None, None, 0.0] for p in entry["keypoints3d"])
            continue
        assert kp.shape == (18, 4) and kp.dtype == np.float64
        assert keypoints_to_log(kp) == rec["keypoints"]  # to the log and back: the same floats
        for row, p in zip(kp, entry["keypoints3d"]):
            if row[3] > 0 and np.isfinite(row[:3]).all():
                assert p == [round(float(v), 6) for v in row[:3]] + [round(float(row[3]), 4)]
            else:
                assert p == [None, None, None, 0.0]


def test_missing_keypoints_are_null_as_in_keypoints3d():
    kp = np.full((18, 4), np.nan)
    kp[:, 3] = 0.0
    kp[0] = [0.1 + 0.2, -1e-17, 1 / 3, 0.9]
    rows = keypoints_to_log(kp)
    assert rows[1] == [None, None, None, 0.0] and rows[0] == [0.1 + 0.2, -1e-17, 1 / 3, 0.9]
    back = keypoints_from_log(json.loads(json.dumps(rows)))
    assert back.tobytes() == kp.tobytes() and math.isnan(back[1, 0])
    res = FrameResult.from_record(json.loads(json.dumps(FrameResult(3, "partial", keypoints=kp, timings={"total": 0.25}).log_record())))
    assert res.frame == 3 and res.status == "partial" and res.timings == {"total": 0.25}
    assert res.keypoints.tobytes() == kp.tobytes()


def test_killed_run_resumes_to_identical_keypoints(capture, reference, tmp_path):
    """SIGKILL a real ``hullpose run`` once its log holds 2 frames, then ``--resume`` it."""
    out = tmp_path / "out"
    log = out / "log.jsonl"
    cmd = [sys.executable, "-m", "hullpose", "run", str(capture), "-o", str(out), "--workers", "1"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and proc.poll() is None:
            if log.exists() and log.read_bytes().count(b"\n") >= 3:  # the header and 2 frame records
                break
            time.sleep(0.02)
        finished = proc.poll() is not None
        os.kill(proc.pid, signal.SIGKILL)
    finally:
        proc.wait()
    if finished:  # a machine fast enough to finish first: cut the log back to what a kill would leave
        shutil.rmtree(out)
        _truncated_copy(reference, out, keep=2)
    kept = _records(out)
    assert 2 <= len(kept) < FRAMES and not (out / "keypoints3d.json").exists()
    assert [r["frame"] for r in kept] == list(range(len(kept)))

    assert _run(capture, out, "--resume") == EXIT_FRAMES_FAILED  # the broken frame's failure is kept
    assert (out / "keypoints3d.json").read_bytes() == (reference / "keypoints3d.json").read_bytes()
    assert (out / "skeleton.json").read_bytes() == (reference / "skeleton.json").read_bytes()  # tracking included
    assert (out / "log.jsonl").read_text().splitlines()[-1] == (reference / "log.jsonl").read_text().splitlines()[-1]
    records = _records(out)
    assert [r["frame"] for r in records] == list(range(FRAMES))  # each frame once, in frame order
    assert records[: len(kept)] == kept  # the killed run's records, not made again


def test_resume_ignores_a_truncated_last_line(capture, reference, tmp_path):
    out = tmp_path / "out"
    head = _truncated_copy(reference, out, keep=2)
    assert _run(capture, out, "--resume") == EXIT_FRAMES_FAILED
    assert (out / "keypoints3d.json").read_bytes() == (reference / "keypoints3d.json").read_bytes()
    data = (out / "log.jsonl").read_bytes()
    assert data.startswith(head) and data.endswith(b"\n")  # the half line is gone, not glued to a record
    assert [r["frame"] for r in _records(out)] == list(range(FRAMES))


def test_resume_keeps_only_the_selected_frames(capture, reference, tmp_path):
    """A log holding more frames than this run selects: only the selected ones go into the keypoints."""
    out = tmp_path / "out"
    shutil.copytree(reference, out)
    (out / "keypoints3d.json").unlink()
    before = _records(out)
    assert _run(capture, out, "--resume", "--frames", "2:5", "--no-track") == EXIT_OK
    assert _records(out) == before  # nothing was missing, nothing made again
    doc = json.loads((out / "keypoints3d.json").read_text())
    assert [f["frame"] for f in doc["frames"]] == [2, 3, 4]
    for rec, entry in zip(before[2:5], doc["frames"]):
        assert entry["keypoints3d"][0] == [round(v, 6) for v in rec["keypoints"][0][:3]] + [round(rec["keypoints"][0][3], 4)]


def test_resume_with_other_options_is_refused(capture, reference, tmp_path):
    out = tmp_path / "out"
    _truncated_copy(reference, out, keep=2)
    before = (out / "log.jsonl").read_bytes()
    cmd = [sys.executable, "-m", "hullpose", "run", str(capture), "-o", str(out), "--resume", "--grid-height", "128"]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
    assert proc.returncode == EXIT_USAGE
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("hullpose: error: cannot resume"), proc.stderr
    assert "grid_height: 256 -> 128" in lines[0]
    assert (out / "log.jsonl").read_bytes() == before and not (out / "keypoints3d.json").exists()


def test_resume_from_another_capture_is_refused(capture, reference, tmp_path, capsys):
    other = tmp_path / "other"
    shutil.copytree(capture, other)
    out = tmp_path / "out"
    _truncated_copy(reference, out, keep=2)
    assert _run(other, out, "--resume") == EXIT_USAGE
    err = capsys.readouterr().err
    assert "cannot resume" in err and "capture:" in err


def test_log_without_header_is_refused(reference, tmp_path):
    log = tmp_path / "log.jsonl"
    lines = (reference / "log.jsonl").read_text().splitlines(keepends=True)
    log.write_text("".join(lines[1:3]))
    with pytest.raises(ResumeError, match="no run header"):
        read_log(log)


def test_without_resume_the_log_starts_over(capture, reference, tmp_path):
    out = tmp_path / "out"
    _truncated_copy(reference, out, keep=2)
    assert _run(capture, out, "--frames", "0:3") == EXIT_FRAMES_FAILED
    lines = (out / "log.jsonl").read_text().splitlines()
    assert "run" in json.loads(lines[0]) and [json.loads(line)["frame"] for line in lines[1:-1]] == [0, 1, 2]
    assert "tracking" in json.loads(lines[-1])


def test_resume_without_a_log_runs_everything(capture, reference, tmp_path):
    out = tmp_path / "out"
    assert _run(capture, out, "--resume") == EXIT_FRAMES_FAILED
    assert (out / "keypoints3d.json").read_bytes() == (reference / "keypoints3d.json").read_bytes()


def test_resume_with_worker_processes(capture, reference, tmp_path):
    """The missing frames made in 2 spawned processes give the same file (run_capture, as a script calls it)."""
    from hullpose.cli import known_fps
    from hullpose.io.capture import open_capture
    from hullpose.pipeline import run_capture

    out = tmp_path / "out"
    _truncated_copy(reference, out, keep=5)
    cap = open_capture(capture)
    cap.fps = known_fps(cap)[0]
    seen: list[int] = []
    results = run_capture(cap, out, workers=2, resume=True, on_frame=lambda r: seen.append(r.frame)).results
    assert seen == [r.frame for r in results] == list(range(FRAMES))
    assert (out / "keypoints3d.json").read_bytes() == (reference / "keypoints3d.json").read_bytes()
