"""Ragged-mask detection and closing on the shared captures' given masks.

For every capture in ``../shared/data`` with masks, on every ``--step``-th frame, it prints the boundary
roughness of each camera's mask (:func:`hullpose.hull.silhouettes.boundary_roughness`, after the pipeline's
small-hole filling), the share of masks judged ragged (above ``RaggedParams().roughness``), the closing
radii :func:`hullpose.hull.silhouettes.close_ragged` chose, and its time per frame (median ms, the cameras on
the pipeline's worker threads). The threshold sits between the clean captures' largest roughness and the
noisy capture's smallest; this table is what it was chosen from.

``--synthetic`` measures the package's capsule body instead, in small images where a limb is a few
pixels wide (rings of 4 cameras 1.2, 2.0 and 2.6 m high, images 320x240 to 640x480, every motion), its
clean masks and the same masks made jagged as :mod:`bench_noisier` makes them (levels 1 and 2).

Run: ``python benchmarks/bench_ragged.py [--step 5] [--captures NAME ...] [--synthetic]``
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from bench_noisier import noisy_copy
from hullpose import synthetic
from hullpose.io.capture import open_capture
from hullpose.pipeline import Reconstructor
from hullpose.hull.silhouettes import RaggedParams, bounding_rect, boundary_roughness, close_ragged, fill_small_holes

SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
#: The ``--synthetic`` captures: image sizes, and the heights (metres) of their 4-camera rings.
SIZES = ((320, 240), (480, 360), (640, 480))
HEIGHTS = (1.2, 2.0, 2.6)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--step", type=int, default=5, help="every STEP-th frame (default 5)")
    ap.add_argument("--captures", nargs="+", default=None, help="capture names (default: all with masks)")
    ap.add_argument("--data", type=Path, default=SHARED_DATA, help="folder of the shared captures")
    ap.add_argument("--synthetic", action="store_true", help="the package's capsule body in small images instead")
    args = ap.parse_args(argv)
    if not args.synthetic and not args.data.is_dir():
        print(f"shared data not found at {args.data}", file=sys.stderr)
        return 1
    params = RaggedParams()
    print(f"ragged above roughness {params.roughness} (masks at least {params.min_size} px); closing radius = {params.notch_percentile:g}th percentile of notch half-widths\n")
    print("| capture | masks | roughness min | median | max | ragged % | closing radii px | ms / frame |")
    print("|---|---|---|---|---|---|---|---|")
    if args.synthetic:
        for size in SIZES:
            with tempfile.TemporaryDirectory() as tmp:
                roots = synthetic_captures(Path(tmp), size)
                for level in (0, 1, 2):
                    name = f"capsule {size[0]}x{size[1]}" + (f", jagged {level}" if level else "")
                    print(_row(name, [_noisy(r, level) for r in roots], args.step, params), flush=True)
        return 0
    names = args.captures or sorted(p.name for p in args.data.iterdir() if (p / "mask").is_dir())
    for name in names:
        print(_row(name, [args.data / name], args.step, params), flush=True)
    return 0


def synthetic_captures(folder: Path, size: tuple[int, int]) -> list[Path]:
    """The capsule body's captures in ``folder``: every motion, on a 4-camera ring at each height."""
    roots = []
    for motion in synthetic.MOTIONS:
        for height in HEIGHTS:
            cams = synthetic.ring_cameras(4, size=size, height=height, phase=70.0)
            roots.append(synthetic.write_capture(folder / f"{motion}_{height}", motion=motion, frames=40, cameras=cams, size=size, rgb=False, check_view=False))
    return roots


def _noisy(root: Path, level: int) -> Path:
    """``root`` itself (level 0), or a copy beside it with jagged masks."""
    if level == 0:
        return root
    dst = root.with_name(f"{root.name}_jagged{level}")
    noisy_copy(root, dst, level)
    return dst


def _row(name: str, roots: list[Path], step: int, params: RaggedParams) -> str:
    """One table row over every ``step``-th frame of the captures at ``roots``."""
    rough, radii, times = [], set(), []
    for root in roots:
        cap = open_capture(root)
        rec = Reconstructor(cap)
        frac = rec.options.mask_hole_fraction
        for f in cap.frames[::step]:
            masks = rec._per_camera(lambda i: fill_small_holes(cap.read_mask(i, f), frac))
            rects = [bounding_rect(m) for m in masks]
            rough += [boundary_roughness(m, r) for m, r in zip(masks, rects) if max(r[2:]) >= params.min_size]  # the judged
            t = time.perf_counter()
            _, closed = close_ragged(masks, params, per_mask=rec._per_camera, rects=rects)
            times.append(time.perf_counter() - t)
            radii.update(r for r in closed if r)
    r = np.array(rough)
    shown = ", ".join(str(x) for x in sorted(radii)) or "-"
    return (
        f"| {name} | {len(r)} | {r.min():.3f} | {np.median(r):.3f} | {r.max():.3f} | {100 * np.mean(r > params.roughness):.0f} "
        f"| {shown} | {1000 * np.median(times):.1f} |"
    )


if __name__ == "__main__":
    raise SystemExit(main())
