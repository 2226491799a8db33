"""The per-frame pipeline and whole-capture runs.

silhouettes → bounding box and visual hull → 3D thinning → skeleton graph → 18-keypoint registration,
and the exports. :class:`Reconstructor` runs the stages for one frame and times each; :func:`run_capture`
streams a capture through it (or through one per worker process, or a Dask cluster's workers), logging
every frame to ``log.jsonl`` (its keypoints too, so a killed run can be resumed from it), then tracks the
gathered per-frame keypoints (:mod:`hullpose.tracking`) into one skeleton.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import os
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Iterator

import numpy as np

from hullpose.body import register
from hullpose.skeleton.anchors import top_peaks
from hullpose.skeleton.medial import medial_points
from hullpose.skeleton.thinning import thin_listed
from hullpose.io.capture import Capture, open_capture
from hullpose.hull.carving import visual_hull
from hullpose.hull.sketch import HullSketch, sketch_of
from hullpose.errors import CaptureError, HullposeError, MissingFrameError, ResumeError
from hullpose.io.keypoints import KEYPOINT_NAMES, write_keypoints
from hullpose.io.runlog import (
    TRACKING_KEY,
    check_same_run,
    header_line,
    keypoints_from_log,
    keypoints_to_log,
    points_from_log,
    points_to_log,
    read_log,
)
from hullpose.io.skeleton_file import write_skeleton
from hullpose.tracking import Tracked, TrackingError, TrackingParams
from hullpose.tracking import track as track_sequence
from hullpose.tracking.online import OnlineParams, OnlineTracker, frame_step
from hullpose.hull.silhouettes import (
    AdaptiveBackground,
    RaggedParams,
    SubtractionParams,
    bounding_rect,
    close_ragged,
    fill_small_holes,
    subtract_confident,
)
from hullpose.hull.volume import DEFAULT_GRID_HEIGHT, Volume

SILHOUETTE_SOURCES = ("auto", "mask", "subtract", "adaptive")
#: The per-frame stages, in pipeline order: the values of ``log.jsonl``'s ``stage`` (besides "done") and
#: the keys of its ``timings_ms`` (besides "total").
FRAME_STAGES = ("silhouettes", "hull", "thinning", "registration")


@dataclass(frozen=True)
class PipelineOptions:
    """Settings of the per-frame pipeline (CLI options map onto these)."""

    #: Voxels along the longest side of the person's bounding box.
    grid_height: int = DEFAULT_GRID_HEIGHT
    #: Where silhouettes come from: given masks, plate subtraction, an adaptive video model, or auto.
    silhouettes: str = "auto"
    #: A voxel survives when inside this many silhouettes (default: all cameras).
    min_views: int | None = None
    #: Test voxel footprints instead of centres when carving.
    conservative: bool = False
    #: Given masks: enclosed holes smaller than this share of the silhouette's area are filled (mask
    #: noise; each such hole would carve a tunnel through the hull).
    mask_hole_fraction: float = 0.001
    #: Ragged silhouettes (noisy segmentation along the whole outline) are closed at their notches' scale.
    ragged: RaggedParams = field(default_factory=RaggedParams)
    #: Thinning algorithm (see :func:`hullpose.skeleton.thinning.thin`).
    thinning: str = "2-subiteration"
    #: Pin the tops of the hull's upward peaks during thinning, so the head always keeps a branch.
    anchor_peaks: bool = True
    subtraction: SubtractionParams = field(default_factory=SubtractionParams)
    #: Silhouettes made from images (plate subtraction, the adaptive model) carry their confidence: up to
    #: this many cameras that are only unsure about a voxel are outvoted by the others (only confident
    #: background carves; see :func:`hullpose.hull.carving.carve_fused`). None: carve with the confident
    #: silhouettes alone, as from given masks.
    unsure_views: int | None = 1

    def __post_init__(self) -> None:
        if self.silhouettes not in SILHOUETTE_SOURCES:
            raise ValueError(f"silhouettes must be one of {SILHOUETTE_SOURCES}, got {self.silhouettes!r}")
        if self.grid_height < 16:
            raise ValueError(f"grid_height must be at least 16, got {self.grid_height}")


@dataclass
class CaptureRun:
    """What :func:`run_capture` made: every frame's own result and the tracked sequence (None if untracked)."""

    results: list["FrameResult"]
    tracked: Tracked | None = None
    #: Why the sequence was not tracked although tracking was asked for ("" otherwise).
    tracking_note: str = ""


