"""Input and output: cameras, calibration files, capture folders, the result format, files to look at.

Cameras
    Camera, CameraGroup          pinhole + OpenCV distortion; the calibrated rig with its up axis and units
Calibration
    load_calibration, save_calibration, detect_format
    read_easymocap / write_easymocap, read_projection_folder / write_projection_folder,
    read_opencv_folder / write_opencv_folder, read_toml / write_toml
Captures
    open_capture, Capture        a capture folder: calibration, masks, images or videos, clean plates
Results
    KEYPOINT_NAMES, BONES, write_keypoints, read_keypoints     the 18-keypoint ``keypoints3d.json``
    write_ply_mesh, write_ply_points, write_obj                hull meshes and skeleton point clouds
    draw_keypoints                                             the skeleton over a camera image
    silhouette_png, outline_silhouette, contact_sheet          what ``hullpose masks`` writes
    runlog (module)                                            ``log.jsonl``: header, records' keypoints, reading back
"""

from hullpose.io.calibration import (
    detect_format,
    load_calibration,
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
from hullpose.io.cameras import Camera, CameraGroup
from hullpose.io.capture import Capture, open_capture
from hullpose.io.keypoints import BONES, KEYPOINT_NAMES, read_keypoints, write_keypoints
from hullpose.io.meshes import write_obj, write_ply_mesh, write_ply_points
from hullpose.io.overlay import contact_sheet, draw_keypoints, outline_silhouette, silhouette_png

__all__ = [
    "BONES",
    "KEYPOINT_NAMES",
    "Camera",
    "CameraGroup",
    "Capture",
    "detect_format",
    "contact_sheet",
    "draw_keypoints",
    "outline_silhouette",
    "silhouette_png",
    "load_calibration",
    "open_capture",
    "read_easymocap",
    "read_keypoints",
    "read_opencv_folder",
    "read_projection_folder",
    "read_toml",
    "save_calibration",
    "write_easymocap",
    "write_keypoints",
    "write_obj",
    "write_opencv_folder",
    "write_ply_mesh",
    "write_ply_points",
    "write_projection_folder",
    "write_toml",
]
