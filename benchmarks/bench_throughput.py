"""Whole-capture throughput of ``run_capture`` with frames in 1 or more worker processes.

On the shared 8-camera walk (``../shared/data/walk``, default options, silhouettes from its masks), times
``run_capture`` on the first 2 and the first N frames (default 60) for each worker count and prints the
marginal wall time per frame, (T(N) - T(2)) / (N - 2), and its frames per second: the steady rate, without
the fixed costs (starting the worker processes, loading numba's caches). A warm-up run of one frame in this
process comes first, so numba's compilation is not in the sequential times either. Prints a markdown table.

A second table gives the rate against the number of cameras: ``hullpose synth`` writes a walk (masks only,
1280x960, 30 fps) for each camera count (default 4, 8, 12) into a temporary folder, and each is timed the
same way (T(2) and T(N), N = ``--synth-frames``, default 40, each the median of ``--repeat`` rounds over
every camera and worker count, default 3) for each worker count. It needs no shared data.

    python benchmarks/bench_throughput.py [--frames 60] [--workers 1,2] [--cameras 4,8,12] [--synth-frames 40]
                                          [--repeat 3] [--tables walk,cameras]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

from hullpose.io.capture import open_capture
from hullpose.pipeline import PipelineOptions, run_capture

WALK = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "walk"
#: Image size of the synthetic captures: the shared captures' 1600x1200 scaled down, so 12 cameras stay quick to write.
SYNTH_SIZE = "1280x960"


def wall_time(cap, frames: list[int], workers: int) -> float:
    """Seconds ``run_capture`` takes on ``frames`` with ``workers`` processes (into a throw-away folder).

    Per frame only (``track=False``): tracking runs once over the gathered results, after the frames, and
    ``bench_tracking.py`` measures it."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        run_capture(cap, Path(out), frames=frames, options=PipelineOptions(), workers=workers, track=False)
        return time.perf_counter() - t


def marginal(cap, n: int, workers: int) -> tuple[float, float, float]:
    """T(2), T(n) and the marginal seconds per frame (T(n) - T(2)) / (n - 2) of ``run_capture`` on ``cap``."""
    t_short = wall_time(cap, cap.frames[:2], workers)
    t_long = wall_time(cap, cap.frames[:n], workers)
    return t_short, t_long, (t_long - t_short) / (n - 2)


def walk_table(worker_counts: list[int], frames: int) -> None:
    """The shared walk: T(2), T(N), marginal ms/frame and frames/s per worker count."""
    if not WALK.is_dir():
        print(f"walk table skipped: {WALK} not found (the shared captures are needed)")
        return
    cap = open_capture(WALK)
    n = min(frames, len(cap.frames))
    if n <= 2:
        print(f"walk table skipped: {WALK} has {len(cap.frames)} frames, more than 2 are needed")
        return
    wall_time(cap, cap.frames[:1], 1)  # warm-up: numba compilation and caches
    rows = []
    for workers in worker_counts:
        rows.append((workers, *marginal(cap, n, workers)))
        print(f"  walk, workers {workers}: done", file=sys.stderr, flush=True)
    print(f"\nThroughput, walk ({len(cap.cameras)} cameras), default options; marginal = (T({n}) - T(2)) / {n - 2}\n")
    print(f"| workers | T(2) s | T({n}) s | marginal ms/frame | frames/s |")
    print("|---|---|---|---|---|")
    for workers, t_short, t_long, per_frame in rows:
        print(f"| {workers} | {t_short:.2f} | {t_long:.2f} | {1000 * per_frame:.1f} | {1 / per_frame:.1f} |")


def synth_capture(folder: Path, cameras: int, frames: int) -> Path:
    """A masks-only synthetic walk seen by ``cameras`` ring cameras, written by ``hullpose synth``."""
    from hullpose.cli import main as cli

    out = folder / f"walk_{cameras}cam"
    args = ["synth", str(out), "--motion", "walk", "--frames", str(frames), "--cameras", str(cameras), "--size", SYNTH_SIZE, "--no-rgb"]
    if cli(args) != 0:
        raise SystemExit(f"hullpose synth failed for {cameras} cameras")
    return out


def cameras_table(worker_counts: list[int], camera_counts: list[int], frames: int, repeat: int) -> None:
    """Frames/s against cameras and workers, on synthetic walks (marginal time per frame, as above).

    The timings go round every (cameras, workers) pair ``repeat`` times, rather than repeating one pair
    before the next, so a busy spell of the machine falls on several pairs and the medians see through it."""
    configs = [(n_cam, w) for n_cam in camera_counts for w in worker_counts]
    times: dict[tuple[int, int], list[tuple[float, float]]] = {c: [] for c in configs}
    with tempfile.TemporaryDirectory() as tmp:
        caps = {n_cam: open_capture(synth_capture(Path(tmp), n_cam, frames)) for n_cam in camera_counts}
        for cap in caps.values():
            wall_time(cap, cap.frames[:1], 1)  # warm-up, as for the walk
        for r in range(repeat):
            for n_cam, workers in configs:
                cap = caps[n_cam]
                times[n_cam, workers].append((wall_time(cap, cap.frames[:2], workers), wall_time(cap, cap.frames[:frames], workers)))
            print(f"  round {r + 1} of {repeat}: done", file=sys.stderr, flush=True)
    print(f"\nThroughput against cameras: synthetic walk, masks only, {SYNTH_SIZE}, default options; "
          f"marginal = (T({frames}) - T(2)) / {frames - 2}, T: median of {repeat} runs\n")  # fmt: skip
    print(f"| cameras | workers | T(2) s | T({frames}) s | marginal ms/frame | frames/s |")
    print("|---|---|---|---|---|---|")
    for n_cam, workers in configs:
        t_short = statistics.median(t for t, _ in times[n_cam, workers])
        t_long = statistics.median(t for _, t in times[n_cam, workers])
        per_frame = (t_long - t_short) / (frames - 2)
        print(f"| {n_cam} | {workers} | {t_short:.2f} | {t_long:.2f} | {1000 * per_frame:.1f} | {1 / per_frame:.1f} |")


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames of the long run on the shared walk (default 60)")
    ap.add_argument("--workers", type=_ints, default=[1, 2], help="comma-separated worker counts (default 1,2)")
    ap.add_argument("--cameras", type=_ints, default=[4, 8, 12], help="camera counts of the synthetic captures (default 4,8,12)")
    ap.add_argument("--synth-frames", type=int, default=40, help="frames of the long run on the synthetic captures (default 40)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of timings on the synthetic captures, medians taken (default 3)")
    ap.add_argument("--tables", default="walk,cameras", help="which tables: walk, cameras or both (default walk,cameras)")
    args = ap.parse_args(argv)
    tables = args.tables.split(",")
    if "walk" in tables:
        walk_table(args.workers, args.frames)
    if "cameras" in tables:
        if args.synth_frames <= 2:
            ap.error("--synth-frames must be more than 2")
        cameras_table(args.workers, args.cameras, args.synth_frames, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