@dataclass
class FrameResult:
    """What the pipeline made of one frame."""

    frame: int
    status: str  # "ok", "partial" or "failed"
    reason: str = ""
    stage: str = ""
    keypoints: np.ndarray | None = None  # (18, 4): x, y, z, confidence
    timings: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    #: (M, 3) float32 points along the hull's medial axis (:func:`~hullpose.skeleton.medial.medial_points`),
    #: the hull evidence tracking fits the limbs to; None when the frame got no skeleton.
    medial: np.ndarray | None = None
    #: The hull on a coarse grid (:func:`~hullpose.hull.sketch.sketch_of`), which tracking keeps the arms
    #: inside; None when the frame got no hull.
    hull: HullSketch | None = None

    def log_record(self) -> dict:
        return {
            "frame": self.frame,
            "stage": self.stage,
            "status": self.status,
            "reason": self.reason,
            "notes": self.notes,
            "timings_ms": {k: round(v * 1000, 2) for k, v in self.timings.items()},
            "keypoints": keypoints_to_log(self.keypoints),
            "medial": points_to_log(self.medial),
            "hull": None if self.hull is None else self.hull.to_log(),
        }

    @classmethod
    def from_record(cls, record: dict) -> "FrameResult":
        """The result a ``log.jsonl`` record holds (timings back in seconds), for resumed runs."""
        return cls(
            frame=record["frame"],
            status=record["status"],
            reason=record.get("reason", ""),
            stage=record.get("stage", ""),
            keypoints=keypoints_from_log(record.get("keypoints")),
            timings={k: v / 1000 for k, v in record.get("timings_ms", {}).items()},
            notes=list(record.get("notes", [])),
            medial=points_from_log(record.get("medial")),
            hull=HullSketch.from_log(record.get("hull")),
        )


@dataclass
class FrameSilhouettes:
    """One frame's silhouettes as the hull is carved from them, per camera in camera order."""

    #: The person (given masks, or the confident part of a subtraction), after the ragged closing.
    masks: list[np.ndarray]
    #: The radius (pixels) each mask was closed with for being ragged (0: not ragged).
    closed_px: list[int]
    #: The masks' bounding rectangles (x, y, w, h), before the closing.
    rects: list[tuple]
    #: Silhouettes made from images: the pixels not confidently background (``masks`` inside them), where
    #: the other cameras decide; None for given masks.
    loose: list[np.ndarray] | None = None
    #: The loose silhouettes' bounding rectangles.
    loose_rects: list[tuple] | None = None


