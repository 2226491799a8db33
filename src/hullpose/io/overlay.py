"""The skeleton drawn over camera images: bones coloured by side, keypoints coloured by confidence; one
camera or all of them tiled, written as PNG frames or an MP4 video."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Iterable, Iterator

import cv2
import numpy as np

from hullpose.errors import HullposeError
from hullpose.io.atomic import write_atomically
from hullpose.io.cameras import Camera
from hullpose.io.keypoints import BONES, INDEX

#: Bone colours (RGB) of the person's left side, right side and trunk.
SIDE_COLOURS: dict[str, tuple[int, int, int]] = {"left": (40, 120, 255), "right": (255, 60, 40), "": (40, 220, 60)}
#: The widest a tile of the all-cameras picture gets, pixels.
TILE_WIDTH = 480


def side_colour(name: str) -> tuple[int, int, int]:
    """RGB colour of a keypoint's or bone's side (by the name of its keypoint)."""
    return SIDE_COLOURS["left"] if name.startswith("left_") else SIDE_COLOURS["right"] if name.startswith("right_") else SIDE_COLOURS[""]


def confidence_colour(confidence: float) -> tuple[int, int, int]:
    """RGB colour of a confidence in [0, 1]: red (0) through yellow to green (1)."""
    c = min(max(float(confidence), 0.0), 1.0)
    return int(240 - 180 * c), int(60 + 180 * c), int(40 + 60 * c)


def _pixel(p: np.ndarray) -> tuple[int, int]:
    return int(round(float(p[0]))), int(round(float(p[1])))


def draw_keypoints(image: np.ndarray, camera: Camera, keypoints: np.ndarray, *, radius: int = 4) -> np.ndarray:
    """The 18-keypoint skeleton projected through ``camera`` and drawn onto a copy of an RGB image.

    Bones of the person's left side are blue, right side red, the trunk green; each keypoint found is a dot
    coloured by its confidence (:func:`confidence_colour`) ringed in its side's colour; keypoints with
    confidence 0 are left out.

    Parameters
    ----------
    image : (H, W, 3) ndarray of uint8
        RGB image of that camera.
    camera : Camera
    keypoints : (18, 4) ndarray
        World x, y, z and confidence.
    """
    out = np.ascontiguousarray(image.copy())
    kp = np.asarray(keypoints, float)
    found = (kp[:, 3] > 0) & np.all(np.isfinite(kp[:, :3]), axis=1)
    uv = np.full((len(kp), 2), np.nan)
    if found.any():
        uv[found] = camera.project(kp[found, :3])
    thick = max(2, radius // 2)
    for a, b in BONES:
        pa, pb = uv[INDEX[a]], uv[INDEX[b]]
        if np.all(np.isfinite(pa)) and np.all(np.isfinite(pb)):
            cv2.line(out, _pixel(pa), _pixel(pb), side_colour(b), thick, cv2.LINE_AA)
    for name, i in INDEX.items():
        if np.all(np.isfinite(uv[i])):
            cv2.circle(out, _pixel(uv[i]), radius + 1, side_colour(name), -1, cv2.LINE_AA)
            cv2.circle(out, _pixel(uv[i]), max(1, radius - 1), confidence_colour(kp[i, 3]), -1, cv2.LINE_AA)
    return out


def label(image: np.ndarray, text: str) -> np.ndarray:
    """``image`` with ``text`` written in its top-left corner (white on a dark band)."""
    out = image.copy()
    scale = max(0.4, image.shape[1] / 1200)
    (w, h), base = cv2.getTextSize(text, cv2.FONT_HERSHEY_SIMPLEX, scale, 1)
    cv2.rectangle(out, (0, 0), (w + 8, h + base + 8), (20, 20, 20), -1)
    cv2.putText(out, text, (4, h + 4), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return out


def tile(images: list[np.ndarray], width: int = TILE_WIDTH) -> np.ndarray:
    """The images side by side in a near-square grid, each scaled to ``width`` pixels wide (at most its own)."""
    w = min(width, max(im.shape[1] for im in images))
    h = max(int(round(im.shape[0] * w / im.shape[1])) for im in images)
    cols = math.ceil(math.sqrt(len(images)))
    rows = math.ceil(len(images) / cols)
    out = np.zeros((rows * h, cols * w, 3), np.uint8)
    for n, im in enumerate(images):
        scaled = cv2.resize(im, (w, int(round(im.shape[0] * w / im.shape[1]))), interpolation=cv2.INTER_AREA)
        r, c = divmod(n, cols)
        out[r * h : r * h + scaled.shape[0], c * w : (c + 1) * w] = scaled
    return out


def write_png(path: Path, image: np.ndarray) -> None:
    """Write an RGB image as PNG, atomically (a temporary file renamed)."""
    path = Path(path)

    def write(tmp: Path) -> None:
        if not cv2.imwrite(str(tmp), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
            raise HullposeError(f"{path}: cannot write the PNG")

    write_atomically(path, write)


def write_mp4(path: Path, images: Iterable[np.ndarray], fps: float) -> int:
    """Write RGB images (all one size) as an MP4 video (OpenCV's ``mp4v``), atomically; returns the frame count."""
    path = Path(path)
    count = 0

    def write(tmp: Path) -> None:
        nonlocal count
        writer = None
        try:
            for im in images:
                if writer is None:
                    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (im.shape[1], im.shape[0]))
                    if not writer.isOpened():
                        raise HullposeError(f"{path}: OpenCV cannot write an MP4 video here")
                writer.write(cv2.cvtColor(im, cv2.COLOR_RGB2BGR))
                count += 1
            if writer is None:
                raise HullposeError(f"{path}: no frames to write")
        finally:
            if writer is not None:
                writer.release()  # before the rename: the container is finished on release

    write_atomically(path, write)
    return count


