"""Picture of the real `dancer` frame: the reconstructed skeleton reprojected onto two of its images.

    python benchmarks/figure_dancer.py [--out docs/dancer.png] [--cameras cam00,cam04]

The frame has no ground truth; the picture is how one checks it by eye (head on top, feet on the
floor, arms along the outstretched arms).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from hullpose.io.capture import open_capture
from hullpose.io.overlay import draw_keypoints
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.pipeline import Reconstructor

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "docs" / "dancer.png")
    ap.add_argument("--cameras", default="cam00,cam04", help="two camera names (default: cam00,cam04)")
    args = ap.parse_args(argv)
    root = SHARED / "dancer"
    if not root.is_dir():
        print(f"skipped: {root} not found")
        return 0
    cap = open_capture(root)
    res = Reconstructor(cap).keypoints(cap.frames[0])
    if res.keypoints is None:
        print(f"the dancer frame failed at {res.stage}: {res.reason}")
        return 1
    panels = []
    for name in args.cameras.split(","):
        i = cap.cameras.names.index(name)
        img = draw_keypoints(cap.read_image(i, cap.frames[0]), cap.cameras[i], res.keypoints)
        cv2.putText(img, name, (10, 25), cv2.FONT_HERSHEY_SIMPLEX, 0.8, (255, 255, 255), 2, cv2.LINE_AA)
        panels.append(img)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(args.out), cv2.cvtColor(np.hstack(panels), cv2.COLOR_RGB2BGR))
    up = cap.cameras.up_vector
    z = res.keypoints[:, :3] @ up
    print(f"wrote {args.out}; status {res.status} {res.reason}")
    print(f"head height {z[0]:.2f}, feet heights {z[KEYPOINT_NAMES.index('left_foot')]:.2f} / {z[KEYPOINT_NAMES.index('right_foot')]:.2f} ({cap.cameras.units})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