class Reconstructor:
    """Runs the pipeline stages on frames of one capture.

    The clean plates (or the adaptive background model) are prepared once, on first use.
    """

    def __init__(self, capture: Capture, options: PipelineOptions = PipelineOptions()):
        self.capture = capture
        self.options = options
        self.source = self._silhouette_source()
        self._plates: list[np.ndarray] | None = None
        self._adaptive: list[AdaptiveBackground] | None = None

    def _silhouette_source(self) -> str:
        cap, want = self.capture, self.options.silhouettes
        if want == "auto":
            if cap.has_masks:
                return "mask"
            if cap.has_images and cap.has_backgrounds:
                return "subtract"
            if cap.has_images:
                return "adaptive"
            raise CaptureError(f"{cap.root}: no masks, images or videos to make silhouettes from")
        if want == "mask" and not cap.has_masks:
            raise CaptureError(f"{cap.root}: --silhouettes mask, but not every camera has mask/<cam>/ files")
        if want in ("subtract", "adaptive") and not cap.has_images:
            raise CaptureError(f"{cap.root}: --silhouettes {want} needs images/<cam>/ or videos/<cam>.* for every camera")
        if want == "subtract" and not cap.has_backgrounds:
            raise CaptureError(f"{cap.root}: --silhouettes subtract needs a clean plate background/<cam>.* for every camera")
        return want

    # --- stages ---------------------------------------------------------------------------------------
    #: Worker threads of :meth:`silhouettes`, made on first use (one per CPU core, at most one per camera).
    _pool: ThreadPoolExecutor | None = None

    def _per_camera(self, fn: Callable[[int], np.ndarray], n: int | None = None) -> list[np.ndarray]:
        """``[fn(i) for i in range(n)]`` (default: one per camera), the cameras spread over a few threads.

        PNG/JPEG decoding (``cv2.imread``), video decoding and the OpenCV image operations release the GIL,
        so the cameras' silhouettes are made concurrently. Measured on the shared 8-camera 1600x1200
        captures over 2 cores (median ms per frame, plain loop -> threads): given masks 36 -> 22 (PNG
        decoding dominates), plate subtraction 262 -> 198 and 264 -> 210; the adaptive model is no faster
        (326 -> 337, within noise: MOG2 already runs in parallel inside OpenCV). Results come back in camera
        order, and the first failing camera (by index) raises, as in a plain loop.
        """
        n = len(self.capture.cameras) if n is None else n
        workers = min(n, len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1)
        if workers <= 1:
            return [fn(i) for i in range(n)]
        if self._pool is None:
            self._pool = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="hullpose-silhouettes")
        return list(self._pool.map(fn, range(n)))

    def silhouettes(self, frame: int) -> list[np.ndarray]:
        """One boolean silhouette per camera for ``frame``."""
        return self.silhouettes_and_closing(frame)[0]

    def silhouettes_and_closing(self, frame: int) -> tuple[list[np.ndarray], list[int], list[tuple]]:
        """The silhouettes, the radius (pixels) each was closed with for being ragged (0: not ragged), and
        their bounding rectangles (computed once: see :func:`hullpose.hull.silhouettes.bounding_rect`)."""
        s = self.frame_silhouettes(frame)
        return s.masks, s.closed_px, s.rects

    def frame_silhouettes(self, frame: int) -> FrameSilhouettes:
        """What :meth:`hull` carves ``frame`` with (see :class:`FrameSilhouettes`)."""
        cap = self.capture
        loose = None
        if self.source == "mask":
            frac = self.options.mask_hole_fraction

            def read(i: int) -> tuple[np.ndarray, tuple]:
                m = cap.read_mask(i, frame)  # a fresh boolean array already (binarize_mask would only copy it)
                rect = bounding_rect(m)
                return fill_small_holes(m, frac, rect), rect  # filling holes stays inside the rectangle

            masks, rects = map(list, zip(*self._per_camera(read)))
        else:
            self._prepare_backgrounds()
            masks, loose = map(list, zip(*self._per_camera(lambda i: self._confident(i, frame))))
            rects = self._per_camera(lambda i: bounding_rect(masks[i]))
            loose = loose if self.options.unsure_views is not None else None
        masks, closed_px = close_ragged(masks, self.options.ragged, per_mask=self._per_camera, rects=rects)
        if loose is None:
            return FrameSilhouettes(masks, closed_px, rects)  # closings stay inside the rectangles
        loose = [lm | m if r else lm for lm, m, r in zip(loose, masks, closed_px)]  # a ragged closing may leave loose
        return FrameSilhouettes(masks, closed_px, rects, loose, self._per_camera(lambda i: bounding_rect(loose[i])))

    def _prepare_backgrounds(self) -> None:
        """The clean plates, or the adaptive models, made once (before the cameras' threads use them)."""
        if self.source == "subtract" and self._plates is None:
            self._plates = self._per_camera(self.capture.read_background)
        if self.source == "adaptive" and self._adaptive is None:
            self._adaptive = self._learn_adaptive()

    def _confident(self, cam: int, frame: int) -> tuple[np.ndarray, np.ndarray]:
        """One camera's confident and not-confidently-background silhouettes from its image."""
        image = self.capture.read_image(cam, frame)
        if self.source == "subtract":
            return subtract_confident(image, self._plates[cam], self.options.subtraction)
        return self._adaptive[cam].apply_confident(image)

    def _learn_adaptive(self, samples: int = 60) -> list[AdaptiveBackground]:
        """Each camera's background model, learnt from up to ``samples`` frames spread over the capture.

        A sample frame that cannot be read is left out (that frame fails on its own when its turn comes),
        so one damaged image does not fail every frame of the run."""
        frames = self.capture.frames
        pick = [frames[int(k)] for k in np.linspace(0, len(frames) - 1, num=min(samples, len(frames)))]
        models = [AdaptiveBackground(history=len(pick), params=self.options.subtraction) for _ in self.capture.cameras]
        for i, model in enumerate(models):
            for f in pick:
                try:
                    image = self.capture.read_image(i, f)
                except CaptureError:
                    continue
                model.learn(image)
        return models

    def hull(
        self,
        masks: list[np.ndarray],
        closed_px: list[int] | None = None,
        rects: list[tuple] | None = None,
        loose: list[np.ndarray] | None = None,
        loose_rects: list[tuple] | None = None,
    ) -> Volume:
        """The visual hull; ``closed_px``, ``rects``: the radius each mask was closed with already and the
        masks' bounding rectangles, if known; ``loose``, ``loose_rects``: the pixels not confidently
        background and their rectangles (see ``visual_hull``)."""
        o = self.options
        return visual_hull(
            self.capture.cameras,
            masks,
            grid_height=o.grid_height,
            min_views=o.min_views,
            conservative=o.conservative,
            closed_px=closed_px,
            rects=rects,
            loose=loose,
            loose_rects=loose_rects,
            tolerance=o.unsure_views or 0,
        )

    def frame_hull(self, frame: int) -> Volume:
        """The visual hull of ``frame`` from its silhouettes."""
        s = self.frame_silhouettes(frame)
        return self.hull(s.masks, s.closed_px, s.rects, s.loose, s.loose_rects)

    def skeleton(self, volume: Volume) -> Volume:
        """The thinned hull; its ``meta["listed"]`` keeps the voxel lists the thinning made on the way
        (:class:`~hullpose.skeleton.thinning.Thinned`), which registration reads instead of the grids."""
        anchors = top_peaks(volume.occupancy, self.capture.cameras.up_vector) if self.options.anchor_peaks else None
        t = thin_listed(volume.occupancy, method=self.options.thinning, fixed=anchors)
        return volume.with_occupancy(t.skeleton, kind="skeleton", listed=t)

    def keypoints(self, frame: int) -> FrameResult:
        """Run every stage on one frame; never raises for a bad frame (an unreadable file, an empty
        silhouette, a registration that finds no keypoint, or an unexpected error in a stage): the result
        is then ``failed``, with the stage and the reason."""
        res = FrameResult(frame, "failed")
        stage = "silhouettes"
        try:
            t = time.perf_counter()
            sil = self.frame_silhouettes(frame)
            res.timings["silhouettes"] = time.perf_counter() - t
            if any(sil.closed_px):
                n = sum(1 for r in sil.closed_px if r)
                res.notes.append(f"ragged silhouettes closed, radius {max(sil.closed_px)} px ({n} of {len(sil.masks)} cameras)")
            stage = "hull"
            t = time.perf_counter()
            hull = self.hull(sil.masks, sil.closed_px, sil.rects, sil.loose, sil.loose_rects)
            res.timings["hull"] = time.perf_counter() - t
            res.notes += hull.meta.get("box_notes", [])
            stage = "thinning"
            t = time.perf_counter()
            skel = self.skeleton(hull)
            listed = skel.meta["listed"]
            res.medial = medial_points(listed.voxels, skel)  # what tracking keeps of the hull
            res.hull = sketch_of(hull, listed=(listed.surface, listed.even))
            res.timings["thinning"] = time.perf_counter() - t
            stage = "registration"
            t = time.perf_counter()
            reg = register(skel, hull, up=self.capture.cameras.up_vector, listed=listed)
            res.timings["registration"] = time.perf_counter() - t
            res.notes += reg.notes
            _registered(res, reg.keypoints, reg.reason)
        except MissingFrameError as exc:  # a camera lacks this frame: it is skipped (failed, with a note), the run goes on
            res.stage, res.reason = stage, str(exc)
            res.notes.append("skipped: a camera lacks this frame")
        except HullposeError as exc:
            res.stage, res.reason = stage, str(exc)
        except Exception as exc:  # noqa: BLE001 -- one odd frame must not end a long run; the log keeps why
            res.stage, res.reason = stage, f"unexpected {type(exc).__name__}: {exc}"
        res.timings["total"] = sum(v for k, v in res.timings.items() if k != "total")
        return res


