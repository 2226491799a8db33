"""Tracking against the per-frame method on every frame of the shared captures.

For each capture with ground truth: the per-frame keypoints of every frame (the pipeline from the given
masks, ``hullpose run --no-track``), then the same keypoints tracked (what ``hullpose run`` writes). Per
capture, per frame against tracked: MPJPE, PCK@50, presence, left/right swaps, frames over 100 mm,
acceleration error and the spread of the limb bones' lengths; then the time tracking takes per frame
against the per-frame pipeline's. Prints markdown tables.

    python benchmarks/bench_tracking.py [--captures walk,kick] [--smoothing-hz 6]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from hullpose.cli import known_fps
from hullpose.evaluation import Evaluation, evaluate_arrays
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import read_keypoints
from hullpose.pipeline import PipelineOptions, Reconstructor
from hullpose.tracking import TrackingParams, track

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _per_frame(name: str) -> tuple[list[int], np.ndarray, list, float, float | None, int]:
    """Frames, per-frame keypoints (F, 18, 4), medial points, median pipeline ms per frame, fps and cameras."""
    cap = open_capture(SHARED / name)
    rec = Reconstructor(cap, PipelineOptions())
    rec.keypoints(cap.frames[0])  # warm-up: numba's caches are not part of a frame's time
    results = [rec.keypoints(f) for f in cap.frames]
    kp = np.stack([r.keypoints if r.keypoints is not None else np.full((18, 4), np.nan) for r in results])
    kp[~np.isfinite(kp[..., 3]), 3] = 0
    ms = statistics.median(r.timings["total"] for r in results) * 1000
    return cap.frames, kp, [r.medial for r in results], ms, known_fps(cap)[0], len(cap.cameras)


def _row(name: str, how: str, ev: Evaluation) -> str:
    return (
        f"| {name} | {how} | {ev.mpjpe_mm:.1f} | {100 * ev.pck50:.1f} | {100 * ev.presence:.1f} | {100 * ev.swapped:.1f} "
        f"| {100 * ev.over_100:.1f} | {ev.accel_mm:.1f} | {ev.bone_spread_mm:.1f} |"
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", default="", help="comma-separated capture names (default: all with ground truth)")
    ap.add_argument("--smoothing-hz", type=float, default=TrackingParams.cutoff_hz)
    args = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    names = args.captures.split(",") if args.captures else sorted(p.name for p in SHARED.iterdir() if (p / "gt" / "keypoints3d.json").is_file())
    params = TrackingParams(cutoff_hz=args.smoothing_hz)
    rows, speed = [], []
    for name in names:
        frames, kp, medial, pipeline_ms, fps, cameras = _per_frame(name)
        gf, gk, _ = read_keypoints(SHARED / name / "gt" / "keypoints3d.json")
        gi = {f: i for i, f in enumerate(gf)}
        gt = gk[[gi[f] for f in frames]]
        t0 = time.perf_counter()
        tracked = track(frames, kp, fps, params, medial=medial)
        track_ms = (time.perf_counter() - t0) * 1000 / len(frames)
        rows.append(_row(f"{name} ({cameras} cams)", "per frame", evaluate_arrays(kp, gt, frames=frames)))
        rows.append(_row("", "**tracked**", evaluate_arrays(tracked.keypoints, gt, frames=frames)))
        speed.append(f"| {name} | {len(frames)} | {pipeline_ms:.1f} | {track_ms:.2f} | {100 * track_ms / pipeline_ms:.1f} |")
        print(f"  {name}: done", file=sys.stderr, flush=True)
    print("| capture | keypoints | MPJPE mm | PCK@50 % | presence % | L/R swapped % | frames > 100 mm % | accel. error mm/frame² | bone spread mm |")
    print("|---|---|---|---|---|---|---|---|---|")
    print("\n".join(rows))
    print()
    print("| capture | frames | pipeline ms/frame (median) | tracking ms/frame | tracking / pipeline % |")
    print("|---|---|---|---|---|")
    print("\n".join(speed))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
