"""Masks noisier than dance_noisy's: the shared captures' clean masks given blocky jagged edges, holes and blobs.

dance_noisy is the one shared capture with segmentation noise. This benchmark makes more of it, at
chosen levels, from the clean masks of other captures (so the ground truth still holds): the mask is
reduced to a grid of ``4 x level`` px cells, 35 % of the cells along its boundary are flipped (notches
and bumps of a cell or two, like dance_noisy's jagged edges), and ``8 x level`` small discs of the
person's or the background's value are dropped near the body (holes and blobs). Each capture is then
reconstructed from those masks and tracked, as ``hullpose run`` does. Prints, per capture and level:
the masks' roughness, the closing radius the pipeline chose, and per frame against tracked the MPJPE,
frames over 100 mm and presence.

    python benchmarks/bench_noisier.py [--captures squat,kick] [--levels 1,2] [--notch-percentile 98] [--max-relative-radius 0.02] [--synthetic]

``--synthetic`` does the same on the package's capsule body (a walk and a deep squat, 8 cameras at
640x480, 40 frames; levels 0.4 and 1 by default: 0.4 makes cells of 2 px, level 1's share of a
1600x1200 image), where a body a few hundred pixels tall leaves the noise few notches.
"""

from __future__ import annotations

import argparse
import re
import statistics
import sys
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np
from scipy import ndimage as ndi

from bench_tracking import SHARED, per_frame  # the same per-frame run as the tracking benchmark
from hullpose import synthetic
from hullpose.evaluation import evaluate_arrays, ground_truth_of
from hullpose.hull.silhouettes import RaggedParams, boundary_roughness
from hullpose.pipeline import PipelineOptions
from hullpose.tracking import track

#: Share of the boundary cells flipped.
FLIP = 0.35