def _registered(res: FrameResult, keypoints: np.ndarray, reason: str) -> None:
    """Fill ``res`` from a registration: ``ok`` (every keypoint), ``partial`` (some), or ``failed`` at the
    registration stage when it found none (keypoints None, as for a frame failed earlier)."""
    found = keypoints[:, 3] > 0
    res.reason = reason
    if not found.any():
        res.status, res.stage, res.keypoints = "failed", "registration", None
        return
    res.status, res.stage, res.keypoints = ("ok" if found.all() else "partial"), "done", keypoints


def carve_frame(capture_path: str | Path, frame: int, grid_height: int = DEFAULT_GRID_HEIGHT, **options) -> Volume:
    """The visual hull of one frame of a capture folder (convenience for scripts and benchmarks)."""
    cap = open_capture(capture_path)
    rec = Reconstructor(cap, PipelineOptions(grid_height=grid_height, **options))
    return rec.frame_hull(frame)


def parse_frames(spec: str | None, available: list[int]) -> list[int]:
    """Frames selected by ``START:STOP[:STEP]`` (Python slice semantics on frame indices) or ``N``."""
    if not spec:
        return list(available)
    try:
        if ":" in spec:
            parts = [int(p) if p.strip() else None for p in spec.split(":")]
            if len(parts) > 3:
                raise ValueError
            start, stop, step = (parts + [None, None])[:3]
            lo = available[0] if start is None else start
            hi = available[-1] + 1 if stop is None else stop
            wanted = set(range(lo, hi, step or 1))
        else:
            wanted = {int(spec)}
    except ValueError:
        raise HullposeError(f"--frames must look like START:STOP[:STEP] or N, got {spec!r}") from None
    chosen = [f for f in available if f in wanted]
    if not chosen:
        raise HullposeError(f"--frames {spec} selects none of the capture's frames ({available[0]}..{available[-1]})")
    return chosen


