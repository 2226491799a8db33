"""A result folder made of a capture's ground truth, for tests of what reads results (overlay, eval plots)."""

from __future__ import annotations

import json

from hullpose.io.keypoints import INDEX


def write_gt_result(capture, out, shift_mm: float = 0.0):
    """A result folder holding the capture's ground truth (confidence 0.9), the left hand moved by
    ``shift_mm`` along x and missing in frame 1."""
    out.mkdir(parents=True, exist_ok=True)
    doc = json.loads((capture / "gt" / "keypoints3d.json").read_text())
    for f in doc["frames"]:
        f["keypoints3d"] = [[*p, 0.9] for p in f["keypoints3d"]]
        f["keypoints3d"][INDEX["left_hand"]][0] += shift_mm / 1000
    doc["frames"][1]["keypoints3d"][INDEX["left_hand"]] = [None, None, None, 0.0]
    (out / "keypoints3d.json").write_text(json.dumps(doc))
    return out
