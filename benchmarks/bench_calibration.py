"""MPJPE with a calibration that is a little wrong: every camera's extrinsics perturbed so that the ground
truth reprojects ``--rms`` pixels RMS (default 2) from where the exact calibration puts it (a random rotation
of a few mrad and translation of a few mm per camera, seeded: :func:`hullpose.synthetic.perturb_cameras`).

For each capture (every ``--step``-th frame; silhouettes as ``run`` makes them, or from the images with
``name:subtract``): MPJPE with the exact calibration, then with each seed's perturbed one, carving with
every camera and with all but one (``--min-views N-1``, or for image silhouettes the unsure-camera tolerance
the confident hull already has), and the share of frames over 100 mm carving with every camera.

    python benchmarks/bench_calibration.py [--captures walk,raise_hands_rgb:subtract] [--seeds 0,1,2] [--rms 2]
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np

from hullpose.cli import known_fps
from hullpose.evaluation import Evaluation, evaluate_arrays, ground_truth_of
from hullpose.io.cameras import CameraGroup
from hullpose.io.capture import open_capture
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.pipeline import PipelineOptions, Reconstructor, run_capture
from hullpose.synthetic import perturb_cameras, reprojection_rms

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def evaluate(cap, options: PipelineOptions, frames: list[int], gt: np.ndarray, tracked: bool = False) -> Evaluation:
    """The evaluation of the per-frame keypoints, or with ``tracked`` of the keypoints a default run
    writes (the frames reconstructed and then tracked, :func:`~hullpose.pipeline.run_capture`)."""
    if tracked:
        with tempfile.TemporaryDirectory() as out:
            run = run_capture(cap, Path(out), frames=frames, options=options, workers=1)
        kp = run.tracked.keypoints if run.tracked is not None else np.stack([r.keypoints for r in run.results])
        return evaluate_arrays(kp, gt, frames=frames)
    rec = Reconstructor(cap, options)
    pred = []
    for f in frames:
        kp = rec.keypoints(f).keypoints
        if kp is None:
            kp = np.full((len(KEYPOINT_NAMES), 4), np.nan)
            kp[:, 3] = 0
        pred.append(kp)
    return evaluate_arrays(np.stack(pred), gt, frames=frames)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--captures", default="walk,kick,raise_hands_rgb,raise_hands_rgb:subtract")
    ap.add_argument("--seeds", default="0,1,2")
    ap.add_argument("--rms", type=float, default=2.0, help="RMS reprojection error, pixels (default: %(default)s)")
    ap.add_argument("--step", type=int, default=3)
    ap.add_argument("--tracked", action="store_true", help="judge what a default run writes: every --step-th frame reconstructed, then tracked")
    args = ap.parse_args(argv)
    if not SHARED.is_dir():
        print(f"skipped: {SHARED} not found (the shared captures are needed)")
        return 0
    seeds = [int(s) for s in args.seeds.split(",")]
    print("| capture | silhouettes | calibration | RMS px | rotation mrad (mean) | translation mm (mean) | MPJPE mm, all views | MPJPE mm, N-1 views | frames > 100 mm %, all views | presence % |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for spec in args.captures.split(","):
        name, _, source = spec.partition(":")
        source = source or "auto"
        cap = open_capture(SHARED / name)
        cap.fps = known_fps(cap)[0]  # tracking smooths in seconds
        frames = cap.frames[:: args.step]
        gt = ground_truth_of(SHARED / name, frames)
        pts = gt.reshape(-1, 3)  # the body's keypoints: what the 2 px reprojection error is measured on
        n = len(cap.cameras)
        exact = list(cap.cameras)
        base = PipelineOptions(silhouettes=source)
        used = Reconstructor(cap, base).source
        image_source = used in ("subtract", "adaptive")
        source = "masks" if used == "mask" else used
        # image silhouettes: the confident hull already lets one unsure camera be outvoted; N-1 is for masks
        loose = base if image_source else dataclasses.replace(base, min_views=n - 1)
        for label, cams in [("exact", exact)] + [(f"perturbed, seed {s}", perturb_cameras(exact, pts, rms_px=args.rms, seed=s)) for s in seeds]:
            cap.cameras = CameraGroup(cams, up=cap.cameras.up, units=cap.cameras.units)
            rms = np.sqrt(np.mean([reprojection_rms(a, b, pts) ** 2 for a, b in zip(exact, cams)]))
            rot = np.mean([np.arccos(np.clip((np.trace(a.R.T @ b.R) - 1) / 2, -1, 1)) * 1e3 for a, b in zip(exact, cams)])
            shift = np.mean([np.linalg.norm(a.t - b.t) * 1e3 for a, b in zip(exact, cams)])  # |t' - t|: the centres move more (rotation x distance)
            ev = evaluate(cap, base, frames, gt, args.tracked)
            m_tol = ev.mpjpe_mm if image_source else evaluate(cap, loose, frames, gt, args.tracked).mpjpe_mm
            print(
                f"| {name} | {source} | {label} | {rms:.2f} | {rot:.2f} | {shift:.1f} | {ev.mpjpe_mm:.1f} | {m_tol:.1f} "
                f"| {100 * ev.over_100:.1f} | {100 * ev.presence:.1f} |",
                flush=True,
            )
        cap.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
