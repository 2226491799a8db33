"""Whole-capture throughput of ``run_capture`` with frames in 1 or more worker processes.

On the shared 8-camera walk (``../shared/data/walk``, default options, silhouettes from its masks), times
``run_capture`` on the first 2 and the first N frames (default 60) for each worker count (and, with
``--scheduler``, on that Dask cluster) and prints the marginal wall time per frame, (T(N) - T(2)) / (N - 2),
and its frames per second: the steady rate, without the fixed costs (starting the worker processes,
loading numba's caches). A warm-up run of one frame in this process comes first, so numba's compilation is
not in the sequential times either. Each T is the median of ``--repeat`` rounds (default 3) that go over
every row in turn, so a busy spell of the shared machine falls on all rows alike. Prints markdown tables.

A second table gives the rate against the number of cameras: ``hullpose synth`` writes a walk (masks only,
1280x960, 30 fps) for each camera count (default 4, 8, 12) into a temporary folder, and each is timed the
same way (T(2) and T(N), N = ``--synth-frames``, default 40, in the same rounds) for each worker count.
It needs no shared data.

    python benchmarks/bench_throughput.py [--frames 60] [--workers 1,2] [--cameras 4,8,12] [--synth-frames 40]
                                          [--repeat 3] [--tables walk,cameras] [--scheduler tcp://HOST:8786]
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


def wall_time(cap, frames: list[int], workers: int, scheduler: str | None = None) -> float:
    """Seconds ``run_capture`` takes on ``frames`` with ``workers`` processes, or on the Dask cluster at
    ``scheduler`` (into a throw-away folder), with default options: tracking included."""
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        run_capture(cap, Path(out), frames=frames, options=PipelineOptions(), workers=workers, scheduler=scheduler)
        return time.perf_counter() - t


def in_rounds(runs: dict, n: int, repeat: int) -> dict:
    """Median T(2) and T(n) of each run (label -> (capture, workers, scheduler)), timed in ``repeat``
    rounds that go over every run in turn, so a busy spell of the machine falls on all of them alike."""
    times: dict = {label: [] for label in runs}
    for r in range(repeat):
        for label, (cap, workers, scheduler) in runs.items():
            times[label].append((wall_time(cap, cap.frames[:2], workers, scheduler), wall_time(cap, cap.frames[:n], workers, scheduler)))
        print(f"  round {r + 1} of {repeat}: done", file=sys.stderr, flush=True)
    return {label: (statistics.median(t for t, _ in ts), statistics.median(t for _, t in ts)) for label, ts in times.items()}


def table_rows(timed: dict, n: int) -> list[str]:
    """Markdown cells per run: T(2) s, T(n) s, marginal ms/frame = (T(n) - T(2)) / (n - 2), frames/s."""
    rows = []
    for label, (t_short, t_long) in timed.items():
        per_frame = (t_long - t_short) / (n - 2)
        rows.append(f"| {label} | {t_short:.2f} | {t_long:.2f} | {1000 * per_frame:.1f} | {1 / per_frame:.1f} |")
    return rows


def walk_table(worker_counts: list[int], frames: int, repeat: int, scheduler: str | None = None) -> None:
    """The shared walk: T(2), T(N), marginal ms/frame and frames/s per worker count, and on the Dask
    cluster at ``scheduler`` if given (its workers warmed up by a first run)."""
    if not WALK.is_dir():
        print(f"walk table skipped: {WALK} not found (the shared captures are needed)")
        return
    cap = open_capture(WALK)
    n = min(frames, len(cap.frames))
    if n <= 2:
        print(f"walk table skipped: {WALK} has {len(cap.frames)} frames, more than 2 are needed")
        return
    wall_time(cap, cap.frames[:1], 1)  # warm-up: numba compilation and caches
    runs = {str(w): (cap, w, None) for w in worker_counts}
    if scheduler:
        wall_time(cap, cap.frames[:4], 1, scheduler)  # warm-up of the cluster's workers
        runs[f"Dask {scheduler}"] = (cap, 1, scheduler)
    timed = in_rounds(runs, n, repeat)
    print(f"\nThroughput, walk ({len(cap.cameras)} cameras), default options; marginal = (T({n}) - T(2)) / {n - 2}, "
          f"T: median of {repeat} rounds\n")  # fmt: skip
    print(f"| workers | T(2) s | T({n}) s | marginal ms/frame | frames/s |")
    print("|---|---|---|---|---|")
    print("\n".join(table_rows(timed, n)))


def synth_capture(folder: Path, cameras: int, frames: int) -> Path:
    """A masks-only synthetic walk seen by ``cameras`` ring cameras, written by ``hullpose synth``."""
    from hullpose.cli import main as cli

    out = folder / f"walk_{cameras}cam"
    args = ["synth", str(out), "--motion", "walk", "--frames", str(frames), "--cameras", str(cameras), "--size", SYNTH_SIZE, "--no-rgb"]
    if cli(args) != 0:
        raise SystemExit(f"hullpose synth failed for {cameras} cameras")
    return out


def cameras_table(worker_counts: list[int], camera_counts: list[int], frames: int, repeat: int) -> None:
    """Frames/s against cameras and workers, on synthetic walks (marginal time per frame, as above)."""
    with tempfile.TemporaryDirectory() as tmp:
        caps = {n_cam: open_capture(synth_capture(Path(tmp), n_cam, frames)) for n_cam in camera_counts}
        for cap in caps.values():
            wall_time(cap, cap.frames[:1], 1)  # warm-up, as for the walk
        timed = in_rounds({f"{n_cam} | {w}": (caps[n_cam], w, None) for n_cam in camera_counts for w in worker_counts}, frames, repeat)
    print(f"\nThroughput against cameras: synthetic walk, masks only, {SYNTH_SIZE}, default options; "
          f"marginal = (T({frames}) - T(2)) / {frames - 2}, T: median of {repeat} rounds\n")  # fmt: skip
    print(f"| cameras | workers | T(2) s | T({frames}) s | marginal ms/frame | frames/s |")
    print("|---|---|---|---|---|---|")
    print("\n".join(table_rows(timed, frames)))


def _ints(text: str) -> list[int]:
    return [int(v) for v in text.split(",")]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=60, help="frames of the long run on the shared walk (default 60)")
    ap.add_argument("--workers", type=_ints, default=[1, 2], help="comma-separated worker counts (default 1,2)")
    ap.add_argument("--cameras", type=_ints, default=[4, 8, 12], help="camera counts of the synthetic captures (default 4,8,12)")
    ap.add_argument("--synth-frames", type=int, default=40, help="frames of the long run on the synthetic captures (default 40)")
    ap.add_argument("--repeat", type=int, default=3, help="rounds of timings, each over every row in turn; medians taken (default 3)")
    ap.add_argument("--scheduler", default=None, help="also time the walk on this Dask cluster (default: none)")
    ap.add_argument("--tables", default="walk,cameras", help="which tables: walk, cameras or both (default walk,cameras)")
    args = ap.parse_args(argv)
    tables = args.tables.split(",")
    if "walk" in tables:
        walk_table(args.workers, args.frames, args.repeat, args.scheduler)
    if "cameras" in tables:
        if args.synth_frames <= 2:
            ap.error("--synth-frames must be more than 2")
        cameras_table(args.workers, args.cameras, args.synth_frames, args.repeat)
    return 0


if __name__ == "__main__":
    sys.exit(main())
