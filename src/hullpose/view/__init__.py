"""``hullpose view``: one self-contained offline HTML page showing a result in 3D.

The page (``viewer.html`` beside this module, a small canvas renderer without third-party code) gets the
scene as JSON inside it: the skeleton of every frame (``skeleton.json``'s motion when the result has one,
else ``keypoints3d.json``), the keypoints' confidence, a floor grid, the capture's cameras as small frusta
and, optionally, each frame's visual hull as surface points (int16 millimetres, base64). Coordinates are
turned so that the world's up axis is +z, in metres.
"""

from __future__ import annotations

import base64
import json
from importlib import resources
from pathlib import Path

import numpy as np
from scipy import ndimage

from hullpose.body.kinematics import swing
from hullpose.errors import HullposeError
from hullpose.export._common import metres_per_unit, result_file
from hullpose.io.atomic import write_text_atomically
from hullpose.io.cameras import Camera, up_vector
from hullpose.io.keypoints import BONES, read_keypoints
from hullpose.io.runlog import HEADER_KEY
from hullpose.io.skeleton_file import read_skeleton

#: Where the page's JSON goes in the template.
PLACEHOLDER = "/*HULLPOSE_SCENE*/"
#: Hull points kept per frame (a random subset of the surface voxels), so 60 frames stay a few MB.
HULL_POINTS = 5000
#: The frame rate the page plays at when the result does not say.
DEFAULT_FPS = 30.0


def _run_header(out: Path) -> dict:
    """The run header of ``OUT/log.jsonl`` (what the frames were made from), or {} without a readable one."""
    try:
        with open(Path(out) / "log.jsonl") as f:
            header = json.loads(f.readline())[HEADER_KEY]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return header if isinstance(header, dict) else {}


def capture_of(out: Path) -> Path | None:
    """The capture folder a result was made from: the one ``OUT/log.jsonl``'s header names, if it is there."""
    try:
        path = Path(_run_header(out)["capture"])
    except (KeyError, TypeError):
        return None
    return path if path.is_dir() else None


def cameras_left_out(out: Path) -> tuple[str, ...]:
    """The capture's cameras the run of ``out`` did not use (``OUT/log.jsonl``'s header), so the page leaves them out too."""
    names = _run_header(out).get("cameras_left_out", [])
    return tuple(str(n) for n in names) if isinstance(names, list) else ()


def to_display(up: str, units: str) -> np.ndarray:
    """(3, 3) the map from world coordinates to the page's: metres, +z up."""
    try:
        turn = swing(up_vector(up), np.array([[0.0, 0.0, 1.0]]))[0]
    except ValueError as exc:
        raise HullposeError(str(exc)) from None
    return turn * metres_per_unit(units)


def skeleton_points(out: Path) -> tuple[list[int], np.ndarray, np.ndarray, dict]:
    """Frames, (F, 18, 3) skeleton points (NaN where missing), (F, 18) confidence and the result's header.

    A tracked result's skeleton (every joint, also where keypoints3d.json has none) replaces the keypoints.
    """
    frames, kp, header = read_keypoints(result_file(out))
    if not frames:
        raise HullposeError(f"{result_file(out)}: no frames to view")
    points, confidence = kp[..., :3].copy(), np.where(kp[..., 3] > 0, kp[..., 3], 0.0)
    points[confidence <= 0] = np.nan
    tracked = Path(out) / "skeleton.json"
    if Path(out).is_dir() and tracked.is_file():
        motion, _ = read_skeleton(tracked)
        rows = {int(f): i for i, f in enumerate(motion.frames)}
        if set(frames) <= set(rows):
            points = motion.keypoints()[[rows[f] for f in frames]]
    return frames, points, confidence, header


def camera_glyph(camera: Camera, depth: float) -> dict:
    """A camera as its centre and the four image corners at ``depth`` in front of it (world units)."""
    w, h = camera.size or (2 * camera.K[0, 2], 2 * camera.K[1, 2])
    corners = np.array([[0, 0], [w, 0], [w, h], [0, h]], float)
    rays = np.hstack([camera.undistort_pixels(corners), np.ones((4, 1))]) @ camera.R  # camera z = 1
    return {"name": camera.name, "center": camera.center, "corners": camera.center + depth * rays}


def surface_points(occupancy: np.ndarray) -> np.ndarray:
    """(N, 3) voxel indices of the occupied voxels with an empty 6-neighbour (the hull's surface)."""
    inner = ndimage.binary_erosion(occupancy, border_value=0)
    return np.argwhere(occupancy & ~inner)


