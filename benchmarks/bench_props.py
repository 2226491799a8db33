"""Props: the package's synthetic body squatting over a stool, and how thick the shared captures' feet are.

``python benchmarks/bench_props.py`` reconstructs the synthetic squat (8 cameras, 640x480) alone and over a
stool whose seat is just under the pelvis, with legs of several radii, at grid heights 128 and 256, and
prints MPJPE (mm). ``--snapshot DIR`` (a ``keypoints_snapshot.py --write DIR``) instead reruns the
registration on every 2nd saved frame of every shared capture and prints the feet's thickness
(:func:`hullpose.body.extremities.limb_radius` in units of ``ANKLE_RADIUS * stature0``; the thinner foot
of each frame), against which :data:`hullpose.body.extremities.THIN_LIMB` was set.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from hullpose import synthetic as syn
from hullpose.body import extremities, register, registration
from hullpose.body.proportions import ANKLE_RADIUS
from hullpose.hull.carving import visual_hull
from hullpose.io.cameras import CameraGroup
from hullpose.skeleton.anchors import top_peaks
from hullpose.skeleton.thinning import thin_listed
from hullpose.synthetic.body import Capsule, Ellipsoid, body_primitives


def mpjpe_mm(rig: CameraGroup, primitives: list, truth: np.ndarray, grid: int) -> float:
    """MPJPE (mm) of one frame from the exact silhouettes of ``primitives``."""
    hull = visual_hull(rig, syn.render_masks(list(rig), primitives), grid_height=grid)
    t = thin_listed(hull.occupancy, fixed=top_peaks(hull.occupancy, rig.up_vector))
    kp = register(hull.with_occupancy(t.skeleton, kind="skeleton", listed=t), hull, up=rig.up_vector, listed=t).keypoints
    return float(np.nanmean(np.linalg.norm(kp[:, :3] - truth, axis=1)) * 1000)


def stool(pelvis: np.ndarray, leg_radius: float, spread: float = 0.15) -> list:
    """The test's stool (tests/body/test_props.py): a 40 cm disc just under the pelvis on four legs."""
    h = max(pelvis[2] - 0.12, 0.25)
    seat = Ellipsoid("seat", np.array([pelvis[0], pelvis[1], h]), np.eye(3), np.array([0.2, 0.2, 0.03]), "shirt")
    corners = ((spread, spread), (-spread, spread), (spread, -spread), (-spread, -spread))
    return [seat] + [
        Capsule(f"leg{i}", np.array([pelvis[0] + dx, pelvis[1] + dy, h]), np.array([pelvis[0] + dx, pelvis[1] + dy, 0.0]), leg_radius, "shirt")
        for i, (dx, dy) in enumerate(corners)
    ]


def stool_table(frames: list[int], radii: list[float]) -> None:
    rig = CameraGroup(syn.ring_cameras(8, size=(640, 480)))
    print("| grid | squat frame | alone | " + " | ".join(f"stool, legs r {100 * r:.1f} cm" for r in radii) + " |")
    print("|---|---|---|" + "---|" * len(radii))
    for grid in (128, 256):
        for f in frames:
            pose = syn.motion_pose("squat", f, 30.0)
            truth = syn.pose_keypoints(pose)
            row = [mpjpe_mm(rig, body_primitives(pose), truth, grid)]
            row += [mpjpe_mm(rig, body_primitives(pose) + stool(truth[3], r), truth, grid) for r in radii]
            print(f"| {grid} | {f} | " + " | ".join(f"{v:.1f}" for v in row) + " |", flush=True)


def feet_thickness(snapshot: Path) -> None:
    sys.path.insert(0, str(Path(__file__).parent))
    from keypoints_snapshot import _unpack

    found = extremities.find_feet
    seen: list[float] = []

    def recording(ev, head, ends, stature0):
        feet, pelvis = found(ev, head, ends, stature0)
        seen.append(min(extremities.limb_radius(ev, head, n, stature0) for n in feet) / (ANKLE_RADIUS * stature0))
        return feet, pelvis

    registration.find_feet = recording
    print("| capture | frames | thinner foot, least | 1st percentile | median |")
    print("|---|---|---|---|---|")
    every: list[float] = []
    for path in sorted(snapshot.glob("*.npz")):
        z = np.load(path)
        seen.clear()
        for i in range(0, len(z["frames"]), 2):
            register(_unpack(z, "skel", i), _unpack(z, "hull", i), up=z["up"])
        r = np.array(seen)
        every += seen
        print(f"| {path.stem} | {len(r)} | {r.min():.2f} | {np.percentile(r, 1):.2f} | {np.median(r):.2f} |", flush=True)
    r = np.array(every)
    print(f"| **all** | {len(r)} | {r.min():.2f} | {np.percentile(r, 1):.2f} | {np.median(r):.2f} |")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--frames", default="5,15,25", help="squat frames (default: %(default)s)")
    ap.add_argument("--radii", default="0.015,0.02,0.025,0.03", help="stool leg radii, metres (default: %(default)s)")
    ap.add_argument("--snapshot", type=Path, help="a keypoints_snapshot.py --write DIR: print the shared captures' feet thickness instead")
    args = ap.parse_args(argv)
    if args.snapshot is not None:
        feet_thickness(args.snapshot)
    else:
        stool_table([int(f) for f in args.frames.split(",")], [float(r) for r in args.radii.split(",")])
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