def jagged(mask: np.ndarray, level: float, rng: np.random.Generator) -> np.ndarray:
    """``mask`` (bool) with blocky jagged edges, holes and blobs; ``level`` scales the cells and their count."""
    h, w = mask.shape
    cell = max(1, int(round(4 * level)))
    gh, gw = -(-h // cell), -(-w // cell)
    padded = np.zeros((gh * cell, gw * cell), bool)
    padded[:h, :w] = mask
    coarse = padded.reshape(gh, cell, gw, cell).mean(axis=(1, 3)) > 0.5
    edge = (coarse & ~ndi.binary_erosion(coarse)) | (ndi.binary_dilation(coarse) & ~coarse)
    flipped = coarse ^ (edge & (rng.random(coarse.shape) < FLIP))
    near_edge = ndi.binary_dilation(np.kron(edge, np.ones((cell, cell), bool))[:h, :w])
    out = np.where(near_edge, np.kron(flipped, np.ones((cell, cell), bool))[:h, :w], mask).astype(np.uint8)
    ys, xs = np.nonzero(mask)
    for _ in range(int(8 * level) if len(ys) else 0):
        i = rng.integers(len(ys))
        centre = (int(xs[i] + rng.normal(0, 40)), int(ys[i] + rng.normal(0, 40)))
        cv2.circle(out, centre, int(rng.uniform(2, 5 * level)), int(rng.random() < 0.5), -1)
    return out.astype(bool)


def _noisy_mask(job: tuple[Path, Path, float, int]) -> float:
    src, dst, level, seed = job
    out = jagged(cv2.imread(str(src), cv2.IMREAD_GRAYSCALE) > 127, level, np.random.default_rng(seed))
    cv2.imwrite(str(dst), out.astype(np.uint8) * 255)
    return boundary_roughness(out)


def noisy_copy(root: Path, dst: Path, level: float) -> float:
    """A copy of capture ``root`` in ``dst`` whose masks are made jagged (everything else linked);
    returns the masks' median roughness."""
    dst.mkdir(parents=True)
    for item in root.iterdir():
        if item.name not in ("mask", "images", "videos"):
            (dst / item.name).symlink_to(item)
    jobs = []
    for c, cam in enumerate(sorted((root / "mask").iterdir())):
        (dst / "mask" / cam.name).mkdir(parents=True)
        for i, frame in enumerate(sorted(cam.iterdir())):
            jobs.append((frame, dst / "mask" / cam.name / frame.name, level, 1000 * c + i))
    with ProcessPoolExecutor(2) as pool:
        return float(statistics.median(pool.map(_noisy_mask, jobs, chunksize=8)))


def measure(root: Path, options: PipelineOptions = PipelineOptions()) -> tuple[str, dict]:
    """Per frame and tracked evaluations of a capture, and the median closing radius the pipeline chose."""
    run = per_frame(root, options)
    gt = ground_truth_of(root, run.frames)
    tracked = track(run.frames, run.keypoints, run.fps, **run.evidence)
    radii = [_closing_radius(notes) for notes in run.notes]
    return f"{statistics.median(radii):.0f}", {
        "per frame": evaluate_arrays(run.keypoints, gt, frames=run.frames),
        "tracked": evaluate_arrays(tracked.keypoints, gt, frames=run.frames),
    }


def _closing_radius(notes: list[str]) -> int:
    """The ragged-mask closing radius a frame's notes report (0: not closed)."""
    found = [re.search(r"ragged silhouettes closed, radius (\d+) px", n) for n in notes]
    return max([int(m.group(1)) for m in found if m] or [0])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", default="squat,kick", help="comma-separated shared captures with clean masks")
    ap.add_argument("--levels", default=None, help="comma-separated noise levels (1: notches like dance_noisy's; default 1,2, or 0.4,1 with --synthetic)")
    ap.add_argument("--notch-percentile", type=float, default=RaggedParams.notch_percentile, help="ragged masks' closing radius percentile")
    ap.add_argument("--max-relative-radius", type=float, default=RaggedParams.max_relative_radius, help="ragged masks' largest closing radius, a share of their size")
    ap.add_argument("--synthetic", action="store_true", help=f"the package's capsule body ({', '.join(SYNTHETIC_MOTIONS)}) at {SYNTHETIC_SIZE[0]}x{SYNTHETIC_SIZE[1]} instead")
    args = ap.parse_args(argv)
    options = PipelineOptions(ragged=RaggedParams(notch_percentile=args.notch_percentile, max_relative_radius=args.max_relative_radius))
    levels = [float(v) for v in (args.levels or ("0.4,1" if args.synthetic else "1,2")).split(",")]
    if not args.synthetic and not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    print("| capture | level | roughness (median) | closing radius px | per frame MPJPE mm | tracked MPJPE mm | frames > 100 mm % (per frame / tracked) | presence % (tracked) |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        sources = _synthetic_sources(Path(tmp)) if args.synthetic else {name: SHARED / name for name in args.captures.split(",")}
        for name, source in sources.items():
            for level in levels:
                root = Path(tmp) / f"{source.name}_{level:g}"
                rough = noisy_copy(source, root, level)
                radius, ev = measure(root, options)
                print(_row(name, level, rough, radius, ev), flush=True)
                print(f"  {name} {level:g}: done", file=sys.stderr, flush=True)
    return 0


#: The ``--synthetic`` captures: motions of the capsule body, image size, 8 cameras, 40 frames.
SYNTHETIC_MOTIONS = ("walk", "squat")
SYNTHETIC_SIZE = (640, 480)


def _synthetic_sources(folder: Path) -> dict[str, Path]:
    """Clean capsule-body captures in ``folder``, by row name."""
    return {
        f"capsule {motion}": synthetic.write_capture(folder / motion, motion=motion, frames=40, cameras=8, size=SYNTHETIC_SIZE, rgb=False)
        for motion in SYNTHETIC_MOTIONS
    }


def _row(name: str, level: float, rough: float, radius: str, ev: dict) -> str:
    pf, tr = ev["per frame"], ev["tracked"]
    return (
        f"| {name} | {level:g} | {rough:.3f} | {radius} | {pf.mpjpe_mm:.1f} | {tr.mpjpe_mm:.1f} "
        f"| {100 * pf.over_100:.1f} / {100 * tr.over_100:.1f} | {100 * tr.presence:.1f} |"
    )


if __name__ == "__main__":
    raise SystemExit(main())
