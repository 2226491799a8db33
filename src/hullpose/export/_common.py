"""What every export reads and shares: the result's markers, frame times, unit scales, the Y-up axis
mapping and atomic file writes.

Axis legend: F frames, K = 18 keypoints.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullpose.body.kinematics import swing
from hullpose.errors import HullposeError
from hullpose.io.cameras import up_vector
from hullpose.io.keypoints import read_keypoints

#: Metres per unit of the units a result may be in.
METRES_PER_UNIT: dict[str, float] = {"m": 1.0, "cm": 0.01, "mm": 0.001}


@dataclass(frozen=True)
class Markers:
    """A result's keypoints as marker trajectories.

    ``points`` (F, K, 3) are in the result's units and world axes, NaN where a keypoint is missing;
    ``confidence`` (F, K) is 0 there.
    """

    frames: np.ndarray
    points: np.ndarray
    confidence: np.ndarray
    units: str
    up: str
    fps: float

    @property
    def present(self) -> np.ndarray:
        """(F, K) whether each keypoint was found."""
        return (self.confidence > 0) & np.all(np.isfinite(self.points), axis=-1)

    @property
    def times(self) -> np.ndarray:
        """(F,) seconds of each frame: its capture frame index over the frame rate."""
        return self.frames / self.fps

    @property
    def rate(self) -> float:
        """Frames per second of the exported rows (the capture's rate over the frame step)."""
        return self.fps / frame_step(self.frames)


def result_file(out: Path) -> Path:
    """``OUT/keypoints3d.json`` of a result folder, or ``out`` itself when it is a file."""
    out = Path(out)
    return out / "keypoints3d.json" if out.is_dir() else out


def read_markers(out: Path, fps: float | None = None) -> Markers:
    """The markers of a result folder (or keypoints file); ``fps`` overrides the file's frame rate."""
    path = result_file(out)
    frames, kp, header = read_keypoints(path)
    if not frames:
        raise HullposeError(f"{path}: no frames to export")
    rate = fps or header.get("fps")
    if not isinstance(rate, (int, float)) or not rate > 0:
        raise HullposeError(f"{path}: the result has no frame rate (fps); give one with --fps")
    points = kp[..., :3].copy()
    conf = np.where(np.isfinite(kp[..., 3]), kp[..., 3], 0.0)
    points[conf <= 0] = np.nan
    markers = Markers(np.asarray(frames, int), points, conf, str(header.get("units", "m")), str(header.get("up", "+z")), float(rate))
    frame_step(markers.frames)  # refuse uneven frames now, before any file is written
    return markers


def frame_step(frames: np.ndarray) -> int:
    """The constant step between consecutive frames (1 for a single frame); uneven frames are refused,
    since BVH, TRC and C3D have one sampling rate."""
    steps = np.unique(np.diff(np.asarray(frames, int)))
    if len(steps) == 0:
        return 1
    if len(steps) > 1 or steps[0] < 1:
        raise HullposeError(f"frames are not evenly spaced (steps {steps.tolist()}): these formats need one sampling rate")
    return int(steps[0])


def metres_per_unit(units: str) -> float:
    """Metres in one unit of ``units`` (``m``, ``cm``, ``mm``)."""
    if units not in METRES_PER_UNIT:
        raise HullposeError(f"cannot convert units {units!r} to metres (known: {', '.join(METRES_PER_UNIT)})")
    return METRES_PER_UNIT[units]


def y_up_matrix(up: str) -> np.ndarray:
    """(3, 3) rotation taking world coordinates with up axis ``up`` to Y-up ones.

    For ``+z`` up: ``(X, Y, Z) = (x, z, -y)``, a quarter turn about x, so a person facing -y faces +Z and
    their left stays +X. Other up axes turn by the smallest rotation taking up onto +Y.
    """
    if up == "+z":
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    try:
        up_axis = up_vector(up)
    except ValueError as exc:
        raise HullposeError(str(exc)) from None
    return swing(up_axis, np.array([[0.0, 1.0, 0.0]]))[0]
