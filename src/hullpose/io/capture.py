"""Capture folders: calibration plus per-camera masks, images, videos and clean plates, streamed frame by frame.

Layout (any calibration format of :mod:`hullpose.io.calibration`)::

    CAPTURE/
      intri.yml + extri.yml | calibration.toml | calibration/<cam>.txt|yml
      mask/<cam>/<frame>.png|pbm|jpg      silhouettes (person > 127)
      images/<cam>/<frame>.jpg|png        RGB frames
      videos/<cam>.mp4|avi|mov|mkv        RGB video, one per camera
      background/<cam>.jpg|png|mp4|avi    clean plate image, or a video of the empty scene (per-pixel median)

Frames are matched across cameras by their index (the integer in the file name, or the position in a
video). Nothing is held in memory beyond the frame being read: videos are read sequentially.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator, Sequence

import cv2
import numpy as np

from hullpose.io.bilevel_png import decode_bilevel_png
from hullpose.io.calibration import load_calibration
from hullpose.io.cameras import CameraGroup
from hullpose.io.location import local_path
from hullpose.errors import CaptureError, MissingFrameError

MASK_SUFFIXES = (".png", ".pbm", ".pgm", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
IMAGE_SUFFIXES = (".jpg", ".jpeg", ".png", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mov", ".mkv", ".m4v", ".webm")
_FRAME_RE = re.compile(r"(\d+)$")
#: A camera whose data cannot be read is left out only if at least this many cameras remain: fewer
#: cannot carve a usable visual hull.
MIN_CAMERAS = 3
#: The reason :attr:`Capture.left_out` gives for a camera the caller excluded.
EXCLUDED = "excluded"


def _frame_files(folder: Path, suffixes: tuple[str, ...]) -> dict[int, Path]:
    """Map frame index -> file for the numbered files of a folder."""
    out: dict[int, Path] = {}
    if not folder.is_dir():
        return out
    for f in sorted(folder.iterdir()):
        if f.suffix.lower() not in suffixes:
            continue
        m = _FRAME_RE.search(f.stem)
        if m is None:
            continue
        idx = int(m.group(1))
        if idx in out:
            raise CaptureError(f"{folder}: two files for frame {idx} ({out[idx].name}, {f.name})")
        out[idx] = f
    return out


def _find_file(folder: Path, stem: str, suffixes: tuple[str, ...]) -> Path | None:
    for suf in suffixes:
        for cand in (folder / f"{stem}{suf}", folder / f"{stem}{suf.upper()}"):
            if cand.is_file():
                return cand
    return None


# ``cv2.imread(path, None, flags)`` is the overload that decodes into an output array (OpenCV >= 4.10): the
# binding allocates the numpy array and the decoder writes into it. The plain ``cv2.imread(path, flags)``
# returns a Mat that OpenCV allocated, which the binding then copies into a new numpy array, and the fresh
# buffers page-fault every time (~900 minor faults per 1600x1200 mask). Measured on the shared captures:
# 4.3 -> 2.1 ms per PNG mask, 10 -> 4.2 ms per JPEG frame; the same pixels, and None for an unreadable file.
#: Decoding straight to RGB (OpenCV >= 4.11) gives the same pixels as BGR + cvtColor, without the extra pass.
_IMREAD_RGB = getattr(cv2, "IMREAD_COLOR_RGB", None)


def _imread(path: str, flags: int) -> np.ndarray | None:
    try:
        return cv2.imread(path, None, flags)
    except (TypeError, cv2.error):  # an OpenCV without that overload (or a decoder that refuses it)
        return cv2.imread(path, flags)


def read_image(path: Path, *, grey: bool = False) -> np.ndarray:
    """Read an image (RGB, or single-channel with ``grey``) or raise a :class:`CaptureError` naming the file."""
    if grey:
        img = _imread(str(path), cv2.IMREAD_GRAYSCALE)
    elif _IMREAD_RGB is not None:
        img = _imread(str(path), _IMREAD_RGB)
    else:
        img = _imread(str(path), cv2.IMREAD_COLOR)
        img = None if img is None else cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    if img is None:
        raise CaptureError(f"{path}: unreadable image")
    return img


def read_silhouette(path: Path) -> np.ndarray:
    """A mask file as a boolean (H, W) array (person: grey > 127), or a :class:`CaptureError` naming it.

    A bilevel PNG goes through :func:`~hullpose.io.bilevel_png.decode_bilevel_png` (the same pixels, 3.2 ->
    0.56 ms a walk mask); anything else, or a file that path refuses, is decoded by OpenCV."""
    if path.suffix.lower() == ".png":
        try:
            mask = decode_bilevel_png(path.read_bytes())
        except OSError:
            mask = None  # unreadable here: OpenCV's read below says so in the usual words
        if mask is not None:
            return mask
    return read_image(path, grey=True) > 127


class VideoReader:
    """Sequential reader of one video file: decodes frame after frame, and never seeks in the container.

    Seeking a long-GOP video (MP4 with B-frames) decodes from the previous key frame and is not frame-exact
    in every demuxer, so a frame ahead is reached by decoding the frames before it (``grab`` without the
    colour conversion), and one behind by reopening the file. Reading the next frame costs one decode.

    The container's frame count (``frame_count``) is trusted only as a claim: AVI/XVID headers and MP4s cut
    short say more frames than decode. Once decoding ends early, ``decoded`` holds the true count, and
    asking for a frame at or past it raises :class:`~hullpose.errors.MissingFrameError`;
    :meth:`count_frames` decodes the whole file to find it at once.
    """

    def __init__(self, path: Path):
        self.path = Path(path)
        self._cap = self._open()
        self.fps = float(self._cap.get(cv2.CAP_PROP_FPS)) or None
        self.frame_count = max(int(self._cap.get(cv2.CAP_PROP_FRAME_COUNT)), 0)
        self.size = (int(self._cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(self._cap.get(cv2.CAP_PROP_FRAME_HEIGHT)))
        #: Frames that decode, once known (decoding ended before the container's count, or :meth:`count_frames`).
        self.decoded: int | None = None
        self._next = 0

    def _open(self) -> cv2.VideoCapture:
        cap = cv2.VideoCapture(str(self.path))
        if not cap.isOpened():
            raise CaptureError(f"{self.path}: unreadable video")
        return cap

    def _rewind(self) -> None:
        self._cap.release()
        self._cap = self._open()
        self._next = 0

    def _ended(self, at: int) -> MissingFrameError:
        """Decoding stopped at frame ``at``: remember the true count and say so."""
        self.decoded = at if self.decoded is None else min(self.decoded, at)
        return MissingFrameError(self._missing(at))

    def _missing(self, index: int) -> str:
        return f"{self.path}: cannot read frame {index}: it does not decode (the container says {self.frame_count} frames, {self.decoded} decode)"

    def read(self, index: int) -> np.ndarray:
        """The frame at ``index`` as RGB uint8."""
        if index < 0:
            raise CaptureError(f"{self.path}: no frame {index}")
        if self.decoded is not None and index >= self.decoded:
            raise MissingFrameError(self._missing(index))
        if index < self._next:
            self._rewind()
        while self._next < index:
            if not self._cap.grab():
                raise self._ended(self._next)
            self._next += 1
        ok, img = self._cap.read()
        if not ok or img is None:
            raise self._ended(index)
        self._next = index + 1
        return cv2.cvtColor(img, cv2.COLOR_BGR2RGB, dst=img)  # in place: the decoder gave a fresh array

    def frames(self, every: int = 1) -> Iterator[np.ndarray]:
        """Every ``every``-th frame that decodes, from the start, as RGB uint8 (for background videos)."""
        self._rewind()
        while True:
            take = self._next % every == 0
            ok = self._cap.grab()
            if ok and take:
                ok, img = self._cap.retrieve()
            if not ok:
                self.decoded = self._next
                return
            self._next += 1
            if take:
                yield cv2.cvtColor(img, cv2.COLOR_BGR2RGB)

    def count_frames(self) -> int:
        """The number of frames that decode, by decoding them all (``grab``: no colour conversion)."""
        self._rewind()
        while self._cap.grab():
            self._next += 1
        self.decoded = self._next
        return self.decoded

    def close(self) -> None:
        self._cap.release()


@dataclass
class CameraSource:
    """Where one camera's data lives inside a capture."""

    name: str
    masks: dict[int, Path] = field(default_factory=dict)
    images: dict[int, Path] = field(default_factory=dict)
    video: Path | None = None
    #: Frames of the video: the container's count, or those that decode once counted (:meth:`Capture.count_video_frames`).
    video_frames: int = 0
    #: The container's frame count (it may claim more frames than decode).
    video_claimed: int = 0
    #: The video's frame rate as its container says (None without a video or a rate).
    video_fps: float | None = None
    background: Path | None = None

    @property
    def frames(self) -> set[int]:
        """Frame indices this camera has any data for."""
        out = set(self.masks) | set(self.images)
        out |= set(range(self.video_frames))
        return out


