"""TRC (track row column) marker file, as OpenSim reads it (``TRCFileAdapter``, ``MarkerData``).

Conventions: the 18 keypoints are the markers, in keypoints3d.json's order and names; Y up (world
``(x, y, z)`` with +z up becomes ``(X, Y, Z) = (x, z, -y)``, OpenSim's up axis being +Y); the result's
units (``Units`` in the header: ``m`` for the shared captures). ``Frame#`` counts the rows from 1 and
``Time`` is the capture frame's index over its fps (seconds). A missing marker leaves its three fields
empty, which OpenSim reads as NaN. Tab-separated, one header line of column labels and one of
``X1 Y1 Z1 ...``, then a blank line, then the data.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hullpose.export._common import Markers, y_up_matrix
from hullpose.io.atomic import write_text_atomically
from hullpose.io.keypoints import KEYPOINT_NAMES


def _field(v: float) -> str:
    return "" if not np.isfinite(v) else f"{v:.6f}"


def header_lines(markers: Markers, file_name: str) -> list[str]:
    """The five header lines (file type, rates and counts, marker names, coordinate labels)."""
    n, rate = len(markers.frames), f"{markers.rate:.6g}"
    names = "\t".join(f"{name}\t\t" for name in KEYPOINT_NAMES).rstrip("\t")
    coords = "\t".join(f"X{i}\tY{i}\tZ{i}" for i in range(1, len(KEYPOINT_NAMES) + 1))
    return [
        f"PathFileType\t4\t(X/Y/Z)\t{file_name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
        f"{rate}\t{rate}\t{n}\t{len(KEYPOINT_NAMES)}\t{markers.units}\t{rate}\t{int(markers.frames[0]) + 1}\t{n}",
        f"Frame#\tTime\t{names}",
        f"\t\t{coords}",
    ]


def trc_text(markers: Markers, file_name: str = "markers.trc") -> str:
    """The TRC file of ``markers``."""
    points = markers.points @ y_up_matrix(markers.up).T  # NaN stays NaN
    lines = header_lines(markers, file_name) + [""]
    for row, (t, frame_points) in enumerate(zip(markers.times, points), 1):
        values = "\t".join(_field(float(v)) for v in frame_points.ravel())
        lines.append(f"{row}\t{t:.6f}\t{values}")
    return "\n".join(lines) + "\n"


def write_trc(path: Path, markers: Markers) -> None:
    """Write ``markers`` as a TRC file, atomically."""
    path = Path(path)
    write_text_atomically(path, trc_text(markers, path.name))
