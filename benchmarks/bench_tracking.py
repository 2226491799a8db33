"""Tracking against the per-frame method on every frame of the shared captures.

For each capture with ground truth: the per-frame keypoints of every frame (the pipeline from the given
masks, ``hullpose run --no-track``), then the same keypoints tracked (what ``hullpose run`` writes). Per
capture, per frame against tracked: MPJPE, PCK@50, presence, left/right swaps, frames over 100 mm,
acceleration error and the spread of the limb bones' lengths; then the time tracking takes per frame
against the per-frame pipeline's. Prints markdown tables.

    python benchmarks/bench_tracking.py [--captures walk,kick] [--smoothing-hz 6] [--per-keypoint] [--online [--known-bones]] [--definitions] [--attribution] [--notch-percentile 98] [--max-relative-radius 0.02]
    python benchmarks/bench_tracking.py --synthetic [--frames 40] [--online] [--rings 4] [--camera-heights 1.2,2.4] [--stature 1.5]
    python benchmarks/bench_tracking.py --every 3   # every 3rd frame: the captures at a third of their frame rate

``--synthetic`` measures the same on the package's own capsule body instead (no shared data needed):
every built-in motion, a full turn among them, on rings of 12, 8, 6 and 4 cameras (480x360 px masks;
``--rings`` picks some, ``--camera-heights`` sets the cameras' heights, alternating around a ring, and
``--stature`` the body's height).
``--per-keypoint`` also prints each keypoint's tracked error per capture; ``--online`` also tracks each
capture online (``hullpose run --online``: each frame from the frames before it, at the default lag and
with none) and prints what that costs against the offline track; with ``--known-bones`` also at the
default lag holding the offline track's bones from the first frame (``hullpose run --online --bones``).
``--definitions`` also prints each capture's tracked error once the constant offsets (in the person's
own axes) that the other captures share are taken away: what is left is not a difference of keypoint
definition. ``--attribution`` also
tracks each capture again with one group of its per-frame keypoints replaced by the ground truth's
(where the per-frame method found them, at their confidence): how much of the tracked error that group's
per-frame estimate causes, through the track too (a wrong shoulder misplaces the elbow fitted from it).
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hullpose import synthetic
from hullpose.cli import known_fps
from hullpose.hull.silhouettes import RaggedParams
from hullpose.evaluation import GROUND_TRUTH, Evaluation, evaluate_arrays, ground_truth_of, per_keypoint_table, symmetric_offsets, without_offsets
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import INDEX
from hullpose.pipeline import PipelineOptions, Reconstructor
from hullpose.tracking import TrackingParams, track
from hullpose.tracking.online import OnlineParams, track_online

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


#: Camera rings of the ``--synthetic`` runs.
RINGS = (12, 8, 6, 4)


class PerFrame(NamedTuple):
    """A capture's per-frame results, as tracking takes them."""

    frames: list[int]
    keypoints: np.ndarray  # (F, 18, 4), confidence 0 where missing
    evidence: dict  # ``track``'s ``medial`` and ``hulls``
    pipeline_ms: float  # median per frame
    fps: float | None
    cameras: int
    notes: list[list[str]]  # each frame's pipeline notes


def per_frame(root: Path, options: PipelineOptions = PipelineOptions(), exclude: tuple[str, ...] = (), every: int = 1) -> PerFrame:
    """Every ``every``-th frame of the capture at ``root`` reconstructed from its given masks or images
    (default options), without the cameras named in ``exclude``."""
    cap = open_capture(root, exclude=exclude)
    rec = Reconstructor(cap, options)
    rec.keypoints(cap.frames[0])  # warm-up: numba's caches are not part of a frame's time
    frames = cap.frames[::every]
    results = [rec.keypoints(f) for f in frames]
    kp = np.stack([r.keypoints if r.keypoints is not None else np.full((18, 4), np.nan) for r in results])
    kp[~np.isfinite(kp[..., 3]), 3] = 0
    ms = statistics.median(r.timings["total"] for r in results) * 1000
    evidence = {"medial": [r.medial for r in results], "hulls": [r.hull for r in results]}
    return PerFrame(frames, kp, evidence, ms, known_fps(cap)[0], len(cap.cameras), [r.notes for r in results])


