"""Benchmark background subtraction against the ground-truth masks of the shared RGB captures.

``raise_hands_rgb`` (JPEG frames) and ``wave_video`` (mp4) in ``../shared/data`` have RGB frames, a clean plate per
camera and the exact masks. For every camera and frame (``--frames`` per capture, spread evenly) it runs
:func:`hullpose.hull.silhouettes.subtract_background` with the default :class:`~hullpose.hull.silhouettes.SubtractionParams`
and reports the IoU with the mask (mean and worst per camera, then overall) and the time per image (median, ms;
image decoding excluded; a warm-up call keeps numba compilation out).

Run: ``python benchmarks/bench_silhouettes.py [--frames N] [--captures raise_hands_rgb wave_video]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from hullpose.io.capture import open_capture
from hullpose.hull.silhouettes import SubtractionParams, iou, subtract_background

CAPTURES = ("raise_hands_rgb", "wave_video")
SHARED_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def spread(frames: list[int], n: int | None) -> list[int]:
    if n is None or n >= len(frames):
        return list(frames)
    idx = np.unique(np.linspace(0, len(frames) - 1, num=n).round().astype(int))
    return [frames[i] for i in idx]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=None, help="frames per capture, spread evenly (default: all)")
    ap.add_argument("--captures", nargs="+", default=list(CAPTURES), help="shared RGB captures (default: %(default)s)")
    ap.add_argument("--data", type=Path, default=SHARED_DATA, help="folder of the shared captures")
    args = ap.parse_args(argv)

    if not args.data.is_dir():
        print(f"skipped: the shared captures are not there ({args.data.resolve()} is absent)")
        return 0
    params = SubtractionParams()
    print(f"subtract_background with default SubtractionParams: {params}\n")
    print("| capture | camera | frames | mean IoU | worst IoU | ms / image (median) |")
    print("|---|---|---|---|---|---|")
    overall: dict[str, tuple[list[float], list[float]]] = {}
    for name in args.captures:
        root = args.data / name
        if not root.is_dir():
            print(f"| {name} | (absent) | | | | |")
            continue
        cap = open_capture(root)
        if not (cap.has_images and cap.has_backgrounds and cap.has_masks):
            print(f"| {name} | (needs images or videos, clean plates and masks) | | | | |")
            continue
        frames = spread(cap.frames, args.frames)
        ious_all, ms_all = [], []
        for i, cam in enumerate(cap.cameras):
            plate = cap.read_background(i)
            if i == 0:
                subtract_background(cap.read_image(0, frames[0]), plate, params)  # warm-up
            ious, ms = [], []
            for f in frames:  # ascending, so a video is read forwards
                img = cap.read_image(i, f)
                truth = cap.read_mask(i, f)
                t = time.perf_counter()
                sil = subtract_background(img, plate, params)
                ms.append((time.perf_counter() - t) * 1e3)
                ious.append(iou(sil, truth))
            print(f"| {name} | {cam.name} | {len(frames)} | {np.mean(ious):.4f} | {np.min(ious):.4f} | {statistics.median(ms):.1f} |")
            sys.stdout.flush()
            ious_all += ious
            ms_all += ms
        cap.close()
        overall[name] = (ious_all, ms_all)
        print(f"| **{name}** | all | {len(frames)} | **{np.mean(ious_all):.4f}** | {np.min(ious_all):.4f} | {statistics.median(ms_all):.1f} |")
    if len(overall) > 1:
        ious = [v for a, _ in overall.values() for v in a]
        ms = [v for _, b in overall.values() for v in b]
        print(f"| **overall** | all | | **{np.mean(ious):.4f}** | {np.min(ious):.4f} | {statistics.median(ms):.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
