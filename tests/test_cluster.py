"""Frames on a Dask cluster: ``run_capture(..., scheduler=...)`` and ``hullpose run --scheduler`` give what
a local run gives, bit for bit.

A real scheduler and two workers (``dask scheduler`` / ``dask worker``, ``--nthreads 1``) are started on
loopback as subprocesses on free ports, once for the module, and stopped at its teardown. The capture (8
frames, 4 cameras, 160x120, masks only) has one camera's mask of one frame emptied, so a failed frame is
among those compared (an empty silhouette).
"""

from __future__ import annotations

import json
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

distributed = pytest.importorskip("distributed")

from hullpose import cluster  # noqa: E402
from hullpose import synthetic as syn  # noqa: E402
from hullpose.cli import EXIT_FRAMES_FAILED, EXIT_USAGE, main  # noqa: E402
from hullpose.errors import CaptureError, HullposeError  # noqa: E402
from hullpose.io.capture import open_capture  # noqa: E402
from hullpose.io.location import local_path  # noqa: E402
from hullpose.pipeline import run_capture  # noqa: E402

FRAMES = 8
BROKEN_FRAME = 3
START_TIMEOUT_S = 60
DASK = Path(sys.executable).with_name("dask")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(procs: list[subprocess.Popen]) -> None:
    """Terminate the processes this module started (by their own handles), last started first (workers
    before their scheduler: a worker whose scheduler has gone may keep trying to reach it), killing any
    that linger."""
    for p in reversed(procs):
        if p.poll() is None:
            p.terminate()
    for p in reversed(procs):
        try:
            p.wait(timeout=15)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(timeout=15)


@pytest.fixture(scope="module")
def scheduler(tmp_path_factory) -> str:
    """The address of a loopback scheduler with two single-thread workers."""
    if not DASK.exists():
        pytest.skip(f"{DASK} not found (dask[distributed] is not installed here)")
    scratch = tmp_path_factory.mktemp("dask")
    address = f"tcp://127.0.0.1:{_free_port()}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "start_new_session": True}
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"], **quiet)]
    try:
        for _ in range(2):
            cmd = [str(DASK), "worker", address, "--nthreads", "1", "--no-nanny", "--no-dashboard", "--local-directory", str(scratch)]
            procs.append(subprocess.Popen(cmd, **quiet))
        with distributed.Client(address, timeout=START_TIMEOUT_S, set_as_default=False) as client:
            client.wait_for_workers(2, timeout=START_TIMEOUT_S)
        yield address
    finally:
        _stop(procs)