def camera_picture(capture, cam_index: int, frame: int) -> np.ndarray:
    """The RGB picture a camera saw at ``frame``: its image, else its silhouette (white on black)."""
    if capture.has_images:
        return capture.read_image(cam_index, frame)
    mask = capture.read_mask(cam_index, frame)
    return np.repeat((mask.astype(np.uint8) * 255)[..., None], 3, axis=2)


def scaled(camera: Camera, picture: np.ndarray, width: int) -> tuple[Camera, np.ndarray]:
    """The camera and its picture scaled down to ``width`` pixels wide (as they are if narrower), so that
    tiles are drawn at the size they are shown (lines keep their width)."""
    h, w = picture.shape[:2]
    if w <= width:
        return camera, picture
    s = width / w
    size = (width, int(round(h * s)))
    K = np.diag([s, s, 1.0]) @ camera.K  # pixels scale; distortion acts before K, on normalised coordinates
    small = Camera(camera.name, K, camera.dist, camera.R, camera.t, size)
    return small, cv2.resize(picture, size, interpolation=cv2.INTER_AREA)


def overlay_frame(capture, frame: int, keypoints: np.ndarray, cameras: list[int]) -> np.ndarray:
    """The skeleton over the pictures of ``cameras`` (indices) at ``frame``: one picture, or all tiled."""
    pictures = []
    for i in cameras:
        cam, picture = capture.cameras[i], camera_picture(capture, i, frame)
        if len(cameras) > 1:
            cam, picture = scaled(cam, picture, TILE_WIDTH)
        radius = max(3, int(round(picture.shape[1] / 160)))
        drawn = draw_keypoints(picture, cam, keypoints, radius=radius)
        pictures.append(label(drawn, f"{cam.name}  frame {frame}"))
    return pictures[0] if len(pictures) == 1 else tile(pictures)


def overlay_frames(capture, frames: list[int], keypoints: np.ndarray, cameras: list[int]) -> Iterator[np.ndarray]:
    """:func:`overlay_frame` of each frame, ``keypoints`` (F, 18, 4) in the same order."""
    for f, kp in zip(frames, keypoints):
        yield overlay_frame(capture, f, kp, cameras)


def camera_indices(capture, camera: str | None) -> list[int]:
    """Indices of the camera named ``camera`` (None: every camera)."""
    names = capture.cameras.names
    if camera is None:
        return list(range(len(names)))
    if camera not in names:
        raise HullposeError(f"--camera {camera!r} is not in the capture (cameras: {', '.join(names)})")
    return [names.index(camera)]


def render_overlays(
    capture,
    out_dir: Path,
    *,
    frames: list[int],
    keypoints: np.ndarray,
    camera: str | None = None,
    video: bool = False,
    fps: float = 30.0,
) -> list[Path]:
    """Write the overlays of ``frames`` (keypoints (F, 18, 4) in their order) into ``out_dir``: one PNG per
    frame (``frame_NNNNNN.png``), or with ``video`` one ``overlay.mp4`` at ``fps``. Returns the files."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    cams = camera_indices(capture, camera)
    stem = "overlay" if camera is None else f"overlay_{camera}"
    pictures = overlay_frames(capture, frames, keypoints, cams)
    if video:
        path = out_dir / f"{stem}.mp4"
        write_mp4(path, pictures, fps)
        return [path]
    paths = []
    for f, picture in zip(frames, pictures):
        path = out_dir / (f"frame_{f:06d}.png" if camera is None else f"{camera}_{f:06d}.png")
        write_png(path, picture)
        paths.append(path)
    return paths
#: Values of the silhouette PNGs ``hullpose masks`` writes.
MASK_PERSON, MASK_UNSURE, MASK_BACKGROUND = 255, 128, 0


def silhouette_png(strict: np.ndarray, loose: np.ndarray | None = None) -> np.ndarray:
    """One camera's silhouette as an 8-bit image: :data:`MASK_PERSON` where the person is (confidently),
    :data:`MASK_UNSURE` where the camera is unsure and the other cameras decide (``loose`` only), else 0."""
    out = np.zeros(strict.shape, np.uint8)
    if loose is not None:
        out[loose] = MASK_UNSURE
    out[strict] = MASK_PERSON
    return out


def outline_silhouette(
    image: np.ndarray, strict: np.ndarray, loose: np.ndarray | None = None, *, width: int = TILE_WIDTH, thickness: int = 2
) -> np.ndarray:
    """The RGB image scaled down to ``width`` pixels wide (as it is if narrower) with the silhouette's outline
    drawn on it after scaling (lines keep their width): green around the person, yellow around what the
    camera is unsure of (``loose``)."""
    h, w = image.shape[:2]
    size = (min(width, w), int(round(h * min(width, w) / w)))
    out = np.ascontiguousarray(cv2.resize(image, size, interpolation=cv2.INTER_AREA) if size[0] < w else image.copy())
    layers = ([(loose, (255, 220, 0))] if loose is not None else []) + [(strict, (40, 220, 60))]
    for mask, colour in layers:
        m8 = cv2.resize(np.ascontiguousarray(mask, np.uint8), size, interpolation=cv2.INTER_NEAREST)
        contours, _ = cv2.findContours(m8, cv2.RETR_LIST, cv2.CHAIN_APPROX_SIMPLE)
        cv2.drawContours(out, contours, -1, colour, thickness, cv2.LINE_AA)
    return out


def contact_sheet(pictures: list[np.ndarray], labels: list[str]) -> np.ndarray:
    """The pictures (one per camera, e.g. :func:`outline_silhouette`'s) labelled and tiled (:func:`tile`)."""
    return tile([label(p, text) for p, text in zip(pictures, labels)], max(p.shape[1] for p in pictures))
