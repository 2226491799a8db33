"""Whole-capture throughput of ``run_capture`` with frames in 1 or more worker processes.

On the shared 8-camera walk (``../shared/data/walk``, default options, silhouettes from its masks), times
``run_capture`` on the first 2 and the first N frames (default 60) for each worker count and prints the
marginal wall time per frame, (T(N) - T(2)) / (N - 2), and its frames per second: the steady rate, without
the fixed costs (starting the worker processes, loading numba's caches). A warm-up run of one frame in this
process comes first, so numba's compilation is not in the sequential times either. Prints a markdown table.

    python benchmarks/bench_throughput.py [--frames 60] [--workers 1,2]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from hullpose.io.capture import open_capture
from hullpose.pipeline import PipelineOptions, run_capture

WALK = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "walk"


def wall_time(cap, frames: list[int], workers: int) -> float:
    """Seconds ``run_capture`` takes on ``frames`` with ``workers`` processes (into a throw-away folder)."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        run_capture(cap, Path(out), frames=frames, options=PipelineOptions(), workers=workers)
        return time.perf_counter() - t


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames of the long run (default 60)")
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (default 1,2)")
    args = ap.parse_args(argv)
    if not WALK.is_dir():
        print(f"skipped: {WALK} not found (the shared captures are needed)")
        return 0
    cap = open_capture(WALK)
    n = min(args.frames, len(cap.frames))
    if n <= 2:
        print(f"skipped: {WALK} has {len(cap.frames)} frames, more than 2 are needed")
        return 0
    wall_time(cap, cap.frames[:1], 1)  # warm-up: numba compilation and caches
    rows = []
    for workers in (int(w) for w in args.workers.split(",")):
        t_short = wall_time(cap, cap.frames[:2], workers)
        t_long = wall_time(cap, cap.frames[:n], workers)
        per_frame = (t_long - t_short) / (n - 2)
        rows.append((workers, t_short, t_long, per_frame))
        print(f"  workers {workers}: done", file=sys.stderr, flush=True)
    print(f"\nThroughput, walk ({len(cap.cameras)} cameras), default options; marginal = (T({n}) - T(2)) / {n - 2}\n")
    print(f"| workers | T(2) s | T({n}) s | marginal ms/frame | frames/s |")
    print("|---|---|---|---|---|")
    for workers, t_short, t_long, per_frame in rows:
        print(f"| {workers} | {t_short:.2f} | {t_long:.2f} | {1000 * per_frame:.1f} | {1 / per_frame:.1f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
