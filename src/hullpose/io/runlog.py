"""The per-frame run log ``log.jsonl``: its header, its records' keypoints, and reading it back to resume.

Line 1 is the header ``{"run": {"capture": ..., "up": ..., "units": ..., "options": {...}}}``: what the
frames below it were made from, so a resumed run can refuse a log made differently. Every further line is
one frame's record (see :meth:`hullpose.pipeline.FrameResult.log_record`), written and flushed as the frame
finishes, so a killed run keeps every finished frame; only a last line without its newline (a run killed
mid-write) is incomplete, and reading ignores it. A finished tracked run ends with one ``{"tracking": ...}``
record; a resumed run drops it (and anything after it) and writes a new one when it finishes.
"""

from __future__ import annotations

import base64
import json
import math
from pathlib import Path

import numpy as np

from hullpose.errors import ResumeError

#: The header record's one key (records of frames have ``frame`` instead).
HEADER_KEY = "run"
#: The key of the record a tracked run appends after the frames (what tracking relabelled, filled...).
TRACKING_KEY = "tracking"


def keypoints_to_log(keypoints: np.ndarray | None) -> list | None:
    """An (18, 4) array as 18 ``[x, y, z, confidence]`` lists, null where a value is not finite (a missing
    keypoint is ``[null, null, null, 0.0]``, as in ``keypoints3d.json``). Floats keep full precision (their
    repr round-trips exactly), so the log rebuilds the very same array."""
    if keypoints is None:
        return None
    return [[float(v) if math.isfinite(v) else None for v in row] for row in np.asarray(keypoints, dtype=float)]


def keypoints_from_log(rows: list | None) -> np.ndarray | None:
    """The (18, 4) array :func:`keypoints_to_log` wrote (null back to NaN)."""
    if rows is None:
        return None
    return np.array([[np.nan if v is None else float(v) for v in row] for row in rows], dtype=float)


def header_line(run: dict) -> str:
    """The header line (with its newline) for ``run`` (capture, up, units, options as plain JSON values)."""
    return json.dumps({HEADER_KEY: run}) + "\n"


def is_header(record: dict) -> bool:
    """Whether a parsed ``log.jsonl`` line is the header rather than a frame's record."""
    return HEADER_KEY in record and "frame" not in record


def read_log(path: Path) -> tuple[dict | None, list[dict], int]:
    """The header's run dict (None: no complete line yet), the frame records, and the byte length of the
    complete lines of frames (a last line without its newline is a write cut short, and a tracking record
    comes after the frames: both are left out)."""
    data = Path(path).read_bytes()
    end = data.rfind(b"\n") + 1
    try:
        lines = data[:end].decode("utf-8").splitlines()
    except UnicodeDecodeError as exc:
        raise ResumeError(f"cannot resume from {path}: byte {exc.start} is not UTF-8 text") from None
    parsed = []
    for n, line in enumerate(lines, 1):
        try:
            parsed.append(json.loads(line))
        except json.JSONDecodeError:
            raise ResumeError(f"cannot resume from {path}: line {n} is not a JSON record") from None
    if not parsed:
        return None, [], end
    if not isinstance(parsed[0], dict) or not is_header(parsed[0]):
        raise ResumeError(f"cannot resume from {path}: it has no run header (an older hullpose wrote it); run without --resume")
    records = parsed[1:]
    tracking = next((i for i, r in enumerate(records) if isinstance(r, dict) and TRACKING_KEY in r), None)
    if tracking is not None:  # the frames' records end there; the log is cut back to them
        end = sum(len(line.encode("utf-8")) + 1 for line in lines[: tracking + 1])
        records = records[:tracking]
    if not all(isinstance(r, dict) and isinstance(r.get("frame"), int) for r in records):
        raise ResumeError(f"cannot resume from {path}: a line after the header is not a frame record")
    return parsed[0][HEADER_KEY], records, end


def check_same_run(path: Path, logged: dict, current: dict) -> None:
    """Refuse to resume when the log's frames were made from another capture or with other options."""
    logged = json.loads(json.dumps(logged))
    current = json.loads(json.dumps(current))  # tuples -> lists etc., as the log holds them
    if logged == current:
        return
    diff = _differences(logged, current)
    raise ResumeError(
        f"cannot resume from {path}: its frames were made with other settings ({'; '.join(diff)}); "
        "run without --resume to start over, or choose another output folder"
    )


def _differences(logged: dict, current: dict, prefix: str = "") -> list[str]:
    """``key: logged -> current`` for each differing (nested) setting, at most 3."""
    out = []
    for key in sorted(set(logged) | set(current)):
        a, b = logged.get(key), current.get(key)
        if isinstance(a, dict) and isinstance(b, dict):
            out += _differences(a, b, f"{prefix}{key}.")
        elif a != b:
            out.append(f"{prefix}{key}: {a!r} -> {b!r}")
    return out[:3]


def points_to_log(points: np.ndarray | None) -> str | None:
    """(N, 3) float32 points as base64 of their little-endian bytes (a few KB a frame, exact)."""
    if points is None:
        return None
    return base64.b64encode(np.ascontiguousarray(points, dtype="<f4").tobytes()).decode("ascii")


def points_from_log(text: str | None) -> np.ndarray | None:
    """The (N, 3) float32 points :func:`points_to_log` wrote."""
    if text is None:
        return None
    data = base64.b64decode(text.encode("ascii"), validate=True)
    if len(data) % 12:
        raise ValueError(f"{len(data)} bytes are not whole float32 points")
    return np.frombuffer(data, dtype="<f4").reshape(-1, 3).astype(np.float32)
