"""A synthetic capture on disk: calibration, masks, RGB frames, clean plates and ground truth."""

from __future__ import annotations

import json
import math
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Iterable, Sequence

import cv2
import numpy as np

from hullpose.io.calibration import write_easymocap
from hullpose.io.cameras import Camera
from hullpose.io.keypoints import KEYPOINT_NAMES
from hullpose.synthetic.body import _build
from hullpose.synthetic.cameras import ring_cameras
from hullpose.synthetic.motions import MOTIONS, motion_pose, walk_speed
from hullpose.synthetic.raycast import _Body
from hullpose.synthetic.renderer import _Renderer


def write_capture(
    out_dir: str | Path,
    motion: str = "walk",
    frames: int = 20,
    cameras: int | Sequence[Camera] = 8,
    size: tuple[int, int] = (640, 480),
    rgb: bool = True,
    seed: int = 0,
    *,
    fps: float = 30.0,
    height: float = 1.75,
    radius: float = 4.0,
    camera_height: float = 2.0,
    focal: float | None = None,
    distortion: float | Sequence[float] | None = None,
    noise: float = 2.0,
    root: Sequence[float] = (0.0, 0.0),
    yaw: float = 0.0,
    jpeg_quality: int = 95,
    check_view: bool = True,
) -> Path:
    """Write a synthetic capture folder that :mod:`hullpose.io.capture` reads.

    Layout::

        intri.yml, extri.yml          EasyMocap calibration
        mask/<cam>/NNNNNN.png         uint8 silhouettes, 0 background / 255 person
        images/<cam>/NNNNNN.jpg       RGB frames (rgb=True)
        background/<cam>.png          clean plates (rgb=True)
        gt/keypoints3d.json           ground-truth keypoints, metres, +z up
        gt/meta.json                  generator settings

    Parameters
    ----------
    out_dir : path
        Output folder (created; existing files are overwritten).
    motion : str
        One of :data:`~hullpose.synthetic.motions.MOTIONS`. A ``walk`` is centred on ``root`` (it passes
        ``root`` half-way); the default ring keeps about 1.5 s of it (45 frames at 30 fps) in view.
    frames : int
        Number of frames, numbered from 0.
    cameras : int or sequence of Camera
        Number of :func:`~hullpose.synthetic.cameras.ring_cameras`, or the cameras themselves (with image
        sizes; ``size``, ``radius``, ``camera_height``, ``focal`` and ``distortion`` are then ignored).
    size : (width, height)
        Image size, pixels.
    rgb : bool
        Also write RGB frames and clean plates.
    seed : int
        Seed of the room's textures and the sensor noise; the same seed gives the same files.
    fps : float
        Frame rate, frames per second.
    height : float
        Person's height, metres.
    radius, camera_height : float
        Ring radius and camera height, metres.
    focal : float or None
        Focal length, pixels (``None``: fit the capture volume, see
        :func:`~hullpose.synthetic.cameras.ring_cameras`).
    distortion : float, sequence or None
        Lens distortion (``k1`` or an OpenCV vector).
    noise : float
        Sensor noise standard deviation of the RGB frames and plates, grey levels.
    root : (x, y)
        Floor position of the person, metres.
    yaw : float
        Heading, degrees counter-clockwise from +y.
    jpeg_quality : int
        JPEG quality of the RGB frames.
    check_view : bool
        Raise if the person touches the border of any image.

    Returns
    -------
    Path
        ``out_dir``.
    """
    out = Path(out_dir)
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    if isinstance(cameras, (int, np.integer)):
        cams = ring_cameras(int(cameras), radius, camera_height, size, focal, distortion=distortion)
    else:
        cams = list(cameras)
    if motion not in MOTIONS:
        raise ValueError(f"unknown motion {motion!r}; expected one of {MOTIONS}")
    start = np.asarray(root, dtype=float)[:2].copy()
    if motion == "walk":  # centre the walk on root
        half = walk_speed(height) * (frames - 1) / fps / 2
        start -= half * np.array([-math.sin(math.radians(yaw)), math.cos(math.radians(yaw))])

    write_easymocap(cams, out)
    _make_folders(out, cams, rgb)
    poses = (motion_pose(motion, f, fps, height=height, root=start, yaw=yaw) for f in range(frames))
    gt = _write_images(out, _Renderer(cams, seed), cams, poses, rgb, noise, int(jpeg_quality), check_view)

    doc = {"keypoints": list(KEYPOINT_NAMES), "units": "m", "up": "+z", "fps": fps, "frames": gt}
    (out / "gt" / "keypoints3d.json").write_text(json.dumps(doc, separators=(",", ":")))
    meta = {
        "generator": "hullpose.synthetic",
        "motion": motion,
        "frames": frames,
        "cameras": len(cams),
        "camera_names": [c.name for c in cams],
        "size": list(cams[0].size),
        "seed": seed,
        "fps": fps,
        "height": height,
        "rgb": rgb,
        "noise": noise,
        "distortion": None if distortion is None else np.ravel(distortion).tolist(),
        "root": np.asarray(root, float)[:2].tolist(),
        "yaw": yaw,
    }
    (out / "gt" / "meta.json").write_text(json.dumps(meta, indent=2))
    return out