def _row(name: str, how: str, ev: Evaluation) -> str:
    accel = f"{ev.accel_mm:.1f}" if np.isfinite(ev.accel_mm) else "n/a"  # needs three consecutive frames
    return (
        f"| {name} | {how} | {ev.mpjpe_mm:.1f} | {100 * ev.pck50:.1f} | {100 * ev.presence:.1f} | {100 * ev.swapped:.1f} "
        f"| {100 * ev.over_100:.1f} | {accel} | {ev.bone_spread_mm:.1f} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", default="", help="comma-separated capture names (default: all with ground truth)")
    ap.add_argument("--smoothing-hz", type=float, default=TrackingParams.cutoff_hz)
    ap.add_argument("--synthetic", action="store_true", help="the package's synthetic captures instead of the shared ones")
    ap.add_argument("--frames", type=int, default=40, help="frames of each synthetic capture (default 40)")
    ap.add_argument("--rings", default=",".join(map(str, RINGS)), help="with --synthetic: the rings' camera counts (default 12,8,6,4)")
    ap.add_argument("--camera-heights", default="2.0", help="with --synthetic: the cameras' heights, m, alternating around each ring (default 2.0)")
    ap.add_argument("--stature", type=float, default=1.75, help="with --synthetic: the capsule body's height, m (default 1.75)")
    ap.add_argument("--per-keypoint", action="store_true", help="also print each keypoint's tracked error")
    ap.add_argument("--online", action="store_true", help="also track online (default lag, and none) against offline")
    ap.add_argument("--notch-percentile", type=float, default=RaggedParams.notch_percentile, help="ragged masks' closing radius percentile")
    ap.add_argument("--max-relative-radius", type=float, default=RaggedParams.max_relative_radius, help="ragged masks' largest closing radius, a share of their size")
    ap.add_argument("--every", type=int, default=1, metavar="N", help="every N-th frame only: the capture at 1/N of its frame rate")
    ap.add_argument("--definitions", action="store_true", help="also the tracked error left once the constant offsets the other captures share are taken away")
    ap.add_argument("--attribution", action="store_true", help="also the tracked error with each group of per-frame keypoints replaced by the ground truth's")
    ap.add_argument("--known-bones", action="store_true", help="with --online: also online with the offline track's bones held from the first frame")
    args = ap.parse_args(argv)
    options = PipelineOptions(ragged=RaggedParams(notch_percentile=args.notch_percentile, max_relative_radius=args.max_relative_radius))
    if not args.synthetic and not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    params = TrackingParams(cutoff_hz=args.smoothing_hz)
    if args.synthetic:
        with tempfile.TemporaryDirectory() as tmp:
            captures = {}
            heights = [float(h) for h in args.camera_heights.split(",")]
            for motion in synthetic.MOTIONS:
                for cameras in (int(n) for n in args.rings.split(",")):
                    root = Path(tmp) / f"{motion}_{cameras}"
                    synthetic.write_capture(root, motion=motion, frames=args.frames, cameras=synthetic_ring(cameras, heights), rgb=False, height=args.stature)
                    captures[f"{motion}, {cameras}"] = root
            return _report(captures, params, args.per_keypoint, args.online, options, args.every, args.definitions, args.attribution, args.known_bones)
    names = args.captures.split(",") if args.captures else sorted(p.name for p in SHARED.iterdir() if (p / GROUND_TRUTH).is_file())
    return _report({name: SHARED / name for name in names}, params, args.per_keypoint, args.online, options, args.every, args.definitions, args.attribution, args.known_bones)


def synthetic_ring(cameras: int, heights: list[float], size: tuple[int, int] = (480, 360)) -> list:
    """A ring of ``cameras`` cameras of ``size`` pixels around the synthetic capture's centre, the k-th at
    ``heights[k % len(heights)]`` metres (one height: the package's default ring)."""
    rings = [synthetic.ring_cameras(cameras, size=size, height=h) for h in heights]
    return [rings[k % len(rings)][k] for k in range(cameras)]


#: The online runs of ``--online``: (label, lag in seconds).
ONLINE_LAGS = ((f"lag {OnlineParams.lag_s:g} s", OnlineParams.lag_s), ("lag 0", 0.0))


