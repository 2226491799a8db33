"""The 18-keypoint skeleton model and the ``keypoints3d.json`` result format.

Axis legend: F frames, J = 18 keypoints.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from hullpose.errors import HullposeError
from hullpose.io.atomic import write_text_atomically

#: The 18 keypoints in the order of every result file (left/right are the person's own).
KEYPOINT_NAMES: tuple[str, ...] = (
    "head", "neck", "chest", "pelvis",
    "left_shoulder", "left_elbow", "left_hand",
    "right_shoulder", "right_elbow", "right_hand",
    "left_hip", "left_knee", "left_ankle", "left_foot",
    "right_hip", "right_knee", "right_ankle", "right_foot",
)  # fmt: skip
INDEX: dict[str, int] = {name: i for i, name in enumerate(KEYPOINT_NAMES)}

#: Bones of the model, parent -> child.
BONES: tuple[tuple[str, str], ...] = (
    ("head", "neck"), ("neck", "chest"), ("chest", "pelvis"),
    ("chest", "left_shoulder"), ("left_shoulder", "left_elbow"), ("left_elbow", "left_hand"),
    ("chest", "right_shoulder"), ("right_shoulder", "right_elbow"), ("right_elbow", "right_hand"),
    ("pelvis", "left_hip"), ("left_hip", "left_knee"), ("left_knee", "left_ankle"), ("left_ankle", "left_foot"),
    ("pelvis", "right_hip"), ("right_hip", "right_knee"), ("right_knee", "right_ankle"), ("right_ankle", "right_foot"),
)  # fmt: skip

#: Index of each keypoint's mirror image (left <-> right), for side swaps.
MIRROR: tuple[int, ...] = tuple(
    INDEX[n.replace("left_", "right_")] if n.startswith("left_")
    else INDEX[n.replace("right_", "left_")] if n.startswith("right_") else i
    for i, n in enumerate(KEYPOINT_NAMES)
)  # fmt: skip


def write_keypoints(
    path: Path,
    frames: list[int],
    keypoints: np.ndarray,
    *,
    units: str = "m",
    up: str = "+z",
    fps: float | None = None,
) -> None:
    """Write a ``keypoints3d.json`` result.

    Parameters
    ----------
    frames : list of int
        Frame index of each row.
    keypoints : (F, 18, 4) ndarray
        x, y, z and confidence; a keypoint not found has confidence 0 (its coordinates are written as null).
    """
    kp = np.asarray(keypoints, dtype=float)
    if kp.ndim != 3 or kp.shape[1:] != (len(KEYPOINT_NAMES), 4) or kp.shape[0] != len(frames):
        raise ValueError(f"keypoints must be (F={len(frames)}, 18, 4), got {kp.shape}")
    out_frames = []
    for f, rows in zip(frames, kp):
        pts = []
        for x, y, z, c in rows:
            if c <= 0 or not all(math.isfinite(v) for v in (x, y, z)):
                pts.append([None, None, None, 0.0])
            else:
                pts.append([round(float(x), 6), round(float(y), 6), round(float(z), 6), round(float(c), 4)])
        out_frames.append({"frame": int(f), "keypoints3d": pts})
    doc = {"keypoints": list(KEYPOINT_NAMES), "units": units, "up": up, "fps": fps, "frames": out_frames}
    write_text_atomically(Path(path), json.dumps(doc, separators=(",", ":")))


def read_keypoints(path: Path) -> tuple[list[int], np.ndarray, dict]:
    """Read a result or ground-truth ``keypoints3d.json``.

    Returns the frame indices, an (F, 18, 4) array (x, y, z, confidence; NaN coordinates and confidence 0
    where missing; ground truth without confidence gets 1) and the file's header fields.
    """
    path = Path(path)
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise HullposeError(f"{path}: not a readable keypoints3d.json ({exc})") from None
    if not isinstance(doc, dict):
        raise HullposeError(f"{path}: a keypoints3d.json must be a JSON object, got {type(doc).__name__}")
    names = doc.get("keypoints")
    if not isinstance(names, list) or names != list(KEYPOINT_NAMES):
        raise HullposeError(f"{path}: 'keypoints' must list the 18 hullpose keypoints in order, got {_short(names)}")
    entries = doc.get("frames", [])
    if not isinstance(entries, list):
        raise HullposeError(f"{path}: 'frames' must be a list, got {type(entries).__name__}")
    frames, rows = [], []
    for n, entry in enumerate(entries):
        if not isinstance(entry, dict) or "keypoints3d" not in entry or "frame" not in entry:
            raise HullposeError(f"{path}: frames[{n}] must be an object with 'frame' and 'keypoints3d'")
        frame = entry["frame"]
        if isinstance(frame, float) and frame.is_integer():
            frame = int(frame)
        if not isinstance(frame, int) or isinstance(frame, bool):
            raise HullposeError(f"{path}: frames[{n}] has frame {_short(frame)}, expected an integer")
        pts = entry["keypoints3d"]
        if not isinstance(pts, list) or len(pts) != len(KEYPOINT_NAMES):
            got = f"{len(pts)} keypoints" if isinstance(pts, list) else f"keypoints3d {_short(pts)}"
            raise HullposeError(f"{path}: frame {frame} has {got}, expected a list of 18")
        arr = np.full((len(KEYPOINT_NAMES), 4), np.nan)
        for j, p in enumerate(pts):
            if not isinstance(p, list) or len(p) not in (3, 4):
                raise HullposeError(
                    f"{path}: frame {frame} keypoint {KEYPOINT_NAMES[j]} must be [x, y, z] or [x, y, z, confidence], got {_short(p)}"
                )
            try:
                xyz = [np.nan if v is None else _number(v) for v in p[:3]]
                conf = _number(p[3]) if len(p) > 3 else 1.0
            except (TypeError, ValueError, OverflowError):
                raise HullposeError(f"{path}: frame {frame} keypoint {KEYPOINT_NAMES[j]} has a non-numeric value in {_short(p)}") from None
            if any(math.isnan(v) for v in xyz):
                conf = 0.0
            arr[j] = [*xyz, conf]
        frames.append(frame)
        rows.append(arr)
    header = {k: v for k, v in doc.items() if k != "frames"}
    kp = np.stack(rows) if rows else np.zeros((0, len(KEYPOINT_NAMES), 4))
    return frames, kp, header


def _number(v) -> float:
    """A JSON number as a float (booleans and strings are not numbers)."""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise TypeError(f"not a number: {v!r}")
    return float(v)


def _short(value, limit: int = 60) -> str:
    """``repr`` of a value cut to ``limit`` characters, for one-line error messages."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
