"""CSV table of the keypoints: one row per frame, ``frame, time, <keypoint>_x, _y, _z, _conf`` for the 18.

Conventions: the capture's world axes and units, as in keypoints3d.json (+z up, metres for the shared
captures); ``time`` in seconds (frame index over fps). A missing keypoint leaves x, y, z empty and has
confidence 0, so ``pandas.read_csv`` gives NaN there. Comma-separated, one header row.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path

import numpy as np

from hullpose.export._common import Markers
from hullpose.io.atomic import write_text_atomically
from hullpose.io.keypoints import KEYPOINT_NAMES


def columns() -> list[str]:
    """The header row."""
    return ["frame", "time"] + [f"{name}_{c}" for name in KEYPOINT_NAMES for c in ("x", "y", "z", "conf")]


def _row(frame: int, time: float, points: np.ndarray, confidence: np.ndarray) -> list[str]:
    out = [str(frame), f"{time:.6f}"]
    for p, c in zip(points, confidence):
        out += ["" if not np.isfinite(v) else f"{v:.6f}" for v in p] + [f"{c:.4f}"]
    return out


def csv_text(markers: Markers) -> str:
    """The CSV table of ``markers``."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(columns())
    for f, t, p, c in zip(markers.frames, markers.times, markers.points, markers.confidence):
        writer.writerow(_row(int(f), float(t), p, c))
    return buf.getvalue()


def write_csv(path: Path, markers: Markers) -> None:
    """Write ``markers`` as a CSV table, atomically."""
    write_text_atomically(Path(path), csv_text(markers))