def hull_points(capture: Path, frames: list[int], grid_height: int, up: str, units: str, exclude: tuple[str, ...] = ()) -> list[np.ndarray | None]:
    """Per frame, world points on the visual hull's surface (at most :data:`HULL_POINTS`; None if it fails),
    carved without the cameras of ``exclude``."""
    from hullpose.io.capture import open_capture
    from hullpose.pipeline import PipelineOptions, Reconstructor

    cap = open_capture(capture, up=up, units=units, exclude=exclude)
    rec = Reconstructor(cap, PipelineOptions(grid_height=grid_height))
    rng = np.random.default_rng(0)
    out: list[np.ndarray | None] = []
    for f in frames:
        try:
            hull = rec.frame_hull(f)  # as run carves it (image silhouettes with their confidence)
        except HullposeError:
            out.append(None)
            continue
        ijk = surface_points(hull.occupancy)
        if len(ijk) > HULL_POINTS:
            ijk = ijk[rng.choice(len(ijk), HULL_POINTS, replace=False)]
        out.append(hull.to_world(ijk))
    cap.close()
    return out


def camera_glyphs(capture: Path, up: str, units: str, exclude: tuple[str, ...] = ()) -> list[dict]:
    """:func:`camera_glyph` of every camera of the capture but those of ``exclude``, 25 cm deep, in the page's coordinates."""
    from hullpose.io.capture import open_capture

    m = to_display(up, units)
    cap = open_capture(capture, up=up, units=units, exclude=exclude)
    glyphs = [camera_glyph(c, 0.25 / metres_per_unit(units)) for c in cap.cameras]
    cap.close()
    return [{**g, "center": m @ g["center"], "corners": g["corners"] @ m.T} for g in glyphs]


def _side(name: str) -> str:
    return "left" if name.startswith("left_") else "right" if name.startswith("right_") else "trunk"


def _step(frames: list[int]) -> int:
    """The frame step of evenly spaced frames (1 otherwise): the page plays at fps over it."""
    steps = set(np.diff(frames).tolist())
    return steps.pop() if len(steps) == 1 and min(steps) > 0 else 1


def _rounded(points: np.ndarray) -> list:
    """Rows of points as lists of millimetre-rounded floats, None for a missing point."""
    return [None if not np.all(np.isfinite(p)) else [round(float(v), 4) for v in p] for p in points]


def _encoded(points: np.ndarray | None) -> str | None:
    if points is None:
        return None
    mm = np.clip(np.rint(points * 1000), -32767, 32767).astype("<i2")
    return base64.b64encode(mm.tobytes()).decode("ascii")


def build_scene(out: Path, capture: Path | None = None, *, hull: bool = False, grid_height: int = 128) -> dict:
    """The page's scene (plain JSON values) of the result ``out``; ``capture`` gives the cameras and hulls."""
    frames, points, confidence, header = skeleton_points(out)
    up, units = str(header.get("up", "+z")), str(header.get("units", "m"))
    m = to_display(up, units)
    shown = points @ m.T
    fps = float(header.get("fps") or DEFAULT_FPS)
    left_out = cameras_left_out(out) if capture is not None else ()
    cameras = [] if capture is None else camera_glyphs(capture, up, units, left_out)
    hulls = [] if not (hull and capture is not None) else hull_points(capture, frames, grid_height, up, units, left_out)
    centre = np.nanmean(shown.reshape(-1, 3), axis=0) if np.isfinite(shown).any() else np.array([0.0, 0.0, 1.0])
    spread = [np.linalg.norm(g["center"][:2] - centre[:2]) for g in cameras] or [2.0]
    index = {n: i for i, n in enumerate(header["keypoints"])}
    return {
        "title": f"{Path(out).resolve().name}: {len(frames)} frames, {'tracked skeleton' if (Path(out) / 'skeleton.json').is_file() else 'keypoints'}"
        + (f", {len(cameras)} cameras" if cameras else ""),
        "frames": [int(f) for f in frames],
        "fps": fps,
        "rate": fps / _step(frames),
        "keypoints": [_rounded(p) for p in shown],
        "confidence": [[round(float(c), 3) for c in row] for row in confidence],
        "bones": [[index[a], index[b], _side(b)] for a, b in BONES],
        "cameras": [{"name": g["name"], "center": _rounded(g["center"][None])[0], "corners": _rounded(g["corners"])} for g in cameras],
        "hull": [_encoded(None if h is None else h @ m.T) for h in hulls],
        "view": {
            "target": [float(centre[0]), float(centre[1]), float(max(centre[2], 0.5))],
            "distance": float(max(2.5, 1.2 * max(spread))),
            "grid": {"step": 0.5, "lines": int(np.ceil(max(spread) / 0.5)) + 2},
        },
    }


def viewer_html(scene: dict) -> str:
    """The page with ``scene`` inside it."""
    template = resources.files("hullpose.view").joinpath("viewer.html").read_text(encoding="utf-8")
    data = json.dumps(scene, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    return template.replace(PLACEHOLDER, data)


def write_viewer(path: Path, out: Path, capture: Path | None = None, *, hull: bool = False, grid_height: int = 128) -> Path:
    """Write the viewer page of the result ``out`` to ``path``, atomically; returns ``path``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_text_atomically(path, viewer_html(build_scene(out, capture, hull=hull, grid_height=grid_height)))
    return path
