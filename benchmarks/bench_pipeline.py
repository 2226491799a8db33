"""Accuracy and per-stage speed of the whole per-frame pipeline on the shared captures.

For every capture in ../shared/data with ground truth: MPJPE, PCK@50/100 mm, presence and left/right
swaps of the per-frame keypoints (no tracking), plus the median time of each stage per frame
(silhouettes from masks → hull → thinning → registration). Prints markdown tables.

    python benchmarks/bench_pipeline.py [--step 3] [--captures walk,kick] [--grid-height 256]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hullpose.io.capture import open_capture
from hullpose.evaluation import GROUND_TRUTH, evaluate_arrays, ground_truth_of, per_keypoint_table
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.pipeline import PipelineOptions, Reconstructor
from hullpose.hull.silhouettes import RaggedParams

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"
STAGES = ("silhouettes", "hull", "thinning", "registration", "total")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=int, default=3, help="use every STEP-th frame (default 3)")
    ap.add_argument("--captures", default="", help="comma-separated capture names (default: all)")
    ap.add_argument("--grid-height", type=int, default=PipelineOptions().grid_height)
    ap.add_argument("--thinning", default=PipelineOptions().thinning)
    ap.add_argument("--per-keypoint", action="store_true", help="also print per-keypoint errors")
    ap.add_argument("--no-ragged", action="store_true", help="do not close ragged masks (to measure what the closing does)")
    args = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    names = args.captures.split(",") if args.captures else sorted(p.name for p in SHARED.iterdir() if p.is_dir())
    opts = PipelineOptions(grid_height=args.grid_height, thinning=args.thinning, ragged=RaggedParams(roughness=0.0) if args.no_ragged else RaggedParams())
    acc_rows, speed_rows, per_kp = [], [], {}
    for name in names:
        cap = open_capture(SHARED / name)
        rec = Reconstructor(cap, opts)
        frames = cap.frames[:: args.step]
        rec.keypoints(frames[0])  # warm-up: numba compilation and caches are not part of a frame's time
        results = [rec.keypoints(f) for f in frames]
        t = {s: np.median([r.timings.get(s, np.nan) for r in results]) * 1000 for s in STAGES}
        failed = sum(r.keypoints is None for r in results)
        speed_rows.append((name, len(cap.cameras), len(frames), failed, t))
        if (SHARED / name / GROUND_TRUTH).exists():
            pred = np.stack([r.keypoints if r.keypoints is not None else _missing() for r in results])
            ev = evaluate_arrays(pred, ground_truth_of(SHARED / name, frames))
            acc_rows.append((name, len(frames), ev))
            per_kp[name] = ev.per_keypoint_mm
        print(f"  {name}: done", file=sys.stderr, flush=True)
    print(f"\nAccuracy (per-frame, no tracking; grid height {args.grid_height}, {args.thinning} thinning, one frame in {args.step})\n")
    print("| capture | frames | MPJPE mm | PCK@50 % | PCK@100 % | presence % | L/R swapped % |")
    print("|---|---|---|---|---|---|---|")
    for name, n, ev in acc_rows:
        print(f"| {name} | {n} | {ev.mpjpe_mm:.1f} | {100 * ev.pck50:.1f} | {100 * ev.pck100:.1f} | {100 * ev.presence:.1f} | {100 * ev.swapped:.1f} |")
    print("\nSpeed, median ms per frame by stage (silhouettes = reading and cleaning the given masks)\n")
    print("| capture | cameras | frames | failed | " + " | ".join(STAGES) + " |")
    print("|---|---|---|---|" + "---|" * len(STAGES))
    for name, c, n, failed, t in speed_rows:
        print(f"| {name} | {c} | {n} | {failed} | " + " | ".join(f"{t[s]:.0f}" for s in STAGES) + " |")
    if args.per_keypoint and per_kp:
        print("\nPer-keypoint error, mm\n")
        print(per_keypoint_table(per_kp))
    return 0


def _missing() -> np.ndarray:
    kp = np.full((len(KEYPOINT_NAMES), 4), np.nan)
    kp[:, 3] = 0
    return kp


if __name__ == "__main__":
    sys.exit(main())
