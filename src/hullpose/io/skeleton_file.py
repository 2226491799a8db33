"""The ``skeleton.json`` result: a tracked sequence as one skeleton (bone lengths) and its motion.

Layout (conventions in :mod:`hullpose.body.kinematics`)::

    {"format": "hullpose-skeleton", "version": 1, "units": "m", "up": "+z", "fps": 30.0,
     "rest_pose": "T-pose, the person's left along +x, facing -y, up +z",
     "quaternions": "w, x, y, z; local to the parent joint",
     "joints": [{"name": "pelvis", "parent": null, "keypoint": "pelvis", "offset": [0, 0, 0], "length": 0}, ...20...],
     "frames": [{"frame": 0, "root": [x, y, z], "rotations": [[w, x, y, z], ...20...], "state": "tracked"}, ...]}

``state`` of a frame: ``tracked`` (fitted to its own evidence), ``filled`` (no usable evidence: made from
its neighbours) or ``reinitialised`` (the track was lost and started again from this frame's keypoints).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hullpose.body.kinematics import (
    JOINT_NAMES,
    KEYPOINT_OF_JOINT,
    PARENT,
    Skeleton,
    forward_kinematics,
    joint_keypoints,
    matrices_to_quaternions,
    quaternions_to_matrices,
)
from hullpose.errors import HullposeError
from hullpose.io.atomic import write_text_atomically
from hullpose.io.keypoints import KEYPOINT_NAMES

FORMAT = "hullpose-skeleton"
VERSION = 1
#: The values a frame's ``state`` takes.
FRAME_STATES: tuple[str, ...] = ("tracked", "filled", "reinitialised")


@dataclass(frozen=True)
class Motion:
    """A skeleton moving through a sequence.

    Attributes
    ----------
    skeleton : Skeleton
    frames : (F,) ndarray of int
    root : (F, 3) ndarray
        Pelvis positions, capture units.
    rotations : (F, J, 3, 3) ndarray
        Local joint rotations.
    states : tuple of str
        One of :data:`FRAME_STATES` per frame.
    """

    skeleton: Skeleton
    frames: np.ndarray
    root: np.ndarray
    rotations: np.ndarray
    states: tuple[str, ...]

    def joint_positions(self) -> np.ndarray:
        """(F, J, 3) world positions of the 20 joints."""
        return forward_kinematics(self.skeleton, self.root, self.rotations)[0]

    def keypoints(self) -> np.ndarray:
        """(F, 18, 3) the 18 keypoints of the motion."""
        return joint_keypoints(self.joint_positions())


def write_skeleton(path: Path, motion: Motion, *, units: str = "m", up: str = "+z", fps: float | None = None) -> None:
    """Write ``motion`` as ``skeleton.json``, atomically (a temporary file renamed)."""
    offsets = motion.skeleton.offsets
    joints = [
        {
            "name": name,
            "parent": None if PARENT[j] < 0 else JOINT_NAMES[PARENT[j]],
            "keypoint": None if KEYPOINT_OF_JOINT[j] < 0 else KEYPOINT_NAMES[KEYPOINT_OF_JOINT[j]],
            "offset": [float(v) for v in offsets[j]],
            "length": float(motion.skeleton.lengths[j]),
        }
        for j, name in enumerate(JOINT_NAMES)
    ]
    quats = matrices_to_quaternions(motion.rotations)
    frames = [
        {"frame": int(f), "root": [float(v) for v in motion.root[i]], "rotations": [[float(v) for v in q] for q in quats[i]], "state": motion.states[i]}
        for i, f in enumerate(motion.frames)
    ]
    doc = {
        "format": FORMAT, "version": VERSION, "units": units, "up": up, "fps": fps,
        "rest_pose": "T-pose, the person's left along +x, facing -y, up +z",
        "quaternions": "w, x, y, z; local to the parent joint",
        "joints": joints, "frames": frames,
    }  # fmt: skip
    write_text_atomically(Path(path), json.dumps(doc) + "\n")


def read_skeleton(path: Path) -> tuple[Motion, dict]:
    """Read a ``skeleton.json``; returns the motion and the file's metadata (units, up, fps).

    Raises :class:`~hullpose.errors.HullposeError` naming the file and the problem when it is not one.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise HullposeError(f"{path}: cannot read a skeleton file: {exc}") from exc
    try:
        return _motion_of(doc), {"units": doc.get("units", "m"), "up": doc.get("up", "+z"), "fps": doc.get("fps")}
    except (KeyError, TypeError, ValueError, IndexError, AttributeError) as exc:
        raise HullposeError(f"{path}: not a hullpose skeleton file: {exc}") from exc


def _motion_of(doc: dict) -> Motion:
    if doc.get("format") != FORMAT or doc.get("version") != VERSION:
        raise ValueError(f"format {doc.get('format')!r} version {doc.get('version')!r}, expected {FORMAT!r} {VERSION}")
    names = [j["name"] for j in doc["joints"]]
    if names != list(JOINT_NAMES):
        raise ValueError(f"joints {names}, expected {list(JOINT_NAMES)}")
    skeleton = Skeleton.from_offsets(np.array([j["offset"] for j in doc["joints"]], float))
    records = doc["frames"]
    quats = np.array([r["rotations"] for r in records], float).reshape(len(records), len(JOINT_NAMES), 4)
    states = tuple(str(r["state"]) for r in records)
    if not set(states) <= set(FRAME_STATES):
        raise ValueError(f"frame states {sorted(set(states) - set(FRAME_STATES))}, expected some of {FRAME_STATES}")
    root = np.array([r["root"] for r in records], float).reshape(len(records), 3)
    if not (np.all(np.isfinite(root)) and np.all(np.isfinite(quats)) and np.all(np.linalg.norm(quats, axis=-1) > 0)):
        raise ValueError("root positions and rotations must be finite, rotations non-zero")
    frames = np.array([int(r["frame"]) for r in records], dtype=int)
    return Motion(skeleton, frames, root, quaternions_to_matrices(quats), states)
