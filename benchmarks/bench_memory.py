"""Peak memory of ``hullpose run`` on a short and a long stretch of one capture: it should stay flat.

Writes a synthetic 8-camera walk (masks only, 640x480, 300 frames at 200 fps, so that the walker stays
inside the ring of cameras) into a temporary folder, then runs
``hullpose run CAP -o OUT --workers 1 --frames 0:N`` for N = 30 and N = 300, each in a fresh Python child
process that calls ``hullpose.cli.main`` and reports its own peak RSS (``getrusage(RUSAGE_SELF)``), so the
two measurements do not share a maximum. Prints a markdown table and the growth of the long run over the
short one against the limit: at most 15 % + 30 MB more.

    python benchmarks/bench_memory.py [--frames 300] [--short 30] [--size 640x480]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

LIMIT_SHARE = 0.15  # the long run may use this share more than the short one ...
LIMIT_MB = 30.0  # ... plus this many MB
#: 300 frames of the walk at 30 fps cover 9 m and leave the views of the 4 m ring of cameras; at 200 fps 1.4 m.
FPS = 200.0


def child(capture: str, out: str, frames: int) -> int:
    """Run the CLI in this process on the first ``frames`` frames; print wall seconds and peak RSS as JSON."""
    from hullpose.cli import main

    t = time.perf_counter()
    rc = main(["run", capture, "-o", out, "--workers", "1", "--frames", f"0:{frames}"])
    wall = time.perf_counter() - t
    rss_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kilobytes on Linux
    print(json.dumps({"rc": rc, "wall_s": wall, "rss_mb": rss_kb / 1024}))
    return 0


def measure(capture: Path, out: Path, frames: int) -> dict:
    """One measurement in a fresh child process (its own peak RSS)."""
    cmd = [sys.executable, __file__, "--child", str(capture), str(out), str(frames)]
    proc = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def verdict(short: dict, long: dict) -> tuple[float, float, bool]:
    """Growth of the long run over the short one, in % and MB, and whether it is within the limit."""
    mb = long["rss_mb"] - short["rss_mb"]
    pct = 100.0 * mb / short["rss_mb"]
    return pct, mb, long["rss_mb"] <= short["rss_mb"] * (1 + LIMIT_SHARE) + LIMIT_MB


def table(rows: list[tuple[int, dict]]) -> str:
    """The markdown table of the measurements."""
    lines = ["| frames | wall s | peak RSS MB |", "|---|---|---|"]
    lines += [f"| {n} | {m['wall_s']:.1f} | {m['rss_mb']:.1f} |" for n, m in rows]
    return "\n".join(lines)


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` as a pair of ints."""
    w, h = (int(v) for v in text.lower().split("x"))
    return w, h


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300, help="frames of the capture and of the long run (default 300)")
    ap.add_argument("--short", type=int, default=30, help="frames of the short run (default 30)")
    ap.add_argument("--size", type=parse_size, default=(640, 480), help="image size WxH (default 640x480)")
    ap.add_argument("--fps", type=float, default=FPS, help=f"frame rate of the walk (default {FPS:g})")
    ap.add_argument("--child", nargs=3, metavar=("CAP", "OUT", "N"), help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.child[0], args.child[1], int(args.child[2]))

    from hullpose.synthetic import write_capture

    with tempfile.TemporaryDirectory() as tmp:
        cap = Path(tmp) / "capture"
        t = time.perf_counter()
        write_capture(cap, motion="walk", frames=args.frames, cameras=8, size=args.size, rgb=False, seed=0, fps=args.fps)
        print(f"wrote {args.frames} frames, 8 cameras, {args.size[0]}x{args.size[1]} masks in {time.perf_counter() - t:.1f} s")
        rows = [(n, measure(cap, Path(tmp) / f"out{n}", n)) for n in (args.short, args.frames)]
    print()
    print(table(rows))
    pct, mb, ok = verdict(rows[0][1], rows[1][1])
    print()
    print(
        f"growth {args.frames} vs {args.short} frames: {pct:+.1f} % ({mb:+.1f} MB); "
        f"limit {100 * LIMIT_SHARE:.0f} % + {LIMIT_MB:.0f} MB: {'within' if ok else 'EXCEEDED'}"
    )
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
