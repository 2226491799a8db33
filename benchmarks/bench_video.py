"""Decoding time per multi-camera frame of the shared video capture (``wave_video``: 8 MP4s, 1600x1200).

Every frame of every camera is read in order through :meth:`hullpose.io.capture.Capture.read_image` (the
sequential :class:`~hullpose.io.capture.VideoReader`: one decode per frame, no seek, BGR to RGB), the cameras
either one after another or over the pipeline's per-camera threads (:meth:`Reconstructor._per_camera`, one
per core). Also: the decode alone (``grab``, no conversion), and frames read every 2nd (a worker of two
processes skips one frame between its own: one extra decode each). Median ms per 8-camera frame.

    python benchmarks/bench_video.py [--capture wave_video] [--repeats 3]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import cv2

from hullpose.io.capture import open_capture
from hullpose.pipeline import PipelineOptions, Reconstructor

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def per_frame_ms(rec: Reconstructor, frames: list[int], threads: bool) -> float:
    """Median ms to read one frame of every camera (a fresh capture, so the readers start at frame 0)."""
    cap = rec.capture
    n = len(cap.cameras)
    times = []
    for f in frames:
        t = time.perf_counter()
        if threads:
            rec._per_camera(lambda i: cap.read_image(i, f))
        else:
            for i in range(n):
                cap.read_image(i, f)
        times.append(time.perf_counter() - t)
    cap.close()
    return 1e3 * statistics.median(times)


def grab_ms(cap) -> float:
    """Median ms per frame of every camera for the decode alone (``cv2.VideoCapture.grab``)."""
    readers = [cv2.VideoCapture(str(s.video)) for s in cap.sources]
    times = []
    while True:
        t = time.perf_counter()
        if not all([r.grab() for r in readers]):
            break
        times.append(time.perf_counter() - t)
    for r in readers:
        r.release()
    return 1e3 * statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--capture", default="wave_video")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each row; the median of the runs' medians")
    args = ap.parse_args(argv)
    root = SHARED / args.capture
    if not root.is_dir():
        print(f"skipped: {root} not found (the shared captures are needed)")
        return 0
    cap = open_capture(root)
    if not all(s.video for s in cap.sources):
        print(f"skipped: {args.capture} has no videos")
        return 0
    n, size = len(cap.cameras), cap.cameras[0].size
    rows = {
        "decode only (grab), cameras in turn": lambda: grab_ms(open_capture(root)),
        "read_image, cameras in turn": lambda: per_frame_ms(Reconstructor(open_capture(root), PipelineOptions()), open_capture(root).frames, False),
        "read_image, cameras over the per-camera threads": lambda: per_frame_ms(Reconstructor(open_capture(root), PipelineOptions()), open_capture(root).frames, True),
        "read_image every 2nd frame, threads": lambda: per_frame_ms(Reconstructor(open_capture(root), PipelineOptions()), open_capture(root).frames[::2], True),
    }
    print(f"{args.capture}: {n} cameras, {size[0]}x{size[1]}, {len(cap.frames)} frames; median of {args.repeats} runs\n")
    print(f"| reading | ms per {n}-camera frame |")
    print("|---|---|")
    for label, fn in rows.items():
        print(f"| {label} | {statistics.median(fn() for _ in range(args.repeats)):.1f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
