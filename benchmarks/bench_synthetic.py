"""Accuracy on the package's own synthetic captures: another body, other camera rings, no shared data.

The shared captures are all one generator's body; this is the check that the registration does not fit
it. :func:`hullpose.synthetic.write_capture` renders its articulated capsule body (exact masks, ground
truth) for each built-in motion on rings of 8, 6 and 4 cameras, and the whole pipeline runs on every
``--step``-th frame. Prints MPJPE (mm), presence and left/right swaps per motion and ring.

Run: ``python benchmarks/bench_synthetic.py [--frames 30] [--step 5]``
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from hullpose import synthetic
from hullpose.io.capture import open_capture
from hullpose.evaluation import evaluate_arrays, ground_truth_of
from hullpose.pipeline import PipelineOptions, Reconstructor

#: (cameras, image size, grid height): small images keep the rendering quick; the grid suits them.
RINGS = ((8, (640, 480), 128), (6, (800, 600), 192), (4, (640, 480), 128))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", type=int, default=30, help="frames rendered per capture (default 30)")
    ap.add_argument("--step", type=int, default=5, help="every STEP-th frame is reconstructed (default 5)")
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args(argv)
    print("| motion | cameras | image | grid | frames | MPJPE mm | presence % | L/R swapped % |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for motion in synthetic.MOTIONS:
            for cams, size, grid in RINGS:
                path = synthetic.write_capture(Path(tmp) / f"{motion}_{cams}", motion=motion, frames=args.frames, cameras=cams, size=size, rgb=False, seed=args.seed)
                cap = open_capture(path)
                rec = Reconstructor(cap, PipelineOptions(grid_height=grid))
                frames = cap.frames[:: args.step]
                pred = np.stack([rec.keypoints(f).keypoints for f in frames])
                ev = evaluate_arrays(pred, ground_truth_of(path, frames))
                print(
                    f"| {motion} | {cams} | {size[0]}x{size[1]} | {grid} | {len(frames)} | {ev.mpjpe_mm:.1f} "
                    f"| {100 * ev.presence:.1f} | {100 * ev.swapped:.1f} |",
                    flush=True,
                )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