def _online_row(name: str, offline: Evaluation, frames, kp, fps, params, evidence, gt, pipeline_ms: float, bones: np.ndarray | None = None) -> str:
    """One capture's online runs against its offline track: MPJPE, acceleration error, frames over 100 mm,
    bone spread and time, per lag; with ``bones`` (the offline track's), also the default lag holding
    those from the first frame (``hullpose run --online --bones``)."""
    cells = [f"{offline.mpjpe_mm:.1f} / {offline.accel_mm:.1f}"]
    runs = [(lag, params) for _, lag in ONLINE_LAGS]
    if bones is not None:
        runs.append((OnlineParams.lag_s, dataclasses.replace(params, bones=tuple(bones))))
    for lag, run_params in runs:
        t0 = time.perf_counter()
        tracked = track_online(frames, kp, fps, run_params, OnlineParams(lag_s=lag), **evidence)
        ms = (time.perf_counter() - t0) * 1000 / len(frames)
        ev = evaluate_arrays(tracked.keypoints, gt, frames=frames)
        cells.append(f"{ev.mpjpe_mm:.1f} / {ev.accel_mm:.1f} | {100 * ev.over_100:.1f} | {100 * ev.swapped:.1f} | {ev.bone_spread_mm:.1f} | {ms:.1f} ({100 * ms / pipeline_ms:.0f} %)")
    return f"| {name} | " + " | ".join(cells) + " |"


def _warm_up(frames, kp, fps, params: TrackingParams, evidence: dict, online: bool) -> None:
    """Track a capture's first frames once, untimed, so that the first capture's time does not include
    compiling (or loading) the numba kernels, which an edited module recompiles."""
    n = min(len(frames), 12)
    head = {k: v[:n] for k, v in evidence.items()}
    track(frames[:n], kp[:n], fps, params, **head)
    if online:
        track_online(frames[:n], kp[:n], fps, params, **head)


