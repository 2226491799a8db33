"""The shared 8-camera captures seen by 6, 5 and 4 of their cameras, per frame and tracked.

hullpose has to hold on rigs of 4 to 12 cameras, and the shared captures with the realistic body are
mostly 8-camera rings. Leaving some of a ring's cameras out (``hullpose run --exclude-cameras``) gives
other rigs with the same body, motion and ground truth. The cameras are taken in their order around the
person (by azimuth about the ring's centre, from the first one calibrated), and each rig keeps these
places of the ring:

- ``8``: all of them (the reference);
- ``6 (opposite out)``: two opposite cameras left out;
- ``6 (neighbours out)``: two neighbours left out, so one side is seen from afar only;
- ``5``: places 0, 1, 3, 5 and 6;
- ``4 (even)`` and ``4 (odd)``: every other camera, 90 degrees apart (on the shared rings, whose
  cameras alternate between two heights, each is four cameras at one height).

Prints, per capture and rig, the cameras kept with their heights, and per frame against tracked the
MPJPE, frames over 100 mm, left/right swaps and the bone spread; with ``--online``, also the MPJPE and
frames over 100 mm tracked online at the default lag.

    python benchmarks/bench_subsets.py [--captures walk,jumping_jacks,squat,kick] [--rigs "8,4 (even)"] [--online]
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from bench_tracking import SHARED, per_frame
from hullpose.evaluation import Evaluation, evaluate_arrays, ground_truth_of
from hullpose.io.capture import open_capture
from hullpose.tracking import track
from hullpose.tracking.online import track_online

#: Rig name -> the places of an 8-camera ring it keeps (0 = the first calibrated camera, then around).
RIGS: dict[str, tuple[int, ...]] = {
    "8": tuple(range(8)),
    "6 (opposite out)": (1, 2, 3, 5, 6, 7),
    "6 (neighbours out)": (2, 3, 4, 5, 6, 7),
    "5": (0, 1, 3, 5, 6),
    "4 (even)": (0, 2, 4, 6),
    "4 (odd)": (1, 3, 5, 7),
}
CAPTURES = ("walk", "jumping_jacks", "squat", "kick")


def ring_order(centres: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Indices of cameras (centres (C, 3)) in their order around the ring's centre about ``up``, from the first."""
    offset = centres - centres.mean(axis=0)
    offset -= np.outer(offset @ up, up)
    across = offset[0] / np.linalg.norm(offset[0])
    azimuth = np.arctan2(offset @ np.cross(up, across), offset @ across)
    return np.argsort((azimuth - azimuth[0]) % (2 * np.pi), kind="stable")  # the first's is 0 up to rounding: keep it first


def run_rig(root: Path, places: tuple[int, ...], online: bool = False) -> tuple[str, Evaluation, Evaluation, Evaluation | None]:
    """The cameras kept (names, heights) and the per-frame, tracked and (``online``, else None) online
    tracked evaluations of one rig."""
    capture = open_capture(root)
    cameras = capture.cameras
    capture.close()  # only its calibration is needed here: per_frame opens it again without the cameras left out
    centres = np.array([c.center for c in cameras])
    if len(cameras) != 8:
        raise ValueError(f"{root.name} has {len(cameras)} cameras; the rigs are places of an 8-camera ring")
    kept = ring_order(centres, cameras.up_vector)[list(places)]
    exclude = tuple(c.name for i, c in enumerate(cameras) if i not in set(kept.tolist()))
    pf = per_frame(root, exclude=exclude)
    gt = ground_truth_of(root, pf.frames)
    tracked = track(pf.frames, pf.keypoints, pf.fps, **pf.evidence)
    live = evaluate_arrays(track_online(pf.frames, pf.keypoints, pf.fps, **pf.evidence).keypoints, gt, frames=pf.frames) if online else None
    heights = centres[kept] @ cameras.up_vector
    label = f"{' '.join(cameras[i].name for i in kept)} ({heights.min():.1f}-{heights.max():.1f} m)"
    return label, evaluate_arrays(pf.keypoints, gt, frames=pf.frames), evaluate_arrays(tracked.keypoints, gt, frames=pf.frames), live


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--captures", default=",".join(CAPTURES), help="comma-separated 8-camera captures (default: %(default)s)")
    ap.add_argument("--rigs", default=",".join(RIGS), help="comma-separated rig names (default: all)")
    ap.add_argument("--workers", type=int, default=2, help="processes (default 2)")
    ap.add_argument("--online", action="store_true", help="also track online, at the default lag")
    args = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    rigs = args.rigs.split(",")
    if unknown := [r for r in rigs if r not in RIGS]:
        ap.error(f"unknown rig(s) {unknown}; choose from {list(RIGS)}")
    jobs = [(name, rig) for name in args.captures.split(",") for rig in rigs]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(run_rig, [SHARED / n for n, _ in jobs], [RIGS[r] for _, r in jobs], [args.online] * len(jobs)))
    online_header = " online MPJPE mm (frames > 100 mm %) |" if args.online else ""
    print(f"| capture | rig | cameras (heights) | per frame MPJPE mm | tracked MPJPE mm | frames > 100 mm % (per frame / tracked) | L/R swapped % (tracked) | bone spread mm (tracked) |{online_header}")
    print("|---" * (8 + args.online) + "|")
    for (name, rig), (label, ev0, ev1, live) in zip(jobs, results):
        online_cell = f" {live.mpjpe_mm:.1f} ({100 * live.over_100:.1f}) |" if live is not None else ""
        print(
            f"| {name} | {rig} | {label} | {ev0.mpjpe_mm:.1f} | {ev1.mpjpe_mm:.1f} | {100 * ev0.over_100:.1f} / {100 * ev1.over_100:.1f} "
            f"| {100 * ev1.swapped:.1f} | {ev1.bone_spread_mm:.1f} |{online_cell}"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
