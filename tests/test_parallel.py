"""Frames in worker processes: ``run_capture(..., workers=2)`` must give what the sequential run gives.

One small mask-only capture (6 frames, 4 cameras, 160x120) with one camera's mask of frame 2 deleted, run
once in this process and once over 2 spawned processes (module-scoped: the processes' start-up, ~1-2 s,
is paid once).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from hullpose import synthetic as syn
from hullpose.cli import build_parser
from hullpose.io import atomic
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import read_keypoints, write_keypoints
from hullpose.pipeline import MIN_PARALLEL_FRAMES, default_workers, run_capture

FRAMES = list(range(6))
BROKEN_FRAME = 2


def _log(out: Path) -> list[dict]:
    """``log.jsonl``'s records without their timings (the one thing allowed to differ)."""
    records = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()][1:]  # [0]: the run header; the last, tracking's record
    for r in records:
        r.pop("timings_ms", None)
    return records


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The capture, and (results, on_frame calls, output folder) of the sequential and the 2-process run."""
    root = tmp_path_factory.mktemp("parallel") / "walk"
    syn.write_capture(root, motion="walk", frames=len(FRAMES), cameras=4, size=(160, 120), rgb=False)
    (root / "mask" / "01" / f"{BROKEN_FRAME:06d}.png").unlink()
    cap = open_capture(root)
    out = {}
    for workers in (1, 2):
        seen: list[int] = []
        folder = root.parent / f"out{workers}"
        results = run_capture(cap, folder, frames=FRAMES, workers=workers, on_frame=lambda r: seen.append(r.frame)).results
        out[workers] = (results, seen, folder)
    return out


def test_same_keypoints_bit_for_bit(runs):
    (seq, _, seq_dir), (par, _, par_dir) = runs[1], runs[2]
    assert [r.frame for r in par] == [r.frame for r in seq] == FRAMES
    for a, b in zip(seq, par):
        assert (a.keypoints is None) == (b.keypoints is None)
        if a.keypoints is not None:
            assert a.keypoints.tobytes() == b.keypoints.tobytes()
    f1, k1, h1 = read_keypoints(seq_dir / "keypoints3d.json")
    f2, k2, h2 = read_keypoints(par_dir / "keypoints3d.json")
    assert f1 == f2 == FRAMES and h1 == h2
    np.testing.assert_array_equal(k1, k2)
    assert np.isfinite(k1[0, :, :3]).any()  # the comparison is not of two empty results


def test_same_log_records_in_frame_order(runs):
    seq_log, par_log = _log(runs[1][2]), _log(runs[2][2])
    assert par_log == seq_log
    assert [r["frame"] for r in par_log[:-1]] == FRAMES and "tracking" in par_log[-1]
    assert runs[2][1] == runs[1][1] == FRAMES  # on_frame is called in frame order too


def test_a_failing_frame_fails_the_same_way_without_stopping_the_run(runs):
    for workers in (1, 2):
        results = runs[workers][0]
        broken = results[FRAMES.index(BROKEN_FRAME)]
        assert (broken.status, broken.stage) == ("failed", "silhouettes")
        assert "no mask for frame 2" in broken.reason and broken.keypoints is None
        assert all(r.status != "failed" for r in results if r.frame != BROKEN_FRAME)
    assert runs[1][0][BROKEN_FRAME].reason == runs[2][0][BROKEN_FRAME].reason


def test_worker_processes_leave_out_the_same_cameras(runs):
    """Without camera 01, whose mask of frame 2 is missing, frame 2 is made from the 3 others: in the
    worker processes too, which open the capture again."""
    root = runs[1][2].parent / "walk"
    cap = open_capture(root, exclude=["01"])
    seq = run_capture(cap, root.parent / "ex1", frames=FRAMES, workers=1).results
    par = run_capture(cap, root.parent / "ex2", frames=FRAMES, workers=2).results
    assert all(r.status != "failed" for r in seq + par)
    for a, b in zip(seq, par):
        assert a.keypoints.tobytes() == b.keypoints.tobytes()


def test_default_workers():
    cores = len(os.sched_getaffinity(0))
    assert default_workers(MIN_PARALLEL_FRAMES - 1) == 1
    assert default_workers(MIN_PARALLEL_FRAMES) == default_workers(60) == cores


def test_bad_worker_count(tmp_path, synthetic_capture):
    with pytest.raises(ValueError, match="workers"):
        run_capture(open_capture(synthetic_capture), tmp_path, workers=0)


def test_cli_workers_option():
    p = build_parser()
    assert p.parse_args(["run", "cap", "-o", "out"]).workers is None  # None: run_capture uses the usable cores
    assert p.parse_args(["run", "cap", "-o", "out", "--workers", "2"]).workers == 2


def test_keypoints_are_written_atomically(tmp_path, monkeypatch):
    path = tmp_path / "keypoints3d.json"
    kp = np.zeros((1, 18, 4))
    write_keypoints(path, [0], kp)
    before = path.read_text()

    def crash(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(atomic.os, "replace", crash)  # the rename every final file goes through
    with pytest.raises(OSError, match="disk full"):
        write_keypoints(path, [0, 1], np.zeros((2, 18, 4)))
    assert path.read_text() == before  # the old result is intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["keypoints3d.json"]  # no temporary file left