#: Below this many frames ``workers=None`` stays in this process: starting a worker and loading numba's
#: caches (~1-2 s each) would cost more than the frames.
MIN_PARALLEL_FRAMES = 4

# The worker process's Reconstructor, set once by :func:`_init_worker`. Module-level state of a pool worker
# process only (each spawned worker has its own copy; the parent process never sets it): the usual way for
# a process pool's workers to keep what their initializer built, and acceptable there.
_worker_rec: Reconstructor | None = None


def default_workers(n_frames: int) -> int:
    """Worker processes for ``n_frames`` frames: the usable cores, or 1 when there are too few frames for
    the processes' start-up to pay off."""
    if n_frames < MIN_PARALLEL_FRAMES:
        return 1
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def _init_worker(root: str, up: str, units: str, options: PipelineOptions, exclude: tuple[str, ...] = ()) -> None:
    """Pool initializer: open the capture once and build this process's Reconstructor.

    numba gets one thread per process, so N processes on N cores do not oversubscribe them."""
    global _worker_rec
    import numba

    numba.set_num_threads(1)
    _worker_rec = Reconstructor(open_capture(root, up=up, units=units, exclude=exclude), options)


def _worker_frame(frame: int) -> FrameResult:
    """Reconstruct one frame in a worker process (with the Reconstructor its initializer built)."""
    assert _worker_rec is not None, "the pool's initializer did not run"
    return _worker_rec.keypoints(frame)