@dataclass
class FrameData:
    """One synchronized frame: per camera a mask (bool) and/or an RGB image, in camera order."""

    frame: int
    masks: list[np.ndarray] | None
    images: list[np.ndarray] | None


@dataclass
class Capture:
    """A calibrated multi-camera capture folder.

    Use :func:`open_capture` to build one; frames are read lazily with :meth:`read_frame` / :meth:`iter_frames`.
    """

    root: Path
    cameras: CameraGroup
    calibration_format: str
    sources: list[CameraSource]
    fps: float | None = None
    #: Calibrated cameras not used, each with why: named by the caller, or left out because their data
    #: could not be read (see :func:`open_capture`).
    left_out: dict[str, str] = field(default_factory=dict)
    _videos: dict[str, VideoReader] = field(default_factory=dict, repr=False)

    # --- what is there ------------------------------------------------------------------------------------
    @property
    def has_masks(self) -> bool:
        return all(s.masks for s in self.sources)

    @property
    def has_images(self) -> bool:
        return all(s.images or s.video for s in self.sources)

    @property
    def has_backgrounds(self) -> bool:
        return all(s.background for s in self.sources)

    @property
    def frames(self) -> list[int]:
        """Frame indices present in every camera, sorted."""
        common = set.intersection(*(s.frames for s in self.sources))
        return sorted(common)

    def frame_report(self) -> list[str]:
        """One line per camera whose frames differ from the others' (missing or extra), per video that
        decodes fewer frames than its container says (once counted), and per video whose frame rate is not
        the others' (:meth:`_rate_report`), else empty."""
        all_frames = set.union(*(s.frames for s in self.sources))
        lines = [
            f"camera {s.name}: {s.video.name} decodes {s.video_frames} of the {s.video_claimed} frames its container says"
            for s in self.sources
            if s.video is not None and s.video_frames < s.video_claimed
        ]
        for s in self.sources:
            missing = sorted(all_frames - s.frames)
            if missing:
                lines.append(f"camera {s.name}: {len(missing)} frame(s) missing ({_ranges(missing)})")
        return lines + self._rate_report()

    def _rate_report(self) -> list[str]:
        """One line per video whose frame rate differs from the first video's by more than 0.5 %: its
        frames are matched to the others' by position, so they drift apart in time."""
        rated = [s for s in self.sources if s.video_fps]
        if not rated:
            return []
        ref = rated[0]
        return [
            f"camera {s.name}: {s.video.name} runs at {s.video_fps:g} fps, camera {ref.name}'s at {ref.video_fps:g}: "
            "frames are matched by their position in the video, so these drift apart in time"
            for s in rated[1:]
            if abs(s.video_fps - ref.video_fps) > 0.005 * ref.video_fps
        ]

    def count_video_frames(self) -> None:
        """Count every video's frames by decoding them (a container may claim more): :attr:`frames` and
        :meth:`frame_report` then know which frames each camera really has. Costs one decode per frame."""
        for s in self.sources:
            if s.video is not None:
                s.video_frames = self._video(s).count_frames()

    # --- reading ----------------------------------------------------------------------------------------------
    def _video(self, src: CameraSource) -> VideoReader:
        if src.name not in self._videos:
            self._videos[src.name] = VideoReader(src.video)
        return self._videos[src.name]

    def read_mask(self, cam_index: int, frame: int) -> np.ndarray:
        """The given silhouette of one camera as a boolean (H, W) array."""
        src = self.sources[cam_index]
        if frame not in src.masks:
            raise CaptureError(f"camera {src.name}: no mask for frame {frame}")
        m = read_silhouette(src.masks[frame])
        self._check_size(cam_index, m, src.masks[frame])
        return m

    def read_image(self, cam_index: int, frame: int) -> np.ndarray:
        """The RGB image of one camera, (H, W, 3) uint8, from its image files or its video."""
        src = self.sources[cam_index]
        if frame in src.images:
            path = src.images[frame]
            img = read_image(path)
        elif src.video is not None:
            path = src.video
            img = self._video(src).read(frame)
        else:
            raise CaptureError(f"camera {src.name}: no image for frame {frame}")
        self._check_size(cam_index, img, path)
        return img

    def read_background(self, cam_index: int) -> np.ndarray:
        """The clean plate of one camera, (H, W, 3) uint8; a background video gives its per-pixel median."""
        src = self.sources[cam_index]
        if src.background is None:
            raise CaptureError(f"camera {src.name}: no background/<cam> clean plate")
        if src.background.suffix.lower() in VIDEO_SUFFIXES:
            img = _median_frame(src.background)
        else:
            img = read_image(src.background)
        self._check_size(cam_index, img, src.background)
        return img

    def read_frame(self, frame: int, *, masks: bool = True, images: bool = False) -> FrameData:
        n = len(self.sources)
        m = [self.read_mask(i, frame) for i in range(n)] if masks else None
        im = [self.read_image(i, frame) for i in range(n)] if images else None
        return FrameData(frame, m, im)

    def iter_frames(self, frames: list[int] | None = None, *, masks: bool = True, images: bool = False) -> Iterator[FrameData]:
        """Stream frames (default: every common frame) one at a time."""
        for f in self.frames if frames is None else frames:
            yield self.read_frame(f, masks=masks, images=images)

    def close(self) -> None:
        for v in self._videos.values():
            v.close()
        self._videos.clear()

    def _check_size(self, cam_index: int, img: np.ndarray, path: Path) -> None:
        cam = self.cameras[cam_index]
        h, w = img.shape[:2]
        if cam.size is None:
            cam.size = (w, h)
        elif cam.size != (w, h):
            raise CaptureError(f"{path}: image is {w}x{h} but the calibration of camera {cam.name} says {cam.size[0]}x{cam.size[1]}")


