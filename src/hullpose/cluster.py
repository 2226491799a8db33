"""Frames on a Dask cluster: batches of frames go to an existing ``distributed`` scheduler's workers.

The workers open the capture themselves from shared storage (the same path or ``file://`` URL as here),
so only frame numbers go out and :class:`~hullpose.pipeline.FrameResult` objects come back. Batches are
runs of consecutive frames (a video is then read forwards), and at most a few batches per worker thread
are in flight, so memory stays bounded however long the capture. :func:`frames_on_cluster` gives the
results in frame order, like the other frame sources of :func:`hullpose.pipeline.run_capture`.
"""

from __future__ import annotations

import threading
from typing import TYPE_CHECKING, Iterator

from hullpose.errors import CaptureError, HullposeError

if TYPE_CHECKING:
    from distributed import Client

    from hullpose.io.capture import Capture
    from hullpose.pipeline import FrameResult, PipelineOptions, Reconstructor

#: Consecutive frames one task reconstructs: a video is then read forwards, and a task's scheduling and
#: transfer are spread over several frames.
DEFAULT_BATCH_FRAMES = 8
#: Batches in flight per worker thread: one running, one queued so the worker never waits for the client.
BATCHES_PER_THREAD = 2
#: Seconds to wait for the scheduler to answer, and then for its first worker.
CONNECT_TIMEOUT_S = 10.0

# Each worker thread's Reconstructor, kept between batches so the capture is opened (and its clean plates
# or adaptive model prepared) once per thread: a Reconstructor reads videos sequentially and is not
# shared between threads. State of a worker thread only; the client never sets it.
_local = threading.local()


def connect(address: str, timeout: float | None = None) -> "Client":
    """A client of the scheduler at ``address`` that has at least one worker (``timeout``: seconds for
    each, default :data:`CONNECT_TIMEOUT_S`); one clear :class:`HullposeError` if the address is not one,
    the scheduler cannot be reached or it has no workers."""
    from distributed import Client
    from distributed.comm import get_address_host_port

    timeout = CONNECT_TIMEOUT_S if timeout is None else timeout
    try:
        get_address_host_port(address)
    except ValueError as exc:
        raise HullposeError(f"{address!r} is not a Dask scheduler address like tcp://HOST:8786 ({exc})") from None
    try:
        client = Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise HullposeError(f"cannot reach the Dask scheduler at {address} ({_first_line(exc)})") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError):
        client.close()
        raise HullposeError(f"the Dask scheduler at {address} has no workers (waited {timeout:g} s)") from None
    return client


def check_versions(client: "Client", address: str) -> None:
    """Refuse workers whose hullpose is missing or another version than this one's."""
    import hullpose

    workers = client.get_versions(packages=["hullpose"])["workers"]
    wrong = {w: v["packages"].get("hullpose") for w, v in workers.items() if v["packages"].get("hullpose") != hullpose.__version__}
    if wrong:
        seen = ", ".join(f"{w}: {v or 'not installed'}" for w, v in sorted(wrong.items())[:3])
        raise HullposeError(f"workers of {address} need hullpose {hullpose.__version__} ({seen})")


def batches(frames: list[int], size: int) -> list[list[int]]:
    """``frames`` cut into runs of ``size`` (the last one shorter)."""
    if size < 1:
        raise ValueError(f"batch size must be at least 1, got {size}")
    return [frames[i : i + size] for i in range(0, len(frames), size)]


def frames_on_cluster(
    capture: "Capture",
    frames: list[int],
    options: "PipelineOptions",
    address: str,
    batch_frames: int = DEFAULT_BATCH_FRAMES,
) -> "ClusterFrames":
    """The frames' results in frame order, computed by the workers of the Dask scheduler at ``address``.

    Connects (and checks the workers' hullpose version) at once, so an unreachable scheduler fails before
    any output is written; the batches go out as the results are read."""
    parts = batches(frames, batch_frames)
    client = connect(address)
    try:
        check_versions(client, address)
    except BaseException:
        client.close()
        raise
    task = (str(capture.root), capture.cameras.up, capture.cameras.units, options, [c.name for c in capture.cameras], sorted(capture.left_out))
    return ClusterFrames(client, parts, task)


class ClusterFrames:
    """An iterator of the results of ``parts`` (batches of frames), in order; :meth:`close` cancels the
    batches not done yet and closes the client (``run_capture`` closes it when done or on an error).

    At most :data:`BATCHES_PER_THREAD` batches per worker thread are in flight: a sliding window over the
    batches, as :func:`hullpose.pipeline._frames_in_processes` slides over frames."""

    def __init__(self, client: "Client", parts: list[list[int]], task: tuple):
        self._client, self._parts, self._task = client, parts, task
        self.window = max(BATCHES_PER_THREAD * sum(client.nthreads().values()), 2)
        self._pending: dict = {}
        self._results = self._stream()

    def _submit(self, k: int) -> None:
        if k < len(self._parts):
            self._pending[k] = self._client.submit(reconstruct_batch, *self._task, self._parts[k], pure=False)

    def _stream(self) -> Iterator["FrameResult"]:
        for k in range(self.window):
            self._submit(k)
        for k in range(len(self._parts)):
            done = self._pending.pop(k).result()  # waits for batch k; later batches keep running meanwhile
            self._submit(k + self.window)
            yield from done

    def __iter__(self) -> "ClusterFrames":
        return self

    def __next__(self) -> "FrameResult":
        return next(self._results)

    def close(self) -> None:
        if self._pending:
            self._client.cancel(list(self._pending.values()))
            self._pending.clear()
        self._client.close()


def reconstruct_batch(
    root: str, up: str, units: str, options: "PipelineOptions", cameras: list[str], left_out: list[str], frames: list[int]
) -> list["FrameResult"]:
    """Run on a worker: the results of ``frames``, with this thread's Reconstructor of the capture
    (without the cameras the client ``left_out``).

    numba gets one thread here, as in the local worker processes (:func:`hullpose.pipeline._init_worker`):
    a cluster runs one single-thread worker per core, and numba's default of one thread per core in each
    would oversubscribe them. The keypoints do not depend on it."""
    import numba

    numba.set_num_threads(1)  # numba's setting is per calling thread
    rec = _reconstructor(root, up, units, options, cameras, left_out)
    return [rec.keypoints(f) for f in frames]


def _reconstructor(root: str, up: str, units: str, options: "PipelineOptions", cameras: list[str], left_out: list[str]) -> "Reconstructor":
    """This thread's Reconstructor for the capture at ``root`` (made on first use, again when the run
    changes); refuses a capture whose cameras are not the client's (another folder at that path)."""
    from hullpose.io.capture import open_capture
    from hullpose.pipeline import Reconstructor

    key = (root, up, units, options, tuple(left_out))
    if getattr(_local, "key", None) != key:
        try:
            cap = open_capture(root, up=up, units=units, exclude=left_out)
        except HullposeError as exc:  # the capture is not at that path on this machine
            raise CaptureError(f"on {_worker_name()}: {exc}") from None
        seen = [c.name for c in cap.cameras]
        if seen != cameras:
            raise CaptureError(f"{root} on {_worker_name()}: cameras {seen}, but the client's capture has {cameras}")
        if getattr(_local, "rec", None) is not None:
            _local.rec.capture.close()  # the previous run's video readers
        _local.key, _local.rec = key, Reconstructor(cap, options)
    return _local.rec


def _worker_name() -> str:
    """``worker tcp://HOST:PORT`` inside a Dask worker, else ``worker``."""
    try:
        from distributed import get_worker

        return f"worker {get_worker().address}"
    except (ImportError, ValueError):
        return "worker"


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]