def _make_folders(out: Path, cams: Sequence[Camera], rgb: bool) -> None:
    for c in cams:
        (out / "mask" / c.name).mkdir(parents=True, exist_ok=True)
        if rgb:
            (out / "images" / c.name).mkdir(parents=True, exist_ok=True)
    (out / "gt").mkdir(parents=True, exist_ok=True)


def _write_images(
    out: Path,
    renderer: _Renderer,
    cams: Sequence[Camera],
    poses: Iterable[dict],
    rgb: bool,
    noise: float,
    jpeg_quality: int,
    check_view: bool,
) -> list[dict]:
    """Render and write the clean plates (``rgb``) and every frame's masks (and RGB frames); returns the ground truth."""
    jpeg = [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality]
    gt = []
    with _ImageWriter() as writer:  # encodes and writes on one thread while the next views render
        if rgb:
            (out / "background").mkdir(parents=True, exist_ok=True)
            for i, c in enumerate(cams):
                plate, _ = renderer.rgb(i, None, noise, -1)
                writer.put(out / "background" / f"{c.name}.png", cv2.cvtColor(plate, cv2.COLOR_RGB2BGR))
        for f, pose in enumerate(poses):
            kp, prims = _build(pose)
            gt.append({"frame": f, "keypoints3d": np.round(kp, 6).tolist()})
            body = _Body(prims)
            for i, c in enumerate(cams):
                if rgb:
                    img, mask = renderer.rgb(i, prims, noise, f, body)
                else:
                    img, mask = None, renderer.views[i].mask(body)
                if check_view and (mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any()):
                    raise ValueError(
                        f"frame {f}: the person leaves the view of camera {c.name}; use fewer frames, a larger "
                        "radius or a shorter focal length (or check_view=False)"
                    )
                writer.put(out / "mask" / c.name / f"{f:06d}.png", mask.astype(np.uint8) * 255)
                if img is not None:
                    writer.put(out / "images" / c.name / f"{f:06d}.jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), jpeg)
    return gt


class _ImageWriter:
    """``cv2.imwrite`` on one background thread (OpenCV releases the GIL), with a bounded backlog."""

    def __init__(self, backlog: int = 32):
        self._pool = ThreadPoolExecutor(max_workers=1, thread_name_prefix="hullpose-imwrite")
        self._pending: deque = deque()
        self._backlog = backlog

    def put(self, path: Path, img: np.ndarray, params: list[int] | None = None) -> None:
        self._pending.append(self._pool.submit(self._write, str(path), img, params or []))
        while len(self._pending) > self._backlog:
            self._pending.popleft().result()

    @staticmethod
    def _write(path: str, img: np.ndarray, params: list[int]) -> None:
        if not cv2.imwrite(path, img, params):
            raise OSError(f"{path}: could not write the image")

    def __enter__(self) -> "_ImageWriter":
        return self

    def __exit__(self, *exc) -> None:
        try:
            while self._pending:
                self._pending.popleft().result()  # re-raises a failed write
        finally:
            self._pool.shutdown(wait=True, cancel_futures=True)
