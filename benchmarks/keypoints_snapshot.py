"""Snapshot the per-frame keypoints of every shared capture, or check that they have not changed.

A refactor or a speed-up of the skeleton and body-model stages must leave the keypoints as they were.
``--write DIR`` runs the pipeline (from the given masks, no tracking) on every frame of every shared
capture and saves, per capture, the keypoints and the registration's inputs (the hull and the skeleton
of each frame, bit-packed). ``--check DIR`` then reruns only the registration on those saved inputs
(fast: the hull and thinning are not redone) and reports every frame whose keypoints differ;
``--check DIR --full`` reruns the whole pipeline instead. Exit code 1 when anything differs.

    python benchmarks/keypoints_snapshot.py --write /tmp/kp-before [--step 1] [--captures walk,kick]
    python benchmarks/keypoints_snapshot.py --check /tmp/kp-before [--full]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hullpose.body import register
from hullpose.io import open_capture
from hullpose.pipeline import PipelineOptions, Reconstructor
from hullpose.hull import Volume

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def _pack(v: Volume) -> dict:
    return {"bits": np.packbits(v.occupancy.ravel()), "shape": np.array(v.shape), "origin": v.origin, "voxel": np.array(v.voxel_size)}


def _unpack(z, prefix: str, i: int) -> Volume:
    shape = tuple(z[f"{prefix}_shape"][i])
    occ = np.unpackbits(z[f"{prefix}_bits_{i}"], count=int(np.prod(shape))).reshape(shape).astype(bool)
    return Volume(occ, z[f"{prefix}_origin"][i], float(z[f"{prefix}_voxel"][i]))


def write(out: Path, names: list[str], step: int) -> None:
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        cap = open_capture(SHARED / name)
        rec = Reconstructor(cap, PipelineOptions())
        arrays: dict[str, np.ndarray] = {}
        frames, kps, hulls, skels = [], [], [], []
        for f in cap.frames[::step]:
            masks, closed, rects = rec.silhouettes_and_closing(f)
            hull = rec.hull(masks, closed, rects)
            skel = rec.skeleton(hull)
            kps.append(register(skel, hull, up=cap.cameras.up_vector).keypoints)
            frames.append(f)
            for prefix, v, store in (("hull", hull, hulls), ("skel", skel, skels)):
                p = _pack(v)
                arrays[f"{prefix}_bits_{len(store)}"] = p["bits"]
                store.append(p)
        for prefix, store in (("hull", hulls), ("skel", skels)):
            for key in ("shape", "origin", "voxel"):
                arrays[f"{prefix}_{key}"] = np.stack([p[key] for p in store])
        np.savez_compressed(out / f"{name}.npz", frames=np.array(frames), keypoints=np.stack(kps), up=cap.cameras.up_vector, **arrays)
        print(f"{name}: {len(frames)} frames saved", flush=True)


def check(snap: Path, names: list[str], full: bool) -> int:
    bad = 0
    for name in names:
        path = snap / f"{name}.npz"
        if not path.exists():
            continue
        z = np.load(path)
        frames, want = z["frames"], z["keypoints"]
        if full:
            cap = open_capture(SHARED / name)
            rec = Reconstructor(cap, PipelineOptions())
            got = [rec.keypoints(int(f)).keypoints for f in frames]
        else:
            got = [register(_unpack(z, "skel", i), _unpack(z, "hull", i), up=z["up"]).keypoints for i in range(len(frames))]
        differ = [int(f) for f, g, w in zip(frames, got, want) if g is None or not np.array_equal(g, w, equal_nan=True)]
        worst = max((float(np.nanmax(np.abs(g - w))) for g, w in zip(got, want) if g is not None and g.shape == w.shape), default=0.0)
        bad += len(differ)
        status = "identical" if not differ else f"{len(differ)} frame(s) differ (largest difference {worst:.3g}): {differ[:10]}"
        print(f"{name}: {len(frames)} frames, {status}", flush=True)
    return 1 if bad else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    g = ap.add_mutually_exclusive_group(required=True)
    g.add_argument("--write", type=Path, metavar="DIR")
    g.add_argument("--check", type=Path, metavar="DIR")
    ap.add_argument("--step", type=int, default=1, help="with --write: every STEP-th frame (default: all)")
    ap.add_argument("--captures", default="", help="comma-separated capture names (default: all)")
    ap.add_argument("--full", action="store_true", help="with --check: rerun the whole pipeline, not only the registration")
    args = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    names = args.captures.split(",") if args.captures else sorted(p.name for p in SHARED.iterdir() if p.is_dir())
    if args.write:
        write(args.write, names, args.step)
        return 0
    return check(args.check, names, args.full)


if __name__ == "__main__":
    sys.exit(main())