def _frames_in_processes(
    capture: Capture, frames: list[int], options: PipelineOptions, workers: int
) -> Iterator[FrameResult]:
    """The frames' results in frame order, computed in ``workers`` spawned processes.

    Spawn, not fork: numba's OpenMP threads do not survive a fork. At most ``2 * workers`` frames are in
    flight (a sliding window), so memory stays bounded however long the capture; results that finish out
    of order wait in a buffer until their turn.
    """
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    init = (str(capture.root), capture.cameras.up, capture.cameras.units, options, tuple(capture.left_out))
    ctx = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_init_worker, initargs=init)
    try:
        window = 2 * workers
        pending = {i: pool.submit(_worker_frame, f) for i, f in enumerate(frames[:window])}
        for i in range(len(frames)):
            res = pending.pop(i).result()  # waits for frame i; later frames keep running meanwhile
            nxt = i + window
            if nxt < len(frames):
                pending[nxt] = pool.submit(_worker_frame, frames[nxt])
            yield res
    finally:  # stopped early (an error, Ctrl-C): drop the frames not started rather than finish them
        pool.shutdown(wait=True, cancel_futures=True)


def _frames_here(rec: Reconstructor, frames: list[int]) -> Iterator[FrameResult]:
    """The frames' results in frame order, computed one after another in this process."""
    for f in frames:
        yield rec.keypoints(f)


def run_header(capture: Capture, options: PipelineOptions) -> dict:
    """What a run's frames are made from (the ``log.jsonl`` header): a resumed run must match it."""
    header = {
        "capture": str(Path(capture.root).resolve()),
        "up": capture.cameras.up,
        "units": capture.cameras.units,
        "options": dataclasses.asdict(options),
    }
    if capture.left_out:  # only then: logs of runs with every camera stay resumable across versions
        header["cameras_left_out"] = sorted(capture.left_out)  # not why: the frames are the same either way
    return header


def _resume_log(path: Path, run: dict, frames: list[int]) -> dict[int, FrameResult] | None:
    """The results ``path`` already holds for ``frames``, after checking it was made the same way; cuts off
    a last line cut short, so new records append cleanly. None: no log (or not even its header) to resume."""
    if not path.exists():
        return None
    logged, records, end = read_log(path)
    if logged is None:
        return None
    check_same_run(path, logged, run)
    with open(path, "r+b") as f:
        f.truncate(end)
    wanted = set(frames)
    return {r["frame"]: _logged_result(path, r) for r in records if r["frame"] in wanted}


def _logged_result(path: Path, record: dict) -> FrameResult:
    """The result of one ``log.jsonl`` record, or a :class:`ResumeError` naming the log and the frame if
    the record is damaged (a missing field, keypoints that are not 18 rows of 4 numbers)."""
    try:
        res = FrameResult.from_record(record)
        if not isinstance(res.status, str) or (res.keypoints is not None and res.keypoints.shape != (18, 4)):
            raise ValueError
    except (KeyError, TypeError, ValueError, AttributeError):
        raise ResumeError(f"cannot resume from {path}: the record of frame {record['frame']} is damaged; run without --resume") from None
    return res


def _merged(frames: list[int], done: dict[int, FrameResult], stream: Iterator[FrameResult]) -> Iterator[tuple[FrameResult, bool]]:
    """Every frame's result in frame order, each with whether it is new: logged ones from ``done``, the
    others from ``stream`` (which yields the frames not in ``done``, in order)."""
    for f in frames:
        yield (done[f], False) if f in done else (next(stream), True)


