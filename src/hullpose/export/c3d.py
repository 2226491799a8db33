"""C3D export of the keypoints as labelled points, through ezc3d.

Conventions: the 18 keypoints are the points (``POINT:LABELS``), in keypoints3d.json's order and names;
the capture's world axes (+z up: ``POINT:X_SCREEN`` ``+X``, ``POINT:Y_SCREEN`` ``+Z``, the usual
screen axes of a Z-up lab) and the result's units (``POINT:UNITS``, ``m`` for the shared captures);
``POINT:RATE`` the capture's fps over the frame step, floating-point data. A missing point has residual
-1 (invalid, as C3D marks gaps; ezc3d reads it back as NaN); a found one residual 0.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hullpose.export._common import Markers
from hullpose.io.atomic import write_atomically
from hullpose.io.keypoints import KEYPOINT_NAMES

#: ``POINT:Y_SCREEN`` of each up axis (the axis pointing up on the viewer's screen).
_Y_SCREEN = {"+z": "+Z", "-z": "-Z", "+y": "+Y", "-y": "-Y", "+x": "+X", "-x": "-X"}


def point_arrays(markers: Markers) -> tuple[np.ndarray, np.ndarray]:
    """ezc3d's ``points`` (4, K, F), homogeneous, and ``residuals`` (1, K, F): -1 where missing."""
    present = markers.present
    xyz = np.where(present[..., None], markers.points, np.nan)
    points = np.ones((4, len(KEYPOINT_NAMES), len(markers.frames)))
    points[:3] = np.transpose(xyz, (2, 1, 0))
    residuals = np.where(present, 0.0, -1.0).T[None]
    return points, residuals


def c3d_object(markers: Markers):
    """The ``ezc3d.c3d`` object of ``markers``."""
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [markers.rate]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(KEYPOINT_NAMES)
    c["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = tuple("hullpose keypoint" for _ in KEYPOINT_NAMES)
    c.add_parameter("POINT", "UNITS", markers.units)
    c.add_parameter("POINT", "X_SCREEN", "+X")
    c.add_parameter("POINT", "Y_SCREEN", _Y_SCREEN.get(markers.up, "+Z"))
    points, residuals = point_arrays(markers)
    c["data"]["points"] = points
    c["data"]["meta_points"] = {"residuals": residuals, "camera_masks": np.zeros((7,) + residuals.shape[1:], bool)}
    return c


def write_c3d(path: Path, markers: Markers) -> None:
    """Write ``markers`` as a C3D file, atomically."""
    c = c3d_object(markers)
    write_atomically(Path(path), lambda tmp: c.write(str(tmp)))