@pytest.fixture(scope="module")
def capture(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("cluster") / "walk"
    syn.write_capture(root, motion="walk", frames=FRAMES, cameras=4, size=(160, 120), rgb=False)
    mask = root / "mask" / "02" / f"{BROKEN_FRAME:06d}.png"
    cv2.imwrite(str(mask), np.zeros_like(cv2.imread(str(mask), cv2.IMREAD_GRAYSCALE)))  # an empty silhouette
    return root


@pytest.fixture(scope="module")
def local(capture) -> Path:
    """The output folder of a local run (frames in this process)."""
    out = capture.parent / "local"
    run_capture(_open(capture), out, workers=1)
    return out


def _open(capture: Path):
    """The capture with its frame rate (from gt/meta.json, as ``hullpose run`` reads it), so runs track."""
    from hullpose.cli import known_fps

    cap = open_capture(capture)
    cap.fps = known_fps(cap)[0]
    return cap


def _records(out: Path) -> list[dict]:
    """``log.jsonl`` (header, frame records, tracking record) without the timings, the one thing allowed
    to differ."""
    lines = [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]
    for r in lines:
        r.pop("timings_ms", None)
    return lines


def _same_files(a: Path, b: Path) -> None:
    """The same keypoints3d.json and skeleton.json, byte for byte, and the same log apart from timings."""
    for name in ("keypoints3d.json", "skeleton.json"):
        assert (a / name).read_bytes() == (b / name).read_bytes(), name
    assert _records(a) == _records(b)
    assert "tracking" in _records(a)[-1]  # tracked, in the client, on the gathered results


def test_library_run_on_the_cluster_equals_a_local_run(capture, local, scheduler, tmp_path):
    out = tmp_path / "out"
    seen: list[int] = []
    run = run_capture(_open(capture), out, scheduler=scheduler, batch_frames=3, on_frame=lambda r: seen.append(r.frame))
    results = run.results
    assert seen == [r.frame for r in results] == list(range(FRAMES))
    _same_files(out, local)
    broken = results[BROKEN_FRAME]
    assert broken.status == "failed" and broken.reason and broken.keypoints is None
    assert sum(r.keypoints is not None for r in results) == FRAMES - 1  # the comparison is not of empty results


def test_cli_with_a_file_url_equals_a_local_cli_run(capture, scheduler, tmp_path):
    """One frame a task, so there are more batches (8) than the window holds (2 workers x 2)."""
    here, there = tmp_path / "here", tmp_path / "there"
    assert main(["run", str(capture), "-o", str(here), "--workers", "1", "--quiet"]) == EXIT_FRAMES_FAILED
    url = capture.as_uri()
    assert url.startswith("file://")
    args = ["run", url, "-o", str(there), "--scheduler", scheduler, "--batch-frames", "1", "--quiet"]
    assert main(args) == EXIT_FRAMES_FAILED
    _same_files(there, here)


def test_resume_on_the_cluster(capture, local, scheduler, tmp_path):
    """A log cut after 4 frames, resumed with the cluster making the rest: the local run's files."""
    out = tmp_path / "out"
    out.mkdir()
    lines = (local / "log.jsonl").read_bytes().splitlines(keepends=True)
    (out / "log.jsonl").write_bytes(b"".join(lines[:5]))
    run = run_capture(_open(capture), out, scheduler=scheduler, resume=True)
    assert [r.frame for r in run.results] == list(range(FRAMES))
    _same_files(out, local)


def test_workers_that_cannot_see_the_capture_stop_the_run_with_one_line(capture, scheduler, tmp_path):
    """The workers open capture.root themselves: a path only this machine has is a CaptureError naming
    the worker and the path (here the path is changed after opening, as if the folder were not shared)."""
    cap = open_capture(capture)
    cap.root = tmp_path / "not-shared"
    with pytest.raises(CaptureError, match=r"on worker tcp://127\.0\.0\.1:\d+: .*not-shared: not a folder"):
        run_capture(cap, tmp_path / "out", scheduler=scheduler)


def test_unreachable_scheduler_is_one_clear_error(capture, tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(cluster, "CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"  # nothing listens there
    t = time.monotonic()
    (tmp_path / "lib").mkdir()
    (tmp_path / "lib" / "log.jsonl").write_text("an earlier run's log\n")
    with pytest.raises(HullposeError, match=f"cannot reach the Dask scheduler at {address}"):
        run_capture(open_capture(capture), tmp_path / "lib", scheduler=address)
    assert (tmp_path / "lib" / "log.jsonl").read_text() == "an earlier run's log\n"  # failed before any output
    assert main(["run", str(capture), "-o", str(tmp_path / "cli"), "--scheduler", address]) == EXIT_USAGE
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(err) == 1 and err[0].startswith(f"hullpose: error: cannot reach the Dask scheduler at {address}"), err
    assert time.monotonic() - t < 30


def test_not_an_address(capture, tmp_path):
    with pytest.raises(HullposeError, match="not a Dask scheduler address"):
        run_capture(open_capture(capture), tmp_path, scheduler="no-port-here")


def test_workers_and_scheduler_exclude_each_other(capture, tmp_path):
    with pytest.raises(ValueError, match="exclude each other"):
        run_capture(open_capture(capture), tmp_path, workers=2, scheduler="tcp://127.0.0.1:8786")
    assert main(["run", str(capture), "-o", str(tmp_path), "--workers", "2", "--scheduler", "tcp://127.0.0.1:8786"]) == EXIT_USAGE


class _FakeClient:
    """A client whose tasks run at once on submit; counts the batches in flight (submitted, not read)."""

    def __init__(self, threads: int):
        self.threads, self.in_flight, self.most, self.closed = threads, 0, 0, False

    def nthreads(self) -> dict:
        return {f"w{i}": 1 for i in range(self.threads)}

    def submit(self, fn, *args, pure: bool):
        self.in_flight += 1
        self.most = max(self.most, self.in_flight)
        client, value = self, fn(*args)

        class Done:
            def result(self):
                client.in_flight -= 1
                return value

        return Done()

    def cancel(self, futures) -> None:
        self.in_flight -= len(futures)

    def close(self) -> None:
        self.closed = True


def test_batches_in_flight_are_bounded_and_come_back_in_order(monkeypatch):
    monkeypatch.setattr(cluster, "reconstruct_batch", lambda *task_and_frames: [f * 10 for f in task_and_frames[-1]])
    client = _FakeClient(threads=3)
    stream = cluster.ClusterFrames(client, cluster.batches(list(range(50)), 2), ("task",))
    assert list(stream) == [f * 10 for f in range(50)]
    assert stream.window == 6 and client.most == 6  # 2 per worker thread, never more
    early = cluster.ClusterFrames(_FakeClient(threads=1), cluster.batches(list(range(10)), 1), ("task",))
    assert [next(early) for _ in range(3)] == [0, 10, 20]
    early.close()  # stopped early: the batches still out are cancelled, the client closed
    assert early._client.in_flight == 0 and early._client.closed


class _VersionsClient:
    def __init__(self, versions: dict):
        self.versions = versions

    def get_versions(self, packages):
        return {"workers": {w: {"packages": {"hullpose": v}} for w, v in self.versions.items()}}


def test_workers_need_this_hullpose_version():
    import hullpose

    cluster.check_versions(_VersionsClient({"tcp://a:1": hullpose.__version__}), "tcp://s:1")
    with pytest.raises(HullposeError, match=r"need hullpose .*tcp://b:1: 0\.0\.1.*tcp://c:1: not installed"):
        cluster.check_versions(_VersionsClient({"tcp://a:1": hullpose.__version__, "tcp://b:1": "0.0.1", "tcp://c:1": None}), "tcp://s:1")


def test_scheduler_without_workers_is_one_clear_error(tmp_path):
    if not DASK.exists():
        pytest.skip(f"{DASK} not found (dask[distributed] is not installed here)")
    address = f"tcp://127.0.0.1:{_free_port()}"
    cmd = [str(DASK), "scheduler", "--host", "127.0.0.1", "--port", address.rsplit(":", 1)[1], "--no-dashboard"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < deadline:  # wait until it listens
            with socket.socket() as s:
                if s.connect_ex(("127.0.0.1", int(address.rsplit(":", 1)[1]))) == 0:
                    break
            time.sleep(0.2)
        with pytest.raises(HullposeError, match=f"the Dask scheduler at {address} has no workers"):
            cluster.connect(address, timeout=1.0)
    finally:
        _stop([proc])


def test_batches():
    assert cluster.batches(list(range(7)), 3) == [[0, 1, 2], [3, 4, 5], [6]]
    assert cluster.batches([], 4) == []
    with pytest.raises(ValueError):
        cluster.batches([1], 0)


def test_capture_locations(capture):
    assert local_path(str(capture)) == capture
    assert local_path(capture.as_uri()) == capture
    assert open_capture(capture.as_uri()).frames == open_capture(capture).frames
    with pytest.raises(CaptureError, match="memory://walk: frames are decoded from local files"):
        local_path("memory://walk")
    with pytest.raises(CaptureError, match="nosuchprotocol://x"):
        local_path("nosuchprotocol://x")


def test_cli_defaults_come_from_the_library():
    from hullpose.cli import build_parser

    args = build_parser().parse_args(["run", "cap", "-o", "out"])
    assert args.scheduler is None and args.batch_frames == cluster.DEFAULT_BATCH_FRAMES


def test_worker_refuses_another_capture_at_the_same_path(capture, tmp_path):
    """A worker whose folder at that path has other cameras: a CaptureError, not wrong keypoints."""
    from hullpose.pipeline import PipelineOptions

    with pytest.raises(CaptureError, match="the client's capture has"):
        cluster.reconstruct_batch(str(capture), "+z", "m", PipelineOptions(), ["01", "02"], [], [0])
    res = cluster.reconstruct_batch(str(capture), "+z", "m", PipelineOptions(), ["01", "02", "03", "04"], [], [0, 1])
    assert [r.frame for r in res] == [0, 1] and all(np.isfinite(r.keypoints[:, :3]).any() for r in res)
    fewer = cluster.reconstruct_batch(str(capture), "+z", "m", PipelineOptions(), ["01", "02", "04"], ["03"], [0])  # the client left 03 out
    assert fewer[0].status == "ok" and fewer[0].keypoints.tobytes() != res[0].keypoints.tobytes()
