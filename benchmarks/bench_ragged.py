"""Ragged-mask detection and closing on the shared captures' given masks.

For every capture in ``../shared/data`` with masks, on every ``--step``-th frame, it prints the boundary
roughness of each camera's mask (:func:`hullpose.hull.silhouettes.boundary_roughness`, after the pipeline's
small-hole filling), the share of masks judged ragged (above ``RaggedParams().roughness``), the closing
radii :func:`hullpose.hull.silhouettes.close_ragged` chose, and its time per frame (median ms, the cameras on
the pipeline's worker threads). The threshold sits between the clean captures' largest roughness and the
noisy capture's smallest; this table is what it was chosen from.

Run: ``python benchmarks/bench_ragged.py [--step 5] [--captures NAME ...]``
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from hullpose.io.capture import open_capture
from hullpose.pipeline import Reconstructor
from hullpose.hull.silhouettes import RaggedParams, bounding_rect, boundary_roughness, close_ragged, fill_small_holes

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--step", type=int, default=5, help="every STEP-th frame (default 5)")
    ap.add_argument("--captures", nargs="+", default=None, help="capture names (default: all with masks)")
    ap.add_argument("--data", type=Path, default=SHARED_DATA, help="folder of the shared captures")
    args = ap.parse_args(argv)
    if not args.data.is_dir():
        print(f"shared data not found at {args.data}", file=sys.stderr)
        return 1
    names = args.captures or sorted(p.name for p in args.data.iterdir() if (p / "mask").is_dir())
    params = RaggedParams()
    print(f"ragged above roughness {params.roughness}; closing radius = {params.notch_percentile:g}th percentile of notch half-widths\n")
    print("| capture | masks | roughness min | median | max | ragged % | closing radii px | ms / frame |")
    print("|---|---|---|---|---|---|---|---|")
    for name in names:
        cap = open_capture(args.data / name)
        rec = Reconstructor(cap)
        frac = rec.options.mask_hole_fraction
        rough, radii, times = [], set(), []
        for f in cap.frames[:: args.step]:
            masks = rec._per_camera(lambda i: fill_small_holes(cap.read_mask(i, f), frac))
            rects = [bounding_rect(m) for m in masks]
            rough += [boundary_roughness(m, r) for m, r in zip(masks, rects)]
            t = time.perf_counter()
            _, closed = close_ragged(masks, params, per_mask=rec._per_camera, rects=rects)
            times.append(time.perf_counter() - t)
            radii.update(r for r in closed if r)
        r = np.array(rough)
        shown = ", ".join(str(x) for x in sorted(radii)) or "-"
        print(
            f"| {name} | {len(r)} | {r.min():.3f} | {np.median(r):.3f} | {r.max():.3f} | {100 * np.mean(r > params.roughness):.0f} "
            f"| {shown} | {1000 * np.median(times):.1f} |",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