def _report(
    captures: dict[str, Path],
    params: TrackingParams,
    per_keypoint: bool = False,
    online: bool = False,
    options: PipelineOptions = PipelineOptions(),
    every: int = 1,
    definitions: bool = False,
    attribution: bool = False,
    known_bones: bool = False,
) -> int:
    """Run, track and evaluate each capture (every ``every``-th frame); print the tables."""
    rows, speed, per_kp, online_rows, kept, attributed = [], [], {}, [], {}, []
    for name, root in captures.items():
        frames, kp, evidence, pipeline_ms, fps, cameras, _ = per_frame(root, options, every=every)
        if not rows:
            _warm_up(frames, kp, fps, params, evidence, online)
        gt = ground_truth_of(root, frames)
        t0 = time.perf_counter()
        tracked = track(frames, kp, fps, params, **evidence)
        track_ms = (time.perf_counter() - t0) * 1000 / len(frames)
        rows.append(_row(f"{name} ({cameras} cams)", "per frame", evaluate_arrays(kp, gt, frames=frames)))
        tracked_ev = evaluate_arrays(tracked.keypoints, gt, frames=frames)
        rows.append(_row("", "**tracked**", tracked_ev))
        per_kp[name] = tracked_ev.per_keypoint_mm
        kept[name] = (tracked.keypoints, gt, frames, tracked_ev)
        if online:
            bones = tracked.motion.skeleton.lengths if known_bones else None
            online_rows.append(_online_row(name, tracked_ev, frames, kp, fps, params, evidence, gt, pipeline_ms, bones))
        if attribution:
            attributed.append(_attribution_row(name, tracked_ev, frames, kp, fps, params, evidence, gt))
        speed.append(f"| {name} | {len(frames)} | {pipeline_ms:.1f} | {track_ms:.2f} | {100 * track_ms / pipeline_ms:.1f} |")
        print(f"  {name}: done", file=sys.stderr, flush=True)
    print("| capture | keypoints | MPJPE mm | PCK@50 % | presence % | L/R swapped % | frames > 100 mm % | accel. error mm/frame² | bone spread mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print()
    print("| capture | frames | pipeline ms/frame (median) | tracking ms/frame | tracking / pipeline % |")
    print("|---|---|---|---|---|")
    print("\n".join(speed))
    if online:
        labels = [label for label, _ in ONLINE_LAGS] + ([f"lag {OnlineParams.lag_s:g} s, the offline bones"] if known_bones else [])
        head = " | ".join(f"{label}: MPJPE mm / accel. | frames > 100 mm % | L/R swapped % | bone spread mm | ms/frame (of pipeline)" for label in labels)
        print(f"\nOnline against offline\n\n| capture | offline: MPJPE mm / accel. mm/frame² | {head} |")
        print("|---|---|" + "---|" * (5 * len(labels)))
        print("\n".join(online_rows))
    if per_keypoint:
        print("\nPer-keypoint error of the tracked keypoints, mm\n")
        print(per_keypoint_table(per_kp))
    if definitions and len(kept) > 1:
        print("\nLess the constant offsets the other captures share\n")
        print(_definitions_table(kept))
    if attribution:
        print("\nTracked MPJPE (mm) with one group of per-frame keypoints replaced by the ground truth's\n")
        print("| capture | as tracked | " + " | ".join(ATTRIBUTION_GROUPS) + " |")
        print("|---|---|" + "---|" * len(ATTRIBUTION_GROUPS))
        print("\n".join(attributed))
    return 0


#: The groups of keypoints ``--attribution`` replaces, one at a time.
ATTRIBUTION_GROUPS: dict[str, tuple[str, ...]] = {
    "head": ("head",),
    "neck, chest, shoulders": ("neck", "chest", "left_shoulder", "right_shoulder"),
    "elbows": ("left_elbow", "right_elbow"),
    "hands": ("left_hand", "right_hand"),
    "pelvis, hips": ("pelvis", "left_hip", "right_hip"),
    "knees": ("left_knee", "right_knee"),
    "ankles": ("left_ankle", "right_ankle"),
    "feet": ("left_foot", "right_foot"),
}


def with_ground_truth(kp: np.ndarray, gt: np.ndarray, names: tuple[str, ...]) -> np.ndarray:
    """(F, 18, 4) per-frame keypoints with those ``names`` moved onto the (F, 18, 3+) ground truth where
    they were found (confidence kept; a missing one stays missing)."""
    out = np.array(kp, float, copy=True)
    idx = [INDEX[n] for n in names]
    found = out[:, idx, 3] > 0
    out[:, idx, :3] = np.where(found[..., None], np.asarray(gt, float)[:, idx, :3], out[:, idx, :3])
    return out


def _attribution_row(name: str, tracked: Evaluation, frames, kp, fps, params, evidence, gt) -> str:
    """One capture's tracked MPJPE, and again with each of :data:`ATTRIBUTION_GROUPS` from the ground truth."""
    cells = [f"{tracked.mpjpe_mm:.1f}"]
    for names in ATTRIBUTION_GROUPS.values():
        again = track(frames, with_ground_truth(kp, gt, names), fps, params, **evidence)
        cells.append(f"{evaluate_arrays(again.keypoints, gt, frames=frames).mpjpe_mm:.1f}")
    return f"| {name} | " + " | ".join(cells) + " |"


#: Keypoints whose definitions differ most from the ground truth's, reported by ``--definitions``.
DEFINITION_GROUPS = (("head",), ("left_foot", "right_foot"), ("left_hip", "right_hip"), ("left_ankle", "right_ankle"))
#: The body-part centres (not joints), which the reference's behave as centroids of its mesh's vertices.
PART_CENTRES = ("head", "left_foot", "right_foot")


def _definitions_table(kept: dict[str, tuple]) -> str:
    """Per capture, the tracked MPJPE, and what is left of it once each keypoint's constant offset in
    the person's own axes (forward, outward, up; left and right pooled), the median over the *other*
    captures, is taken away: the error that is not a difference of definition between hullpose's
    keypoints and the ground truth's (an offset measured on the capture itself would also take away
    its own errors); and with only the head's and feet's taken away (:data:`PART_CENTRES`)."""
    pooled = {name: symmetric_offsets(ev.per_keypoint_offset_mm) for name, (_, _, _, ev) in kept.items()}
    lines = [
        "| capture | tracked MPJPE mm | less the other captures' constant offsets, mm | less the head's and feet's only, mm | head / feet / hips / ankles less them, mm |",
        "|---|---|---|---|---|",
    ]
    for name, (kp, gt, frames, ev) in kept.items():
        others = {k: np.median([pooled[o][k] for o in pooled if o != name], axis=0) for k in pooled[name]}
        rest = evaluate_arrays(without_offsets(kp, gt, others), gt, frames=frames)
        centres = {k: v if k in PART_CENTRES else np.zeros(3) for k, v in others.items()}
        centres_only = evaluate_arrays(without_offsets(kp, gt, centres), gt, frames=frames)
        parts = " / ".join(f"{np.mean([rest.per_keypoint_mm[k] for k in group]):.0f}" for group in DEFINITION_GROUPS)
        lines.append(f"| {name} | {ev.mpjpe_mm:.1f} | {rest.mpjpe_mm:.1f} | {centres_only.mpjpe_mm:.1f} | {parts} |")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