#: At most about this many frames of a background video go into its per-pixel median.
BACKGROUND_SAMPLES = 25


def _median_frame(path: Path) -> np.ndarray:
    """The per-pixel median of a background video's frames that decode (every k-th, about
    :data:`BACKGROUND_SAMPLES` of them; the container's count may claim more than decode)."""
    reader = VideoReader(path)
    try:
        every = max(1, -(-reader.frame_count // BACKGROUND_SAMPLES))
        stack = list(reader.frames(every))
    finally:
        reader.close()
    if not stack:
        raise CaptureError(f"{path}: no frame of the background video decodes")
    return np.median(np.stack(stack), axis=0).astype(np.uint8)


def _ranges(values: list[int]) -> str:
    """Compact text for a sorted list of ints: ``0-4, 9``."""
    parts, start, prev = [], values[0], values[0]
    for v in values[1:] + [None]:
        if v is not None and v == prev + 1:
            prev = v
            continue
        parts.append(f"{start}" if start == prev else f"{start}-{prev}")
        if v is not None:
            start = prev = v
    return ", ".join(parts[:6]) + (", ..." if len(parts) > 6 else "")


def open_capture(
    root: Path | str,
    *,
    up: str = "+z",
    units: str = "m",
    strict_frames: bool = False,
    count_frames: bool = False,
    exclude: Sequence[str] = (),
) -> Capture:
    """Open a capture folder (a path or a ``file://`` URL): read its calibration and index its per-camera files.

    Every calibrated camera must have masks, images or a video; image sizes are checked against the
    calibration on the first frame. With ``strict_frames`` unequal frame sets are an error, otherwise
    only frames common to all cameras are used (and :meth:`Capture.frame_report` says what is missing).
    Videos' frame counts are their containers' unless ``count_frames`` (decode every frame to count them:
    see :meth:`Capture.count_video_frames`); a frame that then does not decode is skipped by the pipeline.

    The cameras named in ``exclude`` are not used. Nor is a camera that has no frames or whose video does
    not open (a file cut short, say), as long as :data:`MIN_CAMERAS` remain; :attr:`Capture.left_out`
    says which cameras were left out and why.
    """
    root = local_path(root)  # a path, or a URL naming a local folder (file://)
    if not root.is_dir():
        raise CaptureError(f"{root}: not a folder")
    fmt, group = load_calibration(root, up=up, units=units)
    left_out = _excluded(group, exclude)
    sources = []
    fps = None
    for cam in group:
        if cam.name in left_out:
            continue
        src, cam_fps, unusable = _camera_source(root, cam.name)
        if unusable:
            left_out[cam.name] = unusable
            continue
        fps = fps or cam_fps
        sources.append(src)
    group = _without(group, left_out, root)
    cap = Capture(root, group, fmt, sources, fps, left_out)
    if count_frames:
        cap.count_video_frames()
    report = cap.frame_report()
    if report and strict_frames:
        raise CaptureError(f"{root}: cameras have unequal frames: " + "; ".join(report))
    if not cap.frames:
        raise CaptureError(f"{root}: no frame is present in every camera: " + "; ".join(report))
    # check image sizes now, on the first common frame, so a mismatch fails before any work
    first = cap.frames[0]
    for i, src in enumerate(sources):
        if src.masks:
            cap.read_mask(i, first if first in src.masks else min(src.masks))
        if src.images or src.video:
            cap.read_image(i, first)
    return cap


def _excluded(group: CameraGroup, exclude: Sequence[str]) -> dict[str, str]:
    """The cameras of ``exclude``, each with its reason; refuses a name the calibration does not have."""
    names = [c.name for c in group]
    unknown = [n for n in exclude if n not in names]
    if unknown:
        raise CaptureError(f"cannot exclude camera(s) {', '.join(unknown)}: the calibration has {', '.join(names)}")
    return {n: EXCLUDED for n in exclude}


def _camera_source(root: Path, name: str) -> tuple[CameraSource, float | None, str | None]:
    """Where camera ``name``'s files are, its video's frame rate, and why the camera cannot be used (it has
    no frames, or its video does not open), else None. Files that contradict each other still raise."""
    src = CameraSource(name)
    src.masks = _frame_files(root / "mask" / name, MASK_SUFFIXES) or _frame_files(root / "masks" / name, MASK_SUFFIXES)
    src.images = _frame_files(root / "images" / name, IMAGE_SUFFIXES)
    src.video = _find_file(root / "videos", name, VIDEO_SUFFIXES)
    src.background = _find_file(root / "background", name, IMAGE_SUFFIXES + VIDEO_SUFFIXES)
    fps = None
    if src.video is not None:
        try:
            reader = VideoReader(src.video)
        except CaptureError as exc:
            return src, None, str(exc)
        src.video_frames = src.video_claimed = reader.frame_count
        fps = src.video_fps = reader.fps
        reader.close()
    if not src.frames:
        return src, None, f"{root}: camera {name} is in the calibration but has no frames (no mask/{name}/, images/{name}/ or videos/{name}.*)"
    return src, fps, None


def _without(group: CameraGroup, left_out: dict[str, str], root: Path) -> CameraGroup:
    """``group`` less the cameras of ``left_out``; refuses to leave fewer than :data:`MIN_CAMERAS` for a
    camera that could not be read (cameras the caller excluded are the caller's choice)."""
    if not left_out:
        return group
    kept = [c for c in group if c.name not in left_out]
    unreadable = {n: why for n, why in left_out.items() if why != EXCLUDED}
    if unreadable and len(kept) < MIN_CAMERAS:
        why = list(unreadable.values())
        more = f"; and {len(why) - 2} other camera(s) likewise" if len(why) > 2 else ""
        raise CaptureError("; ".join(why[:2]) + more + f" (leaving {len(kept)} usable camera(s), fewer than {MIN_CAMERAS})")
    if not kept:
        raise CaptureError(f"{root}: every camera is excluded")
    return CameraGroup(kept, up=group.up, units=group.units)
