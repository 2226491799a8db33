"""Benchmark the 3D thinning: 2-subiteration vs the 6-subiteration baseline vs skimage's Lee (1994) skeletonize.

Volumes, in order of preference:

* ``--npz FILE...``: files holding an ``occupancy`` or a ``hull`` array (boolean, [x, y, z]), e.g. the
  pipeline's cached hulls ``/tmp/cache/base_<capture>_<frame>.npz``;
* else hulls carved from the shared captures (walk, jumping_jacks, squat, kick; frame 0, grid height 256) by
  ``hullpose.pipeline.carve_frame`` when it is importable;
* else synthetic stick figures of capsules at human size (256 voxels tall), in four poses.

For each volume and method it prints the median wall time over ``--repeats`` runs (after one warm-up run, so
numba compilation is excluded), the skeleton size in voxels, the number of end points (voxels with a single
26-neighbour) and the speed-up over skimage.

Run: ``python benchmarks/bench_thinning.py [--repeats 5] [--npz a.npz b.npz] [--no-skimage]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from hullpose.skeleton.thinning import count_neighbours, thin

CAPTURES = ("walk", "jumping_jacks", "squat", "kick")
SHARED_DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"


def capsule(vol: np.ndarray, p0, p1, r: float) -> None:
    """Set the voxels within `r` of the segment p0-p1 (voxel coordinates), in place."""
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    lo = np.maximum(np.floor(np.minimum(p0, p1) - r).astype(int), 0)
    hi = np.minimum(np.ceil(np.maximum(p0, p1) + r).astype(int) + 1, vol.shape)
    g = np.stack(np.meshgrid(*[np.arange(a, b) for a, b in zip(lo, hi)], indexing="ij"), -1).astype(float)
    d = p1 - p0
    t = np.clip(((g - p0) @ d) / (d @ d), 0.0, 1.0)
    inside = np.linalg.norm(g - (p0 + t[..., None] * d), axis=-1) <= r
    vol[lo[0] : hi[0], lo[1] : hi[1], lo[2] : hi[2]] |= inside


def stick_figure(pose: float, height: int = 256) -> np.ndarray:
    """A capsule figure `height` voxels tall (~7 mm voxels for a 1.8 m person), x = left-right, z up.

    `pose` in [0, 1] spreads the legs and raises the arms. Radii are those of a visual hull (which is fatter
    than the body): torso ~17 cm wide, thighs ~9 cm, arms ~6 cm.
    """
    s = height / 256
    vol = np.zeros((int(200 * s), int(90 * s), height), dtype=bool)
    cx, cy = 100 * s, 45 * s

    def p(x, z, y=0.0):
        return (cx + x * s, cy + y * s, z * s)

    for dx in (-9, 9):  # a wide torso: two side-by-side capsules
        capsule(vol, p(dx, 125), p(dx, 185), 22 * s)
    capsule(vol, p(0, 196), p(0, 206), 9 * s)  # neck
    capsule(vol, p(0, 222), p(0, 232), 16 * s)  # head
    for side in (-1, 1):
        knee, foot = p(side * (18 + 14 * pose), 64), p(side * (20 + 24 * pose), 12, 6)
        capsule(vol, p(side * 14, 122), knee, 13 * s)  # thigh
        capsule(vol, knee, foot, 10 * s)  # shin
        elbow = p(side * 52, 168 + 30 * pose, 4)
        capsule(vol, p(side * 30, 192), elbow, 9 * s)  # upper arm
        capsule(vol, elbow, p(side * 78, 150 + 70 * pose, 16), 7.5 * s)  # forearm
    return vol


def occupancy_of(path: Path) -> np.ndarray:
    with np.load(path) as d:
        key = "occupancy" if "occupancy" in d.files else "hull"
        return d[key].astype(bool)


def load_volumes(npz: list[Path]) -> tuple[str, list[tuple[str, np.ndarray]]]:
    if npz:
        return "npz files", [(f.stem, occupancy_of(f)) for f in npz]
    try:
        from hullpose.pipeline import carve_frame  # written in parallel; may not exist yet
    except ImportError as exc:
        reason = f"hullpose.pipeline.carve_frame not importable ({exc})"
    else:
        vols = []
        for name in CAPTURES:
            vol = carve_frame(SHARED_DATA / name, 0, grid_height=256)
            vols.append((f"{name}[0]", np.asarray(vol.occupancy, dtype=bool)))
        return "hulls carved by hullpose.pipeline.carve_frame, frame 0, grid height 256", vols
    return (
        f"synthetic capsule stick figures, 256 voxels tall (fallback: {reason})",
        [(f"figure pose={pose}", stick_figure(pose)) for pose in (0.0, 0.33, 0.67, 1.0)],
    )


def timed(fn, vol: np.ndarray, repeats: int) -> tuple[float, np.ndarray]:
    out = fn(vol)  # warm-up (numba compilation, caches)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn(vol)
        times.append(time.perf_counter() - t0)
    return statistics.median(times), np.asarray(out, dtype=bool)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "--npz", type=Path, nargs="+", default=[], help="volumes: .npz files with an 'occupancy' or 'hull' array"
    )
    ap.add_argument("--repeats", type=int, default=5, help="timed runs per method and volume (median reported)")
    ap.add_argument("--skimage-repeats", type=int, default=3, help="timed runs of skimage (slow: ~seconds each)")
    ap.add_argument("--no-skimage", action="store_true", help="skip skimage.morphology.skeletonize")
    args = ap.parse_args(argv)

    source, volumes = load_volumes(args.npz)
    print(f"volumes: {source}")
    methods = {
        "2-subiteration": (lambda v: thin(v, method="2-subiteration"), args.repeats),
        "6-subiteration": (lambda v: thin(v, method="6-subiteration"), args.repeats),
    }
    if not args.no_skimage:
        from skimage.morphology import skeletonize

        methods["skimage (Lee 1994)"] = (skeletonize, args.skimage_repeats)

    row = "{:<20} {:<12} {:>7}  {:<19} {:>9} {:>8} {:>4} {:>10}"
    header = row.format("volume", "shape", "voxels", "method", "median ms", "skel vox", "ends", "vs skimage")
    print(header)
    print("-" * len(header))
    for name, vol in volumes:
        rows = []
        for method, (fn, repeats) in methods.items():
            t, skel = timed(fn, vol, repeats)
            ends = int((count_neighbours(skel)[skel] == 1).sum())
            rows.append((method, t, int(skel.sum()), ends))
        t_ref = rows[-1][1] if not args.no_skimage else None
        for method, t, size, ends in rows:
            ratio = f"{t_ref / t:.1f}x" if t_ref else ""
            shape = "x".join(map(str, vol.shape))
            print(row.format(name, shape, int(vol.sum()), method, f"{t * 1e3:.1f}", size, ends, ratio))
    return 0


if __name__ == "__main__":
    sys.exit(main())