def run_capture(
    capture: Capture,
    out_dir: Path,
    *,
    frames: Iterable[int] | None = None,
    options: PipelineOptions = PipelineOptions(),
    on_frame: Callable[[FrameResult], None] | None = None,
    workers: int | None = 1,
    resume: bool = False,
    track: bool = True,
    tracking: TrackingParams = TrackingParams(),
    online: OnlineParams | None = None,
    scheduler: str | None = None,
    batch_frames: int | None = None,
) -> CaptureRun:
    """Reconstruct frames of a capture into ``out_dir``: ``keypoints3d.json``, ``skeleton.json`` and ``log.jsonl``.

    Each frame is reconstructed on its own (:meth:`Reconstructor.keypoints`, its record in ``log.jsonl``);
    then, with ``track``, the gathered per-frame keypoints are tracked (:func:`hullpose.tracking.track`): the
    keypoints file holds the tracked skeleton, ``skeleton.json`` its bone lengths and joint rotations, and a
    last ``{"tracking": ...}`` line of the log says which frames were relabelled, filled or reinitialised.
    Without ``track`` (or when the sequence cannot be tracked, which the result's ``tracking_note`` says),
    the keypoints file holds the per-frame keypoints and no ``skeleton.json`` is written.
    ``online``: track each frame as its result arrives, from the frames before it only
    (:class:`~hullpose.tracking.online.OnlineTracker`: what a live run gives), instead of the whole
    sequence at the end.
    ``workers``: processes the frames are spread over (frames are independent); 1 (the default) = one
    after another in this process; ``None`` = the usable cores (1 for fewer than
    :data:`MIN_PARALLEL_FRAMES` frames), which is what ``hullpose run`` does. Worker processes are
    spawned, so a script that asks for them must guard its entry point with
    ``if __name__ == "__main__":``, as Python's multiprocessing requires.
    The results, the log (in frame order) and ``on_frame`` calls (in frame order) are the same either way,
    apart from the timings; worker processes reopen the capture from ``capture.root``.

    ``resume``: keep the frames an existing ``out_dir/log.jsonl`` already holds (a killed run's), reconstruct
    only the others and append their records; the keypoints file is then the one an uninterrupted run
    writes. Raises :class:`~hullpose.errors.ResumeError` if the log was made from another capture or with
    other options. Without ``resume`` an existing log is overwritten.

    ``scheduler``: the address of a Dask scheduler (``tcp://HOST:8786``) whose workers reconstruct the
    frames instead, ``batch_frames`` consecutive frames a task (default
    :data:`hullpose.cluster.DEFAULT_BATCH_FRAMES`); they open the capture from ``capture.root``, which must
    be the same folder on every machine, and need this hullpose version. Excludes ``workers`` > 1. The
    results are gathered here, in frame order, and tracked here, as in a local run.
    """
    out_dir = _output_folder(out_dir)
    frames = list(capture.frames if frames is None else frames)
    log_path = out_dir / "log.jsonl"
    run = run_header(capture, options)
    kept = _resume_log(log_path, run, frames) if resume else None
    done = kept or {}
    todo = [f for f in frames if f not in done]
    if scheduler is not None and workers not in (1, None):
        raise ValueError(f"workers={workers} and a scheduler exclude each other: the cluster's workers run the frames")
    workers = _worker_count(workers, len(todo))
    rec = Reconstructor(capture, options)  # checks the silhouette source here, before any process starts
    stream = _frame_stream(rec, todo, workers, scheduler, batch_frames)
    results: list[FrameResult] = []
    live = _LiveTrack(capture, tracking, online, frames) if track and online is not None else None
    with open(log_path, "w" if kept is None else "a") as log, contextlib.closing(stream):  # closing: stops the workers early on an error
        if kept is None:
            log.write(header_line(run))
            log.flush()
        for res, new in _merged(frames, done, stream):
            results.append(res)
            if new:
                log.write(json.dumps(res.log_record()) + "\n")
                log.flush()
            if live is not None:
                live.feed(res)
            if on_frame is not None:
                on_frame(res)
        if live is not None:
            tracked, note = live.finish() if results else (None, "")
        else:
            tracked, note = _track(results, capture, tracking) if track and results else (None, "")
        if tracked is not None:
            log.write(json.dumps({TRACKING_KEY: tracked.summary()}) + "\n")
    _write_results(out_dir, results, tracked, capture)
    return CaptureRun(results, tracked, note)


def _write_results(out_dir: Path, results: list[FrameResult], tracked: Tracked | None, capture: Capture) -> None:
    """``keypoints3d.json`` (tracked, or per frame) and ``skeleton.json`` (tracked runs only), atomically."""
    meta = {"units": capture.cameras.units, "up": capture.cameras.up, "fps": capture.fps}
    if tracked is not None:
        write_skeleton(out_dir / "skeleton.json", tracked.motion, **meta)
    else:
        (out_dir / "skeleton.json").unlink(missing_ok=True)  # a per-frame run's folder holds no stale skeleton
    kp = _per_frame_keypoints(results) if tracked is None else tracked.keypoints
    write_keypoints(out_dir / "keypoints3d.json", [r.frame for r in results], kp, **meta)


