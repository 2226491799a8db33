"""A skeleton fitted to a result's keypoints, for a result without ``skeleton.json`` (a ``--no-track`` run).

The bone lengths are the medians over the frames that have both ends of each bone; a keypoint missing in
a frame is filled by linear interpolation in time between the nearest frames that have it (held at the
ends), then inverse kinematics turns the skeleton onto every frame's keypoints. A frame that needed any
filling is marked ``filled``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hullpose.body.kinematics import BONE_JOINTS, JOINT_NAMES, Skeleton, bone_lengths_of, inverse_kinematics
from hullpose.errors import HullposeError
from hullpose.export._common import Markers
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.io.skeleton_file import Motion, read_skeleton

#: What the exports say on stderr when they fit the skeleton themselves.
FIT_NOTE = "no skeleton.json in {out}: fitting the skeleton to keypoints3d.json (median bone lengths, inverse kinematics, gaps interpolated)"


def filled_points(markers: Markers) -> np.ndarray:
    """(F, K, 3) the markers with every gap filled by linear interpolation over the frame index."""
    present = markers.present
    out = markers.points.copy()
    for k, name in enumerate(KEYPOINT_NAMES):
        have = present[:, k]
        if not have.any():
            raise HullposeError(f"cannot fit a skeleton: keypoint {name} is missing in every frame")
        for axis in range(3):
            out[:, k, axis] = np.interp(markers.frames, markers.frames[have], markers.points[have, k, axis])
    return out


def median_skeleton(markers: Markers) -> Skeleton:
    """The skeleton whose bone lengths are the medians over the frames with both ends of each bone."""
    lengths = bone_lengths_of(markers.points)  # NaN where an end is missing
    out = np.zeros(len(JOINT_NAMES))
    for j in BONE_JOINTS:
        seen = lengths[:, j][np.isfinite(lengths[:, j])]
        if seen.size == 0:
            raise HullposeError(f"cannot fit a skeleton: the bone ending at {JOINT_NAMES[j]} is never seen whole")
        out[j] = float(np.median(seen))
    return Skeleton(out)


def fit_motion(markers: Markers) -> Motion:
    """The motion of the median skeleton through the (gap-filled) markers."""
    skeleton = median_skeleton(markers)
    root, rotations = inverse_kinematics(filled_points(markers))
    states = tuple("tracked" if row.all() else "filled" for row in markers.present)
    return Motion(skeleton, markers.frames.copy(), root, rotations, states)


def motion_of(out: Path, markers: Markers, say=print) -> Motion:
    """``OUT/skeleton.json``'s motion when the result has one, else :func:`fit_motion` (and ``say`` so).
    ``out`` is a result folder, or a keypoints file whose folder holds the skeleton."""
    folder = Path(out) if Path(out).is_dir() else Path(out).parent
    path = folder / "skeleton.json"
    if path.is_file():
        motion, meta = read_skeleton(path)
        if meta.get("units", "m") != markers.units:
            raise HullposeError(f"{path} is in {meta.get('units')}, keypoints3d.json in {markers.units}")
        return motion
    say(FIT_NOTE.format(out=folder))
    return fit_motion(markers)
