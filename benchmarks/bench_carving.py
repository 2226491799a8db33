"""Benchmark the visual hull: bounding box, carving kernel and the whole ``visual_hull`` per frame.

On the shared captures (``../shared/data``: the 8-camera ``walk``, ``jumping_jacks``, ``squat``, ``kick``,
``dance_noisy``, the 6-camera ``walk_left_6cam_distorted`` and the 4-camera ``run_4cam``), at grid heights 128,
256 and 384, for ``--frames`` frames spread over each capture. Per frame and setting it takes the median of
``--repeats`` runs; the table shows the median over frames. Masks are read and binarised before timing.

Columns
-------
bbox ms        :func:`hullpose.hull.volume.bounding_box` (silhouette rectangles, frustum polytope by one LP + qhull)
carve ms 1T    :func:`hullpose.hull.carving.carve` on the grid ``visual_hull`` chose, numba limited to 1 thread
carve ms NT    the same with all numba threads (``numba.config.NUMBA_NUM_THREADS``)
hull ms NT     :func:`hullpose.hull.carving.visual_hull` end to end (box, grid, mask preparation, carving), all threads

A warm-up run per capture keeps numba compilation / cache loading out of the times. ``--conservative``
times the conservative (footprint) test instead of the centre test.

Run: ``python benchmarks/bench_carving.py [--frames 5] [--repeats 3] [--grid 128 256 384] [--captures walk kick]
[--conservative]``

The machine may be shared: compare versions in one run, interleaved, by their medians.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numba
import numpy as np

from hullpose.io.capture import open_capture
from hullpose.hull.carving import carve, visual_hull
from hullpose.hull.silhouettes import binarize_mask
from hullpose.hull.volume import bounding_box

CAPTURES = ("walk", "jumping_jacks", "squat", "kick", "dance_noisy", "walk_left_6cam_distorted", "run_4cam")
GRID_HEIGHTS = (128, 256, 384)
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def timed(fn, repeats: int) -> tuple[float, object]:
    """Median wall time (s) of ``repeats`` calls and the last result."""
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def spread(frames: list[int], n: int) -> list[int]:
    idx = np.unique(np.linspace(0, len(frames) - 1, num=min(n, len(frames))).round().astype(int))
    return [frames[i] for i in idx]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0], formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    ap.add_argument("--frames", type=int, default=5, help="frames per capture, spread evenly")
    ap.add_argument("--repeats", type=int, default=3, help="runs per frame and setting (median)")
    ap.add_argument("--grid", type=int, nargs="+", default=list(GRID_HEIGHTS), help="grid heights, voxels")
    ap.add_argument("--captures", nargs="+", default=list(CAPTURES), help="shared captures to use")
    ap.add_argument("--data", type=Path, default=SHARED_DATA, help="folder of the shared captures")
    ap.add_argument("--conservative", action="store_true", help="time the conservative (footprint) test")
    args = ap.parse_args(argv)
    cons = args.conservative

    if not args.data.is_dir():
        print(f"skipped: the shared captures are not there ({args.data.resolve()} is absent)")
        return 0
    all_threads = numba.config.NUMBA_NUM_THREADS
    test = "conservative (footprint)" if cons else "centre"
    print(
        f"numba threads: 1 and {all_threads} (all); {args.frames} frame(s) per capture, "
        f"median of {args.repeats} run(s) each; {test} test\n"
    )
    head = "| capture | cams | image | grid | grid shape | voxels in hull | bbox ms | carve ms 1T | carve ms {n}T | speed-up | hull ms {n}T |"
    print(head.format(n=all_threads))
    print("|" + "---|" * (head.count("|") - 1))
    for name in args.captures:
        root = args.data / name
        if not root.is_dir():
            print(f"| {name} | (absent) |")
            continue
        cap = open_capture(root)
        frames = spread(cap.frames, args.frames)
        masks_per_frame = [[binarize_mask(cap.read_mask(i, f)) for i in range(len(cap.cameras))] for f in frames]
        cams = cap.cameras
        size = f"{cams[0].size[0]}x{cams[0].size[1]}"
        visual_hull(cams, masks_per_frame[0], grid_height=min(args.grid), conservative=cons)  # warm-up (numba cache, scipy)
        bbox = [timed(lambda m=m: bounding_box(cams, m), args.repeats)[0] for m in masks_per_frame]
        for gh in args.grid:
            rows = {"carve1": [], "carveN": [], "hull": [], "count": []}
            shape = None
            for masks in masks_per_frame:
                numba.set_num_threads(all_threads)
                t_hull, vol = timed(lambda: visual_hull(cams, masks, grid_height=gh, conservative=cons), args.repeats)
                shape = vol.shape
                rows["hull"].append(t_hull)
                rows["count"].append(vol.count)
                grid = (vol.origin, vol.voxel_size, vol.shape)
                for threads, key in ((1, "carve1"), (all_threads, "carveN")):
                    numba.set_num_threads(threads)
                    rows[key].append(timed(lambda: carve(cams, masks, *grid, conservative=cons), args.repeats)[0])
            numba.set_num_threads(all_threads)
            med = {k: statistics.median(v) for k, v in rows.items()}
            print(
                f"| {name} | {len(cams)} | {size} | {gh} | {'x'.join(map(str, shape))} | {int(med['count']):,} "
                f"| {statistics.median(bbox) * 1e3:.1f} | {med['carve1'] * 1e3:.1f} | {med['carveN'] * 1e3:.1f} "
                f"| {med['carve1'] / med['carveN']:.2f}x | {med['hull'] * 1e3:.1f} |"
            )
            sys.stdout.flush()
        cap.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