def _track(results: list[FrameResult], capture: Capture, params: TrackingParams) -> tuple[Tracked | None, str]:
    """The tracked sequence of the per-frame results, or None and why not."""
    try:
        medial, hulls = [r.medial for r in results], [r.hull for r in results]
        return track_sequence([r.frame for r in results], _per_frame_keypoints(results), capture.fps, params, medial=medial, hulls=hulls), ""
    except TrackingError as exc:
        return None, f"not tracked, keypoints are per frame: {exc}"
    except Exception as exc:  # a fault in tracking must not lose the run: its frames stand as they are
        return None, f"not tracked, keypoints are per frame: tracking failed (unexpected {type(exc).__name__}: {exc})"


class _LiveTrack:
    """The online tracker fed each frame's result as it arrives; a fault stops it, not the run."""

    def __init__(self, capture: Capture, params: TrackingParams, online: OnlineParams, frames: list[int]) -> None:
        self.tracker = OnlineTracker(capture.fps, params, online, step=frame_step(frames))
        self.failure = ""

    def feed(self, res: FrameResult) -> None:
        if self.failure:
            return
        try:
            self.tracker.update(res.frame, res.keypoints, res.medial, res.hull)
        except Exception as exc:  # a fault in tracking must not lose the run: its frames stand as they are
            self.failure = f"tracking failed (unexpected {type(exc).__name__}: {exc})"

    def finish(self) -> tuple[Tracked | None, str]:
        """The tracked sequence, or None and why not."""
        if not self.failure:
            try:
                self.tracker.finish()
                tracked = self.tracker.result()
            except Exception as exc:
                self.failure = f"tracking failed (unexpected {type(exc).__name__}: {exc})"
            else:
                if len(tracked.motion.frames):
                    return tracked, ""
                self.failure = "no frame could be tracked (some bone was never seen)"
        return None, f"not tracked, keypoints are per frame: {self.failure}"


def _output_folder(out_dir: Path) -> Path:
    """``out_dir``, created if missing; a :class:`HullposeError` naming it if it cannot be written
    (checked by writing a probe file, before any frame is made)."""
    out_dir = Path(out_dir)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=out_dir, prefix=".hullpose-probe-"):
            pass
    except OSError as exc:
        raise HullposeError(f"{out_dir}: cannot write the output folder ({exc.strerror or exc})") from None
    return out_dir


def _frame_stream(rec: Reconstructor, frames: list[int], workers: int, scheduler: str | None, batch_frames: int | None) -> Iterator[FrameResult]:
    """The frames' results in frame order: from a Dask cluster, worker processes, or this process."""
    if scheduler is not None and frames:
        from hullpose.cluster import DEFAULT_BATCH_FRAMES, frames_on_cluster

        return frames_on_cluster(rec.capture, frames, rec.options, scheduler, batch_frames or DEFAULT_BATCH_FRAMES)
    if workers == 1:
        return _frames_here(rec, frames)
    return _frames_in_processes(rec.capture, frames, rec.options, workers)


def _worker_count(workers: int | None, n_frames: int) -> int:
    """How many processes ``run_capture`` uses for ``n_frames`` frames (``None``: :func:`default_workers`)."""
    workers = default_workers(n_frames) if workers is None else workers
    if workers < 1:
        raise ValueError(f"workers must be at least 1, got {workers}")
    return min(workers, n_frames) or 1  # no idle processes for a short selection


def _per_frame_keypoints(results: list[FrameResult]) -> np.ndarray:
    """(F, 18, 4) the results' keypoints in their order (confidence 0 and NaN for a failed frame)."""
    kp = np.full((len(results), len(KEYPOINT_NAMES), 4), np.nan)
    kp[..., 3] = 0
    for i, r in enumerate(results):
        if r.keypoints is not None:
            kp[i] = r.keypoints
    return kp
