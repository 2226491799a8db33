"""hullpose: markerless 3D human motion capture from calibrated multi-camera silhouettes.

The stages are subpackages, in pipeline order: :mod:`hullpose.io` (cameras, calibration, captures,
result files), :mod:`hullpose.hull` (silhouettes, grid, carving), :mod:`hullpose.skeleton` (thinning,
graph, rules 1-3), :mod:`hullpose.body` (rules 4-6: the 18 keypoints); :mod:`hullpose.pipeline` runs them
over a capture, :mod:`hullpose.cli` is the command line, :mod:`hullpose.synthetic` makes test captures.
"""

from __future__ import annotations

__version__ = "0.1.0"

from hullpose.io import (
    Camera,
    CameraGroup,
    load_calibration,
    open_capture,
    read_easymocap,
    read_opencv_folder,
    read_projection_folder,
    read_toml,
    save_calibration,
    write_easymocap,
    write_opencv_folder,
    write_projection_folder,
    write_toml,
)
from hullpose.pipeline import run_capture
from hullpose.skeleton import thin

__all__ = [
    "Camera",
    "CameraGroup",
    "load_calibration",
    "open_capture",
    "read_easymocap",
    "read_opencv_folder",
    "read_projection_folder",
    "read_toml",
    "run_capture",
    "save_calibration",
    "thin",
    "write_easymocap",
    "write_opencv_folder",
    "write_projection_folder",
    "write_toml",
]
